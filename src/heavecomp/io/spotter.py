"""Sofar Spotter ``FLT`` displacement logs.

Read with the CSV primitives of :mod:`heavecomp.io.csvfile` (``_csv_file``,
``_cell``); what is Spotter-specific is the column names, the flag column and the
start-up and initialisation rules of :func:`read_spotter_csv`.
"""

from __future__ import annotations

import math
from array import array
from pathlib import Path

import numpy as np

from heavecomp._validation import HeavecompInputError, quote, require_positive
from heavecomp.io.csvfile import _cell, _columns, _csv_file
from heavecomp.io.record import (
    HEAVE_LIMIT_M,
    TIME_LIMIT,
    HeaveRecord,
    _gap_note,
    _nominal_dt,
    _require_increasing,
)

__all__ = ["read_spotter_csv", "SPOTTER_STARTUP_WINDOW_S"]

#: A Spotter filter (re)initialisation that begins within this many seconds of the
#: first valid GPS time ends the start-up: everything before it is dropped.
SPOTTER_STARTUP_WINDOW_S = 1800.0

_GPS_VALID_MIN = 1.0e9  # [s since 1970] 2001-09-09: earlier GPS epoch times are no fix


def read_spotter_csv(
    path: Path | str, startup_window_s: float = SPOTTER_STARTUP_WINDOW_S
) -> HeaveRecord:
    """Read the heave of a Sofar Spotter ``FLT`` displacement log.

    Parameters
    ----------
    path : Path or str
        CSV with the header ``millis, GPS_Epoch_Time(s), outx(mm), outy(mm), outz(mm)``
        and, on the data rows, a trailing unnamed flag column (``I`` while the
        Spotter's displacement filter initialises, empty otherwise).
    startup_window_s : float
        A filter (re)initialisation that begins within this time [s] of the first
        valid GPS time ends the start-up (default 1800 s, see Notes).

    Returns
    -------
    HeaveRecord
        ``t`` = GPS epoch time [s since 1970-01-01 UTC], ``z = outz / 1000`` [m], at the
        native rate (2.5 Hz), not resampled; ``dt`` = median GPS time step.

    Raises
    ------
    HeavecompInputError
        Missing file or column, or no usable row after start-up.

    Notes
    -----
    Rules, in order:

    1. *Odd rows* (too few fields, a non-numeric or non-finite value in millis, GPS
       time or outz, a repeated header) are dropped and counted.
    2. *GPS time not valid*: rows with a GPS epoch time before 2001-09-09 (1e9 s:
       no fix yet) are dropped; leading ones count as start-up.
    3. *Initialisation*: a row is an initialisation row if its flag contains ``I`` or
       if ``outx = outy = outz = 0`` exactly (the filter output is reset to zero).
       A block of consecutive initialisation rows is a (re)start of the filter.
    4. *Start-up*: every row from the first one to the end of the last
       initialisation block that *begins* within ``startup_window_s`` of the first
       valid GPS time is start-up and dropped: the power-up initialisation, the
       data logged before a restart at deployment, and the restart's own
       initialisation rows. In the shared file ``spotter30857c_FLT.csv`` that is
       rows 1-1791 (719 s): 26 power-up ``I`` rows, 1747 rows logged before the
       buoy's filter was restarted (quiet on-deck data ending in the deployment
       splash), and 18 ``I`` rows after the restart (the README's "about 1770").
    5. Initialisation rows after the start-up (a later restart) are kept as missing
       samples (NaN): the filter output is not yet the sea surface.
    6. *Time stamps*: a row repeating the previous kept row's GPS time is dropped
       (the first is kept); a GPS time that goes back is an error naming the line;
       jumps longer than 1.5 dt are left as they are (gaps), nothing is resampled.
    7. *Plausibility*: a GPS time beyond 1e12 s or an ``outz`` beyond 1e6 mm is an
       error naming the line.
    """
    path = Path(path)
    if not path.is_file():
        raise HeavecompInputError(f"file not found: {path}; give the path of a Spotter FLT CSV")
    window = require_positive("startup_window_s [s]", startup_window_s)
    with _csv_file(path) as (header, rows):
        names = {"millis": "millis", "gps": "GPS_Epoch_Time(s)", "x": "outx(mm)",
                 "y": "outy(mm)", "z": "outz(mm)"}
        for c in (names["gps"], names["z"]):
            if c not in header:
                raise HeavecompInputError(
                    f"{path}: no column {quote(c)} (columns: {_columns(header)}); not a"
                    " Spotter FLT log"
                )
        col = {k: header.index(v) for k, v in names.items() if v in header}
        i_flag = len([h for h in header if h])  # the unnamed column after the named ones
        gps, z, init, lines = array("d"), array("d"), array("b"), array("q")
        n_raw = odd = 0
        for line, row in rows:
            n_raw += 1
            if len(row) <= max(col.values()):
                odd += 1
                continue
            vals = {k: _cell(row[i]) for k, i in col.items()}
            if any(v is None or not math.isfinite(v) for k, v in vals.items()
                   if k in ("gps", "z")):
                odd += 1  # also a repeated header line
                continue
            if abs(vals["gps"]) > TIME_LIMIT or abs(vals["z"]) > 1000.0 * HEAVE_LIMIT_M:
                raise HeavecompInputError(
                    f"{path}, line {line}: GPS_Epoch_Time(s)={quote(row[col['gps']])},"
                    f" outz(mm)={quote(row[col['z']])} is not a time and a heave"
                    f" (|t| <= {TIME_LIMIT:g} s, |outz| <= {1000.0 * HEAVE_LIMIT_M:g} mm)")
            flag = row[i_flag].strip().upper() if i_flag < len(row) else ""
            zeros = all(vals.get(k) == 0.0 for k in ("x", "y", "z"))
            lines.append(line)
            gps.append(vals["gps"])
            z.append(vals["z"])
            init.append("I" in flag or zeros)
    t = np.array(gps, dtype=float)
    line_of = np.array(lines, dtype=np.int64)
    zz = np.array(z, dtype=float) / 1000.0  # mm -> m
    is_init = np.array(init, dtype=bool)
    notes = [f"Sofar Spotter FLT log: heave = outz(mm) / 1000 [m], {n_raw} data rows"]
    if odd:
        notes.append(f"{odd} odd row(s) dropped (too few fields or non-numeric values)")
    valid = t >= _GPS_VALID_MIN
    if not valid.any():
        raise HeavecompInputError(f"{path}: no row with a valid GPS time; no usable data")
    first_valid = int(np.argmax(valid))
    # start-up: up to the end of the last init block beginning within the window
    blocks = np.flatnonzero(is_init & ~np.r_[False, is_init[:-1]])
    t0 = t[first_valid]
    early = [b for b in blocks if b >= first_valid and t[b] - t0 <= window]
    end = first_valid
    if early:
        end = int(early[-1])
        while end < is_init.size and is_init[end]:
            end += 1
    n_startup = end  # rows 0..end-1
    if n_startup:
        n_blocks = len([b for b in blocks if b < end])
        why = f"through the end of the last filter initialisation ({n_blocks} init block(s))" \
            if early else "before the GPS time became valid"
        notes.append(
            f"{n_startup} start-up row(s) dropped ({why}, within {window:g} s of the first"
            f" GPS fix; {float(t[min(end, t.size - 1)] - t0):.0f} s)"
        )
    t, zz, is_init, valid = t[end:], zz[end:], is_init[end:], valid[end:]
    line_of = line_of[end:]
    if (~valid).any():
        notes.append(f"{int((~valid).sum())} later row(s) without a valid GPS time dropped")
        t, zz, is_init, line_of = t[valid], zz[valid], is_init[valid], line_of[valid]
    if is_init.any():
        notes.append(f"{int(is_init.sum())} later filter-initialisation row(s) set to NaN")
        zz[is_init] = np.nan
    if t.size:
        keep = np.r_[True, np.diff(t) != 0]
        if not keep.all():  # a repeated GPS time: the first row of it kept
            notes.append(f"{int((~keep).sum())} row(s) with duplicated or non-increasing"
                         " GPS time dropped")
            t, zz, line_of = t[keep], zz[keep], line_of[keep]
        _require_increasing(t, str(path), lambda i: f"line {line_of[i]}",
                            "GPS_Epoch_Time(s)")
    if t.size < 4 or np.all(np.isnan(zz)):
        raise HeavecompInputError(f"{path}: no usable data after the start-up rows")
    dt = _nominal_dt(t, str(path))
    notes.append(f"sample period {dt:.6g} s ({1 / dt:.6g} Hz, median GPS time step;"
                 " not resampled)")
    notes.append(_gap_note(t, zz, dt))
    return HeaveRecord(t, zz, dt, str(path), tuple(notes))
