"""The one CSV reader: parsing primitives and the generic time/heave CSV.

``_csv_file`` (the file's size checked against the memory budget, then its header
and its rows, streamed) and ``_cell`` (a cell as a number, NaN for a missing-value
marker) are the CSV primitives every CSV format is read with: the generic
two-column form here (:func:`read_heave_csv`, and ``_read_generic_csv`` behind
:func:`heavecomp.io.read_record`) and the Sofar Spotter log
(:mod:`heavecomp.io.spotter`). A UTF-8 byte-order mark is skipped; a header cell
is echoed in a message only through :func:`heavecomp._validation.quote` (its
control bytes escaped).
"""

from __future__ import annotations

import csv
import math
from array import array
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from heavecomp._budget import format_bytes, require_memory
from heavecomp._validation import HeavecompInputError, quote
from heavecomp.io.record import (
    HEAVE_LIMIT,
    READ_BYTES_PER_SAMPLE,
    TIME_LIMIT,
    HeaveRecord,
    _gap_note,
    _nominal_dt,
    _require_increasing,
)

__all__ = ["read_heave_csv"]

_MISSING_TEXT = frozenset({"", "nan", "na", "n/a", "null", "none", "-"})
#: Bytes sampled from a CSV's start to estimate its number of rows [bytes].
_SIZE_SAMPLE = 1 << 16
#: Header cells named in a "no column" message at most.
_COLUMNS_SHOWN = 12


def _cell(text: str | None) -> float | None:
    """A CSV cell as float; NaN for a missing-value marker; None if it is not a number."""
    s = "" if text is None else text.strip()
    if s.lower() in _MISSING_TEXT:
        return math.nan
    try:
        return float(s)
    except ValueError:
        return None


def _columns(header: list[str]) -> str:
    """The header's cells for a message: quoted (control bytes escaped), at most a few."""
    shown = ", ".join(quote(h) for h in header[:_COLUMNS_SHOWN]) or "none"
    more = len(header) - _COLUMNS_SHOWN
    return shown + (f", ... ({len(header)} columns)" if more > 0 else "")


def _require_size(path: Path) -> None:
    """Refuse, before reading it, a CSV whose rows cannot fit in the memory budget.

    The rows are estimated from the file's size and the mean length of the lines in
    its first :data:`_SIZE_SAMPLE` bytes; each costs
    :data:`heavecomp.io.record.READ_BYTES_PER_SAMPLE`.
    """
    try:
        size = path.stat().st_size
        with path.open("rb") as fh:
            head = fh.read(_SIZE_SAMPLE)
    except OSError as exc:
        raise HeavecompInputError(f"{path}: cannot read ({exc.strerror})") from None
    if size <= len(head):
        return  # read whole already: small
    rows = size / (len(head) / max(head.count(b"\n"), 1))
    require_memory(
        f"{path}", rows * READ_BYTES_PER_SAMPLE,
        f"a {format_bytes(size)} CSV of about {rows:,.0f} rows, {READ_BYTES_PER_SAMPLE} B each",
        "split the record into shorter files")


def _delimiter(path: Path) -> str:
    """The CSV's separator, told from its header line (its first non-blank line): ``;``
    (common where the decimal mark is a comma) or a tab where the header has one and no
    comma, else ``,``."""
    try:
        with path.open(encoding="utf-8-sig", errors="replace") as fh:
            for text in fh:
                if text.strip():
                    break
            else:
                return ","
    except OSError as exc:
        raise HeavecompInputError(f"{path}: cannot read ({exc.strerror})") from None
    if "," in text:
        return ","
    return ";" if ";" in text else "\t" if "\t" in text else ","


def _decimal_point(row: list[str]) -> list[str]:
    """A row of a ``;``-separated CSV with its decimal commas as points ("1,25" -> "1.25")."""
    return [c.replace(",", ".") if c.count(",") == 1 and "." not in c else c for c in row]


def _rows(reader: Iterator[list[str]], path: Path,
          decimal_comma: bool = False) -> Iterator[tuple[int, list[str]]]:
    """``(line, row)`` of each remaining row (``line``: the file's line number)."""
    try:
        for row in reader:
            yield reader.line_num, (_decimal_point(row) if decimal_comma  # type: ignore[attr-defined]
                                    else row)
    except OSError as exc:
        raise HeavecompInputError(f"{path}: cannot read ({exc.strerror})") from None
    except csv.Error as exc:
        raise HeavecompInputError(f"{path}: not a readable CSV file ({exc})") from None


@contextmanager
def _csv_file(path: Path) -> Iterator[tuple[list[str], Iterator[tuple[int, list[str]]]]]:
    """``(header, rows)`` of a CSV file, the rows streamed as ``(line, cells)``.

    The size is checked first (:func:`_require_size`); a UTF-8 byte-order mark is
    skipped; blank lines before the header are skipped. The separator is told from the
    header line (:func:`_delimiter`); in a ``;``-separated file a cell with one comma and
    no point is a decimal comma ("1,25" is 1.25).
    """
    _require_size(path)
    sep = _delimiter(path)
    try:
        fh = path.open(newline="", encoding="utf-8-sig", errors="replace")
    except OSError as exc:
        raise HeavecompInputError(f"{path}: cannot read ({exc.strerror})") from None
    with fh:
        rows = _rows(csv.reader(fh, delimiter=sep), path, decimal_comma=sep == ";")
        for _, first in rows:
            if any(c.strip() for c in first):
                yield [c.strip() for c in first], rows
                return
        raise HeavecompInputError(f"{path}: empty file; expected a header row and data rows")


#: The options that name a generic CSV's columns, for a "no column" message (the
#: caller's command line passes its own: ``simulate --motion`` has other names).
COLUMN_OPTIONS = "--time-column/--heave-column"


def _read_generic_csv(path: Path, time_column: str, heave_column: str,
                      strict: bool = False, column_options: str = COLUMN_OPTIONS) -> HeaveRecord:
    """A CSV with a header and columns time [s] and heave [m]; NaN/empty heave is missing.

    ``strict``: a NaN or empty heave, or a row without a time, is an error instead (one
    line naming the file's line). ``column_options``: the options named in a "no column"
    message ("time/heave options", as "--time-column/--heave-column").
    """
    with _csv_file(path) as (header, rows):
        for c in (time_column, heave_column):
            if c not in header:
                raise HeavecompInputError(
                    f"{path}: no column {quote(c)} (columns: {_columns(header)}); name the"
                    f" columns with {column_options}"
                )
        it, iz = header.index(time_column), header.index(heave_column)
        t_arr, z_arr, lines = array("d"), array("d"), array("q")
        no_time = blank = 0
        for line, row in rows:
            if not any(c.strip() for c in row):
                blank += 1
                continue
            tv = _cell(row[it] if it < len(row) else "")
            zv = _cell(row[iz] if iz < len(row) else "")
            _check_row(f"{path}, line {line}", row, (time_column, it, tv),
                       (heave_column, iz, zv), strict)
            if not math.isfinite(tv):
                no_time += 1
                continue
            t_arr.append(tv)
            z_arr.append(zv)
            lines.append(line)
    t, z = np.array(t_arr, dtype=float), np.array(z_arr, dtype=float)
    if t.size < 4:
        raise HeavecompInputError(
            f"{path}: only {t.size} data rows with a time; need a longer record"
        )
    n_inf = int(np.count_nonzero(np.isinf(z)))
    z[~np.isfinite(z)] = np.nan
    n_missing = int(np.count_nonzero(np.isnan(z)))
    if n_missing == z.size:
        raise HeavecompInputError(
            f"{path}: no usable data: every {quote(heave_column)} value is missing"
            + (" or infinite" if n_inf else "")
        )
    _require_increasing(t, f"{path}", lambda i: f"line {lines[i]}", time_column)
    dt = _nominal_dt(t, str(path))
    notes = [f"generic CSV: columns {quote(time_column)} [s] and {quote(heave_column)} [m],"
             f" {t.size} rows, sample period {dt:.6g} s ({1 / dt:.6g} Hz)"]
    if n_missing - n_inf:
        notes.append(f"{n_missing - n_inf} empty/NaN heave cell(s) kept as missing samples"
                     " (NaN)")
    if n_inf:
        notes.append(f"{n_inf} infinite heave cell(s) (inf, -inf) kept as missing samples"
                     " (NaN)")
    if no_time:
        notes.append(f"{no_time} row(s) without a time dropped")
    if blank:
        notes.append(f"{blank} blank row(s) skipped")
    notes.append(_gap_note(t, z, dt))
    return HeaveRecord(t, z, dt, str(path), tuple(notes), n_infinite=n_inf)


def _check_row(where: str, row: list[str], time: tuple[str, int, float | None],
               heave: tuple[str, int, float | None], strict: bool) -> None:
    """Raise one line, naming ``where`` (the file and line), unless the row is a time and a
    heave (NaN allowed unless ``strict``).

    ``time`` and ``heave``: (column name, column index, the cell as read by ``_cell``).
    """
    (t_name, it, tv), (z_name, iz, zv) = time, heave
    if tv is not None and zv is not None:
        finite = math.isfinite(tv) and math.isfinite(zv)
        if (finite or not strict) and not (math.isinf(tv) or abs(tv) > TIME_LIMIT) and not (
                math.isfinite(zv) and abs(zv) > HEAVE_LIMIT):
            return  # a NaN time (dropped) or heave (missing), an inf heave: not strict only
    t_text = quote(row[it] if it < len(row) else "")
    z_text = quote(row[iz] if iz < len(row) else "")
    if tv is None or zv is None:
        raise HeavecompInputError(f"{where}: {t_name}={t_text}, {z_name}={z_text} is not"
                                  " a number")
    if strict and not (math.isfinite(tv) and math.isfinite(zv)):
        raise HeavecompInputError(
            f"{where}: NaN or empty value ({t_name}={t_text}, {z_name}={z_text}); remove or"
            " fill it before predicting")
    if math.isinf(tv) or abs(tv) > TIME_LIMIT:
        raise HeavecompInputError(f"{where}: {t_name}={t_text} is not a time [s] (|t| <="
                                  f" {TIME_LIMIT:g} s)")
    raise HeavecompInputError(f"{where}: {z_name}={z_text} is not a heave (|heave| <="
                              f" {HEAVE_LIMIT:g} in the file's unit)")


def read_heave_csv(
    path: Path | str, time_column: str = "time", heave_column: str = "heave"
) -> tuple[np.ndarray, np.ndarray]:
    """Read a CSV with a header row and columns time [s] and heave [m], strictly.

    The same reader as :func:`read_record`'s generic CSV, but a missing (NaN or empty)
    heave value, or a row without a time, is an error here.

    Parameters
    ----------
    path : Path or str
        The CSV file.
    time_column, heave_column : str
        Header names of the time [s] and heave [m] columns.

    Returns
    -------
    t, z : np.ndarray
        Times [s] (strictly increasing) and heave [m].

    Raises
    ------
    HeavecompInputError
        Missing file, missing column, non-numeric or NaN values, times not increasing.
    """
    path = Path(path)
    if not path.is_file():
        raise HeavecompInputError(f"file not found: {path}; give the path of a CSV file")
    rec = _read_generic_csv(path, time_column, heave_column, strict=True)
    return np.array(rec.t), np.array(rec.z)
