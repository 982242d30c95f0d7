"""Reading measured heave records: generic CSV, CDIP netCDF and Sofar Spotter logs.

:func:`read_record` opens any of the supported formats and returns a
:class:`HeaveRecord`: times [s], heave [m] with NaN where a sample is missing, the
nominal sample period and the list of what the reader did to the raw file
(``notes``). Nothing is resampled or interpolated: a missing sample is NaN, a
jump in the time stamps stays a jump, and both count as gaps
(:attr:`HeaveRecord.gaps`); :meth:`HeaveRecord.segments` gives the clean runs in
between.

Formats
-------
* Generic CSV (:func:`read_heave_csv` for the strict two-column form, any
  sample rate): a header row, a time column [s] and a heave column [m].
* CDIP / Datawell netCDF4 (:func:`read_cdip_nc`, needs ``h5py``:
  ``pip install "heavecomp[data]"``).
* Sofar Spotter ``FLT`` displacement log (:func:`read_spotter_csv`).
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from heavecomp._validation import HeavecompInputError, require_positive

__all__ = [
    "HeaveRecord",
    "read_heave_csv",
    "read_record",
    "read_cdip_nc",
    "read_spotter_csv",
    "GAP_FACTOR",
    "SPOTTER_STARTUP_WINDOW_S",
]

#: A time step longer than ``GAP_FACTOR * dt`` is a gap (a jump in the time stamps).
GAP_FACTOR = 1.5

#: A Spotter filter (re)initialisation that begins within this many seconds of the
#: first valid GPS time ends the start-up: everything before it is dropped.
SPOTTER_STARTUP_WINDOW_S = 1800.0

_HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"
_NETCDF3_MAGIC = b"CDF"
_MISSING_TEXT = frozenset({"", "nan", "na", "n/a", "null", "none", "-"})
_CDIP_FILL = -999.99
_CDIP_MISSING_FLAG = 9  # CDIP/Datawell FlagPrimary: 9 = missing value
_CDIP_BAD_FLAG = 4  # FlagPrimary 4 = failed quality control
_GPS_VALID_MIN = 1.0e9  # [s since 1970] 2001-09-09: earlier GPS epoch times are no fix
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


# --- the record -----------------------------------------------------------
@dataclass(frozen=True, eq=False)
class HeaveRecord:
    """A measured heave time series, possibly with gaps.

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times [s] (float64, strictly increasing; absolute, e.g. seconds since
        1970-01-01 UTC, for the instrument formats). Missing samples that the file
        still time-stamps keep their time; jumps between samples are gaps.
    z : numpy.ndarray, shape (N,)
        Heave [m], positive up; NaN where a sample is missing.
    dt : float
        Nominal sample period [s], > 0.
    source : str
        Where the record came from (usually the file path).
    notes : tuple of str
        What the reader did (format, units converted, fill values removed, start-up
        rows dropped, gaps found, ...), one sentence each.

    Notes
    -----
    Both arrays are stored as read-only float64 copies.
    """

    t: np.ndarray
    z: np.ndarray
    dt: float
    source: str = ""
    notes: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        t = np.array(self.t, dtype=np.float64)
        z = np.array(self.z, dtype=np.float64)
        if t.ndim != 1 or z.shape != t.shape:
            raise HeavecompInputError(
                f"t and z must be 1-D of equal length, got shapes {t.shape} and {z.shape}"
            )
        if t.size < 1:
            raise HeavecompInputError("a heave record needs at least one sample")
        if not np.all(np.isfinite(t)):
            raise HeavecompInputError("t must be finite everywhere (z may be NaN)")
        if np.any(np.diff(t) <= 0.0):
            i = int(np.argmax(np.diff(t) <= 0.0))
            raise HeavecompInputError(f"t must be strictly increasing (sample {i + 1})")
        z[~np.isfinite(z)] = np.nan  # +-inf is missing too
        t.flags.writeable = False
        z.flags.writeable = False
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "z", z)
        object.__setattr__(self, "dt", require_positive("dt [s]", self.dt))
        object.__setattr__(self, "source", str(self.source))
        object.__setattr__(self, "notes", tuple(str(n) for n in self.notes))

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def sample_rate_hz(self) -> float:
        """Nominal sample rate ``1 / dt`` [Hz]."""
        return 1.0 / self.dt

    @property
    def duration_s(self) -> float:
        """Time from the first to the last sample [s]."""
        return float(self.t[-1] - self.t[0])

    @property
    def n_missing(self) -> int:
        """Number of samples whose heave is NaN."""
        return int(np.count_nonzero(np.isnan(self.z)))

    def _jumps(self) -> np.ndarray:
        """``jump[i]``: the step from sample ``i`` to ``i + 1`` exceeds ``GAP_FACTOR dt``."""
        return np.diff(self.t) > GAP_FACTOR * self.dt

    @property
    def gaps(self) -> int:
        """Number of gaps: interruptions by missing samples and/or time jumps.

        A gap is a maximal run of consecutive missing (NaN) samples and time jumps
        (steps longer than ``1.5 dt``) in the order they occur: a run of NaN samples
        counts once, a jump between two valid samples counts once, and a jump next
        to NaN samples is part of the same gap.
        """
        nan = np.isnan(self.z)
        bad = np.empty(2 * len(self) - 1, dtype=bool)
        bad[0::2] = nan
        bad[1::2] = self._jumps() | (nan[:-1] & nan[1:])  # a step inside a NaN run
        return int(np.count_nonzero(bad & ~np.r_[False, bad[:-1]]))

    def segments(self, min_length_s: float = 0.0) -> list[tuple[int, int]]:
        """Contiguous clean runs: no missing sample and no time jump inside.

        Parameters
        ----------
        min_length_s : float
            Shortest run returned [s]; a run of ``n`` samples lasts ``n * dt``.

        Returns
        -------
        list of (int, int)
            ``(start, stop)`` index pairs (``stop`` exclusive) into ``t`` and ``z``,
            in time order.
        """
        good = ~np.isnan(self.z)
        jumps = self._jumps()
        brk_before = np.r_[True, jumps | ~good[:-1]]  # sample i cannot continue i-1
        starts = np.flatnonzero(good & brk_before)
        brk_after = np.r_[jumps | ~good[1:], True]
        stops = np.flatnonzero(good & brk_after) + 1
        need = float(min_length_s)
        return [
            (int(a), int(b)) for a, b in zip(starts, stops, strict=True)
            if (b - a) * self.dt >= need - 1e-9 * self.dt
        ]

    def longest_segment_s(self) -> float:
        """Duration of the longest clean run [s] (0 if every sample is missing)."""
        segs = self.segments()
        return max(((b - a) * self.dt for a, b in segs), default=0.0)


def _gap_note(t: np.ndarray, z: np.ndarray, dt: float) -> str:
    """A sentence on the gaps of a finished record (for the ``notes``)."""
    rec = HeaveRecord(t, z, dt)
    jumps = np.diff(rec.t) > GAP_FACTOR * dt
    parts = [f"{rec.gaps} gap(s)"]
    if rec.n_missing:
        parts.append(f"{rec.n_missing} missing sample(s) (NaN)")
    if jumps.any():
        big = float(np.max(np.diff(rec.t)))
        parts.append(f"{int(jumps.sum())} time jump(s) > {GAP_FACTOR:g} dt (largest {big:.3g} s)")
    return ", ".join(parts) + f"; longest clean run {rec.longest_segment_s():.1f} s"


def _nominal_dt(t: np.ndarray) -> float:
    """Median positive time step [s]."""
    d = np.diff(t)
    d = d[d > 0]
    if d.size == 0:
        raise HeavecompInputError("cannot tell the sample period: fewer than two distinct times")
    med = float(np.median(d))
    # absolute time stamps (e.g. epoch seconds) carry float noise of a few 1e-7 s:
    # round it away when it is within that noise
    short = float(f"{med:.6g}")
    return short if abs(short - med) <= 16.0 * float(np.spacing(np.max(np.abs(t)))) else med


# --- generic CSV ----------------------------------------------------------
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
    t_list, z_list = [], []
    no_time = blank = 0
    for line, row in enumerate(rows, start=2):
        if not any(c.strip() for c in row):
            blank += 1
            continue
        tv = _cell(row[it] if it < len(row) else "")
        zv = _cell(row[iz] if iz < len(row) else "")
        if tv is None or zv is None:
            raise HeavecompInputError(
                f"{path}, line {line}: {time_column}={row[it] if it < len(row) else ''!r},"
                f" {heave_column}={row[iz] if iz < len(row) else ''!r} is not a number"
            )
        if strict and not (math.isfinite(tv) and math.isfinite(zv)):
            raise HeavecompInputError(
                f"{path}, line {line}: NaN or empty value ({time_column}={row[it]!r},"
                f" {heave_column}={row[iz] if iz < len(row) else ''!r}); remove or fill it"
                " before predicting")
        if not math.isfinite(tv):
            no_time += 1
            continue
        t_list.append(tv)
        z_list.append(zv)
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
    d = np.diff(t)
    if np.any(d <= 0):
        i = int(np.argmax(d <= 0))
        raise HeavecompInputError(
            f"{path}: time does not increase after {time_column}={t[i]!r} (row {i + 2} of data)"
        )
    dt = _nominal_dt(t)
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


# --- CDIP netCDF ----------------------------------------------------------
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
            f"cannot read the time units {units!r}; expected '<unit> since <date>'"
        )
    year, month, day, hh, mm, ss = (int(g or 0) for g in m.groups()[1:7])
    frac = float(m.group(8) or 0.0)
    base = datetime(year, month, day, hh, mm, ss, tzinfo=UTC)
    offset = (base - _UNIX_EPOCH).total_seconds() + frac
    return _TIME_UNITS[m.group(1).lower()], offset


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
        for name in ("XYZ/z", "XYZ/t"):
            if name not in fh:
                raise HeavecompInputError(
                    f"{path}: no variable {name!r}; is this a CDIP displacement (XYZ) file?"
                )
        z = np.array(fh["XYZ/z"][()], dtype=np.float64).reshape(-1)
        t_var = fh["XYZ/t"]
        t_raw = np.array(t_var[()]).reshape(-1)
        units = _attr_text(t_var.attrs["units"]) if "units" in t_var.attrs else ""
        flags = (np.array(fh["XYZ/FlagPrimary"][()]).reshape(-1)
                 if "XYZ/FlagPrimary" in fh else None)
        # SampleRate is float32: 1.28 must not become 1.2799999713897705
        rate = float(f"{np.array(fh['XYZ/SampleRate'][()]).reshape(-1)[0]:.7g}") \
            if "XYZ/SampleRate" in fh else math.nan
        station = _attr_text(fh.attrs.get("cdip_station_id", "")) or "?"
        z_units = _attr_text(fh["XYZ/z"].attrs.get("units", "m"))
    if t_raw.shape != z.shape:
        raise HeavecompInputError(f"{path}: XYZ/t and XYZ/z differ in length")
    if units:
        scale, offset = _cf_time(units)
        notes.append(f"time: XYZ/t in {units!r} converted to s since 1970-01-01 UTC")
    else:
        scale, offset = 1e-9, 0.0
        notes.append("time: XYZ/t has no units; read as nanoseconds since 1970-01-01 UTC")
    # integer nanoseconds stay exact until the (small) offset is added
    t = offset + np.asarray(t_raw, dtype=np.float64) * scale
    factor = {"m": 1.0, "meter": 1.0, "meters": 1.0, "metre": 1.0, "metres": 1.0,
              "cm": 0.01, "mm": 0.001}.get(z_units.strip().lower())
    if factor is None:
        raise HeavecompInputError(f"{path}: XYZ/z has units {z_units!r}; expected m, cm or mm")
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
        kept = np.unique(flags[~missing])
        notes.append(f"FlagPrimary values kept as data: {', '.join(str(int(v)) for v in kept)}"
                     " (1 good, 2 not evaluated, 3 questionable)")
    else:
        counts.append(f"{int(fill.sum())} fill/non-finite values (no XYZ/FlagPrimary)")
    z = z * factor
    z[missing] = np.nan
    if factor != 1.0:
        notes.append(f"heave converted from {z_units} to m")
    notes.insert(0, f"CDIP netCDF, station {station}: XYZ/z [m], {z.size} samples")
    notes.append(f"{int(missing.sum())} sample(s) set to NaN: " + ", ".join(counts)
                 + f" (fill value {_CDIP_FILL:g} never used as data)")
    keep = np.r_[True, np.diff(t) > 0]
    if not keep.all():
        # drop repeated/backward time stamps (keeps the first of each)
        keep = t > np.maximum.accumulate(np.r_[-np.inf, t[:-1]])
        notes.append(f"{int((~keep).sum())} sample(s) with non-increasing time dropped")
        t, z = t[keep], z[keep]
    if np.all(np.isnan(z)):
        raise HeavecompInputError(f"{path}: no usable data: every XYZ/z sample is missing")
    d_med = _nominal_dt(t)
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
    return HeaveRecord(t, z, dt, str(path), tuple(notes))


# --- Sofar Spotter FLT ----------------------------------------------------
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
    6. *Time stamps*: rows whose GPS time does not exceed the previous kept row's
       are dropped (duplicated or backward stamps); jumps longer than 1.5 dt are
       left as they are (gaps), nothing is resampled.
    """
    path = Path(path)
    if not path.is_file():
        raise HeavecompInputError(f"file not found: {path}; give the path of a Spotter FLT CSV")
    window = require_positive("startup_window_s [s]", startup_window_s)
    header, rows = _open_csv(path)
    names = {"millis": "millis", "gps": "GPS_Epoch_Time(s)", "x": "outx(mm)",
             "y": "outy(mm)", "z": "outz(mm)"}
    for c in (names["gps"], names["z"]):
        if c not in header:
            raise HeavecompInputError(
                f"{path}: no column {c!r} (columns: {', '.join(header) or 'none'});"
                " not a Spotter FLT log"
            )
    col = {k: header.index(v) for k, v in names.items() if v in header}
    i_flag = len([h for h in header if h])  # the unnamed column after the named ones
    n_raw = len(rows)
    gps, z, init = [], [], []
    odd = 0
    for row in rows:
        if len(row) <= max(col.values()):
            odd += 1
            continue
        vals = {k: _cell(row[i]) for k, i in col.items()}
        if any(v is None or not math.isfinite(v) for k, v in vals.items() if k in ("gps", "z")):
            odd += 1  # also a repeated header line
            continue
        flag = row[i_flag].strip().upper() if i_flag < len(row) else ""
        zeros = all(vals.get(k) == 0.0 for k in ("x", "y", "z"))
        gps.append(vals["gps"])
        z.append(vals["z"])
        init.append("I" in flag or zeros)
    t = np.array(gps, dtype=float)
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
    if (~valid).any():
        notes.append(f"{int((~valid).sum())} later row(s) without a valid GPS time dropped")
        t, zz, is_init = t[valid], zz[valid], is_init[valid]
    if is_init.any():
        notes.append(f"{int(is_init.sum())} later filter-initialisation row(s) set to NaN")
        zz[is_init] = np.nan
    if t.size:
        keep = t > np.maximum.accumulate(np.r_[-np.inf, t[:-1]])
        if not keep.all():
            notes.append(f"{int((~keep).sum())} row(s) with duplicated or non-increasing"
                         " GPS time dropped")
            t, zz = t[keep], zz[keep]
    if t.size < 4 or np.all(np.isnan(zz)):
        raise HeavecompInputError(f"{path}: no usable data after the start-up rows")
    dt = _nominal_dt(t)
    notes.append(f"sample period {dt:.6g} s ({1 / dt:.6g} Hz, median GPS time step;"
                 " not resampled)")
    notes.append(_gap_note(t, zz, dt))
    return HeaveRecord(t, zz, dt, str(path), tuple(notes))


# --- dispatch -------------------------------------------------------------
def read_record(
    path: Path | str, time_column: str = "time", heave_column: str = "heave"
) -> HeaveRecord:
    """Read a heave record of any supported format.

    Parameters
    ----------
    path : Path or str
        * ``.nc`` or any HDF5 file: CDIP netCDF4 (:func:`read_cdip_nc`);
        * a CSV whose header has ``outz(mm)``: Sofar Spotter (:func:`read_spotter_csv`);
        * any other CSV: generic, with a header row, ``time_column`` [s] and
          ``heave_column`` [m]; any sample rate; empty or NaN heave cells are missing
          samples (NaN, counted as gaps), rows without a time are dropped.
    time_column, heave_column : str
        Column names for the generic CSV (ignored for the instrument formats).

    Returns
    -------
    HeaveRecord

    Raises
    ------
    HeavecompInputError
        One line: missing file, unknown/unsupported format, missing column,
        non-numeric values or decreasing time in a generic CSV, no usable data.
    """
    path = Path(path)
    if not path.is_file():
        raise HeavecompInputError(f"file not found: {path}; give the path of a heave record")
    try:
        with path.open("rb") as fh:
            head = fh.read(4096)
    except OSError as exc:
        raise HeavecompInputError(f"{path}: cannot read ({exc.strerror})") from None
    if head.startswith(_HDF5_MAGIC):
        return read_cdip_nc(path)
    if path.suffix.lower() == ".nc":
        if head.startswith(_NETCDF3_MAGIC):
            raise HeavecompInputError(
                f"{path}: netCDF3 classic format is not supported; convert it to netCDF4"
            )
        raise HeavecompInputError(f"{path}: not a netCDF4/HDF5 file")
    first = head.decode("utf-8", errors="replace").splitlines()
    if first and "outz(mm)" in first[0]:
        return read_spotter_csv(path)
    return _read_generic_csv(path, time_column, heave_column)
