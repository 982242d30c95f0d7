"""CDIP / Datawell netCDF4 displacement files (``XYZ`` group), read with h5py.

h5py is optional (``pip install "heavecomp[data]"``) and imported only when a
file is read, so that importing :mod:`heavecomp.io` stays fast without it.
"""

from __future__ import annotations

import math
import re
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from heavecomp._budget import require_memory
from heavecomp._validation import HeavecompInputError, quote
from heavecomp.io.record import (
    HEAVE_LIMIT_M,
    READ_BYTES_PER_SAMPLE,
    TIME_LIMIT,
    HeaveRecord,
    _gap_note,
    _nominal_dt,
    _require_increasing,
)

__all__ = ["read_cdip_nc"]

_CDIP_FILL = -999.99
_CDIP_MISSING_FLAG = 9  # CDIP/Datawell FlagPrimary: 9 = missing value
_CDIP_BAD_FLAG = 4  # FlagPrimary 4 = failed quality control
_UNIX_EPOCH = datetime(1970, 1, 1, tzinfo=UTC)
_TIME_UNITS = {
    "nanoseconds": 1e-9, "nanosecond": 1e-9, "ns": 1e-9,
    "microseconds": 1e-6, "microsecond": 1e-6, "us": 1e-6,
    "milliseconds": 1e-3, "millisecond": 1e-3, "ms": 1e-3,
    "seconds": 1.0, "second": 1.0, "s": 1.0, "sec": 1.0,
    "minutes": 60.0, "minute": 60.0, "min": 60.0,
    "hours": 3600.0, "hour": 3600.0, "h": 3600.0,
    "days": 86400.0, "day": 86400.0,
}  # fmt: skip


def _h5py():
    """The h5py module, or a one-line error telling how to install it."""
    try:
        import h5py
    except ImportError:
        raise HeavecompInputError(
            'reading netCDF4/HDF5 files needs h5py: pip install "heavecomp[data]"'
        ) from None
    return h5py


def _attr_text(value: object) -> str:
    """An HDF5 attribute as str (netCDF stores text attributes as bytes)."""
    if isinstance(value, bytes):
        return value.decode("utf-8", errors="replace")
    if isinstance(value, np.ndarray) and value.size == 1:
        return _attr_text(value.reshape(-1)[0])
    return str(value)


def _cf_time(units: str) -> tuple[float, float]:
    """``(scale, offset)`` of CF time units ``'<unit> since <date> [<time>]'``.

    ``seconds since 1970-01-01 UTC = offset + scale * value``; fractions of a second
    in the reference time are kept to the nanosecond.
    """
    m = re.fullmatch(
        r"\s*(\w+)\s+since\s+(\d{4})-(\d{1,2})-(\d{1,2})"
        r"(?:[ T](\d{1,2}):(\d{1,2})(?::(\d{1,2})(\.\d*)?)?)?\s*(Z|UTC|GMT|[+-]00:?00)?\s*",
        units,
    )
    if m is None or m.group(1).lower() not in _TIME_UNITS:
        raise HeavecompInputError(
            f"cannot read the time units {quote(units)}; expected '<unit> since <date>'"
        )
    year, month, day, hh, mm, ss = (int(g or 0) for g in m.groups()[1:7])
    frac = float(m.group(8) or 0.0)
    try:
        base = datetime(year, month, day, hh, mm, ss, tzinfo=UTC)
    except ValueError as exc:  # month 13, day 32, hour 25, ...
        raise HeavecompInputError(
            f"the time units {quote(units)} hold no valid date ({exc})") from None
    offset = (base - _UNIX_EPOCH).total_seconds() + frac
    return _TIME_UNITS[m.group(1).lower()], offset


def _variable(fh: object, name: str, path: Path) -> np.ndarray:
    """The numbers of variable ``name`` (1-D), or one line: missing, a group, not numeric."""
    h5py = _h5py()
    if name not in fh:
        raise HeavecompInputError(
            f"{path}: no variable {name!r}; is this a CDIP displacement (XYZ) file?")
    var = fh[name]
    if not isinstance(var, h5py.Dataset):
        raise HeavecompInputError(f"{path}: {name} is a {type(var).__name__.lower()}, not a"
                                  " variable")
    try:
        values = np.asarray(var[()]).reshape(-1)
    except (OSError, TypeError, ValueError) as exc:
        raise HeavecompInputError(f"{path}: {name} cannot be read ({exc})") from None
    if values.dtype.kind not in "iuf":
        raise HeavecompInputError(f"{path}: {name} holds {values.dtype} values, not numbers")
    return values


def read_cdip_nc(path: Path | str) -> HeaveRecord:
    """Read the vertical displacement of a CDIP (Datawell buoy) netCDF4 file.

    Parameters
    ----------
    path : Path or str
        A CDIP netCDF4/HDF5 file with the group ``XYZ``: ``z`` [m], ``FlagPrimary``,
        ``t`` (CF time, e.g. ``nanoseconds since 2022-01-02 00:00:00.763061656``)
        and ``SampleRate`` [Hz].

    Returns
    -------
    HeaveRecord
        ``t`` in seconds since 1970-01-01 UTC, ``z`` [m] with NaN where
        ``FlagPrimary`` is 9 (missing) or 4 (bad), where ``z`` holds the fill value
        -999.99, or where it is not finite; ``dt = 1 / SampleRate``.

    Raises
    ------
    HeavecompInputError
        h5py not installed (``pip install "heavecomp[data]"``), the file cannot be
        opened as HDF5, a required variable is missing, or no sample is usable.

    Notes
    -----
    CDIP's ``FlagPrimary`` codes: 1 good, 2 not evaluated, 3 questionable, 4 bad,
    9 missing. Flags 1-3 are kept as data (the shared file has only 2 and 9).
    """
    h5py = _h5py()
    path = Path(path)
    if not path.is_file():
        raise HeavecompInputError(f"file not found: {path}; give the path of a netCDF file")
    try:
        fh = h5py.File(path, "r")
    except OSError as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise HeavecompInputError(f"{path}: not a readable netCDF4/HDF5 file ({msg})") from None
    notes: list[str] = []
    with fh:
        if "XYZ" in fh and not isinstance(fh["XYZ"], h5py.Group):
            raise HeavecompInputError(f"{path}: XYZ is a variable, not a group; is this a CDIP"
                                      " displacement (XYZ) file?")
        if isinstance(fh.get("XYZ/z"), h5py.Dataset):  # its size before it is read
            n = int(fh["XYZ/z"].size)
            require_memory(f"{path}: XYZ/z", n * READ_BYTES_PER_SAMPLE,
                           f"{n:,} samples, {READ_BYTES_PER_SAMPLE} B each",
                           "split the record into shorter files")
        z = _variable(fh, "XYZ/z", path).astype(np.float64)
        t_raw = _variable(fh, "XYZ/t", path)
        t_var = fh["XYZ/t"]
        units = _attr_text(t_var.attrs["units"]) if "units" in t_var.attrs else ""
        flags = _variable(fh, "XYZ/FlagPrimary", path) if "XYZ/FlagPrimary" in fh else None
        rate = math.nan
        if "XYZ/SampleRate" in fh:
            rates = _variable(fh, "XYZ/SampleRate", path)
            if rates.size == 0:
                raise HeavecompInputError(f"{path}: XYZ/SampleRate is empty; expected the"
                                          " sample rate [Hz]")
            # SampleRate is float32: 1.28 must not become 1.2799999713897705
            rate = float(f"{float(rates[0]):.7g}")
        station = quote(_attr_text(fh.attrs.get("cdip_station_id", "")) or "?")
        z_units = _attr_text(fh["XYZ/z"].attrs.get("units", "m"))
    if t_raw.shape != z.shape:
        raise HeavecompInputError(f"{path}: XYZ/t and XYZ/z differ in length")
    if units:
        try:
            scale, offset = _cf_time(units)
        except HeavecompInputError as exc:
            raise HeavecompInputError(f"{path}: XYZ/t: {exc}") from None
        notes.append(f"time: XYZ/t in {quote(units)} converted to s since 1970-01-01 UTC")
    else:
        scale, offset = 1e-9, 0.0
        notes.append("time: XYZ/t has no units; read as nanoseconds since 1970-01-01 UTC")
    # integer nanoseconds stay exact until the (small) offset is added
    with np.errstate(over="ignore", invalid="ignore"):
        t = offset + np.asarray(t_raw, dtype=np.float64) * scale
    bad_t = ~(np.abs(t) <= TIME_LIMIT)
    if bad_t.any():
        i = int(np.argmax(bad_t))
        raise HeavecompInputError(f"{path}: XYZ/t sample {i}: {t_raw[i]!s} is not a time"
                                  f" (non-finite or beyond {TIME_LIMIT:g} s from 1970)")
    factor = {"m": 1.0, "meter": 1.0, "meters": 1.0, "metre": 1.0, "metres": 1.0,
              "cm": 0.01, "mm": 0.001}.get(z_units.strip().lower())
    if factor is None:
        raise HeavecompInputError(f"{path}: XYZ/z has units {quote(z_units)}; expected m, cm"
                                  " or mm")
    fill = ~np.isfinite(z) | (np.abs(z - _CDIP_FILL) < 1e-3)
    missing = fill.copy()
    counts = []
    if flags is not None:
        if flags.shape != z.shape:
            raise HeavecompInputError(f"{path}: XYZ/FlagPrimary and XYZ/z differ in length")
        f9, f4 = flags == _CDIP_MISSING_FLAG, flags == _CDIP_BAD_FLAG
        missing |= f9 | f4
        counts.append(f"{int(f9.sum())} flagged missing (FlagPrimary 9)")
        if f4.any():
            counts.append(f"{int(f4.sum())} flagged bad (FlagPrimary 4)")
        if np.any(fill & ~(f9 | f4)):
            counts.append(f"{int(np.sum(fill & ~(f9 | f4)))} unflagged fill/non-finite values")
        n_inf = int(np.count_nonzero(np.isinf(z) & ~(f9 | f4)))
        kept = np.unique(flags[~missing])
        notes.append(f"FlagPrimary values kept as data: {', '.join(str(int(v)) for v in kept)}"
                     " (1 good, 2 not evaluated, 3 questionable)")
    else:
        counts.append(f"{int(fill.sum())} fill/non-finite values (no XYZ/FlagPrimary)")
        n_inf = int(np.count_nonzero(np.isinf(z)))
    if n_inf:
        counts.append(f"{n_inf} of them infinite (inf, -inf)")
    z = z * factor
    z[missing] = np.nan
    absurd = np.abs(np.nan_to_num(z)) > HEAVE_LIMIT_M
    if absurd.any():
        i = int(np.argmax(absurd))
        raise HeavecompInputError(f"{path}: XYZ/z sample {i}: {z[i]:.4g} m is not a heave"
                                  f" (|z| <= {HEAVE_LIMIT_M:g} m)")
    if factor != 1.0:
        notes.append(f"heave converted from {z_units} to m")
    notes.insert(0, f"CDIP netCDF, station {station}: XYZ/z [m], {z.size} samples")
    notes.append(f"{int(missing.sum())} sample(s) set to NaN: " + ", ".join(counts)
                 + f" (fill value {_CDIP_FILL:g} never used as data)")
    keep = np.r_[True, np.diff(t) != 0]
    if not keep.all():  # repeated time stamps: the first of each kept
        notes.append(f"{int((~keep).sum())} sample(s) with a repeated time stamp dropped")
        t, z = t[keep], z[keep]
    _require_increasing(t, f"{path}: XYZ/t", lambda i: f"sample {int(np.flatnonzero(keep)[i])}")
    if np.all(np.isnan(z)):
        raise HeavecompInputError(f"{path}: no usable data: every XYZ/z sample is missing")
    d_med = _nominal_dt(t, str(path))
    if math.isfinite(rate) and rate > 0:
        dt = 1.0 / rate
        if abs(d_med - dt) > 0.01 * dt:
            notes.append(f"XYZ/SampleRate {rate:g} Hz disagrees with the median time step"
                         f" {d_med:.6g} s; the time steps are used")
            dt = d_med
        else:
            notes.append(f"sample rate {rate:g} Hz (XYZ/SampleRate), dt {dt:.6g} s")
    else:
        dt = d_med
        notes.append(f"no XYZ/SampleRate; dt {dt:.6g} s from the median time step")
    start = datetime.fromtimestamp(float(t[0]), tz=UTC).strftime("%Y-%m-%d %H:%M:%S")
    notes.append(f"starts {start} UTC, {float(t[-1] - t[0]) / 3600:.2f} h")
    notes.append(_gap_note(t, z, dt))
    return HeaveRecord(t, z, dt, str(path), tuple(notes), n_infinite=n_inf)
