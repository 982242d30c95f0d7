"""The one CSV reader: parsing primitives and the generic time/heave CSV.

``_open_csv`` (header and rows) and ``_cell`` (a cell as a number, NaN for a
missing-value marker) are the CSV primitives every CSV format is read with: the
generic two-column form here (:func:`read_heave_csv`, and ``_read_generic_csv``
behind :func:`heavecomp.io.read_record`) and the Sofar Spotter log
(:mod:`heavecomp.io.spotter`).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from heavecomp._validation import HeavecompInputError, quote
from heavecomp.io.record import (
    HEAVE_LIMIT,
    TIME_LIMIT,
    HeaveRecord,
    _gap_note,
    _nominal_dt,
    _require_increasing,
)

__all__ = ["read_heave_csv"]

_MISSING_TEXT = frozenset({"", "nan", "na", "n/a", "null", "none", "-"})


def _cell(text: str | None) -> float | None:
    """A CSV cell as float; NaN for a missing-value marker; None if it is not a number."""
    s = "" if text is None else text.strip()
    if s.lower() in _MISSING_TEXT:
        return math.nan
    try:
        return float(s)
    except ValueError:
        return None


def _open_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    """Header and rows of a CSV file (rows as lists of strings)."""
    try:
        with path.open(newline="", encoding="utf-8", errors="replace") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise HeavecompInputError(f"{path}: cannot read ({exc.strerror})") from None
    except csv.Error as exc:
        raise HeavecompInputError(f"{path}: not a readable CSV file ({exc})") from None
    while rows and not any(c.strip() for c in rows[0]):
        rows.pop(0)
    if not rows:
        raise HeavecompInputError(f"{path}: empty file; expected a header row and data rows")
    return [c.strip() for c in rows[0]], rows[1:]


def _read_generic_csv(path: Path, time_column: str, heave_column: str,
                      strict: bool = False) -> HeaveRecord:
    """A CSV with a header and columns time [s] and heave [m]; NaN/empty heave is missing.

    ``strict``: a NaN or empty heave, or a row without a time, is an error instead (one
    line naming the file's line).
    """
    header, rows = _open_csv(path)
    for c in (time_column, heave_column):
        if c not in header:
            raise HeavecompInputError(
                f"{path}: no column {c!r} (columns: {', '.join(header) or 'none'});"
                " name the columns with --time-column/--heave-column"
            )
    it, iz = header.index(time_column), header.index(heave_column)
    t_list, z_list, lines = [], [], []
    no_time = blank = 0
    for line, row in enumerate(rows, start=2):
        if not any(c.strip() for c in row):
            blank += 1
            continue
        tv = _cell(row[it] if it < len(row) else "")
        zv = _cell(row[iz] if iz < len(row) else "")
        t_text = quote(row[it] if it < len(row) else "")
        z_text = quote(row[iz] if iz < len(row) else "")
        if tv is None or zv is None:
            raise HeavecompInputError(
                f"{path}, line {line}: {time_column}={t_text}, {heave_column}={z_text} is not"
                " a number")
        if strict and not (math.isfinite(tv) and math.isfinite(zv)):
            raise HeavecompInputError(
                f"{path}, line {line}: NaN or empty value ({time_column}={t_text},"
                f" {heave_column}={z_text}); remove or fill it before predicting")
        if math.isinf(tv) or abs(tv) > TIME_LIMIT:
            raise HeavecompInputError(
                f"{path}, line {line}: {time_column}={t_text} is not a time [s] (|t| <="
                f" {TIME_LIMIT:g} s)")
        if math.isfinite(zv) and abs(zv) > HEAVE_LIMIT:
            raise HeavecompInputError(
                f"{path}, line {line}: {heave_column}={z_text} is not a heave (|heave| <="
                f" {HEAVE_LIMIT:g} in the file's unit)")
        if not math.isfinite(tv):
            no_time += 1
            continue
        t_list.append(tv)
        z_list.append(zv)
        lines.append(line)
    t, z = np.array(t_list, dtype=float), np.array(z_list, dtype=float)
    if t.size < 4:
        raise HeavecompInputError(
            f"{path}: only {t.size} data rows with a time; need a longer record"
        )
    z[~np.isfinite(z)] = np.nan
    n_missing = int(np.count_nonzero(np.isnan(z)))
    if n_missing == z.size:
        raise HeavecompInputError(
            f"{path}: no usable data: every {heave_column!r} value is missing"
        )
    _require_increasing(t, f"{path}", lambda i: f"line {lines[i]}", time_column)
    dt = _nominal_dt(t, str(path))
    notes = [f"generic CSV: columns {time_column!r} [s] and {heave_column!r} [m],"
             f" {t.size} rows, sample period {dt:.6g} s ({1 / dt:.6g} Hz)"]
    if n_missing:
        notes.append(f"{n_missing} empty/NaN heave cell(s) kept as missing samples (NaN)")
    if no_time:
        notes.append(f"{no_time} row(s) without a time dropped")
    if blank:
        notes.append(f"{blank} blank row(s) skipped")
    notes.append(_gap_note(t, z, dt))
    return HeaveRecord(t, z, dt, str(path), tuple(notes))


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
