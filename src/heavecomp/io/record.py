"""The measured heave record shared by every reader, and the helpers they all use.

:class:`HeaveRecord` holds times [s], heave [m] (NaN where a sample is missing),
the nominal sample period and the reader's ``notes``. ``_nominal_dt`` (median time
step) and ``_gap_note`` (the sentence on gaps that ends every reader's notes) are
shared by the format modules (:mod:`heavecomp.io.csvfile`, :mod:`heavecomp.io.cdip`,
:mod:`heavecomp.io.spotter`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from heavecomp._validation import HeavecompInputError, require_positive

__all__ = ["HeaveRecord", "GAP_FACTOR", "READ_BYTES_PER_SAMPLE"]

#: A time step longer than ``GAP_FACTOR * dt`` is a gap (a jump in the time stamps).
GAP_FACTOR = 1.5
#: Largest |heave| a reader accepts, in the file's unit (m, or mm/cm where the format says
#: so): anything larger is not a sea surface but a corrupt or mislabelled value.
HEAVE_LIMIT = 1.0e6
#: Largest |heave| [m] of a format whose unit is known (CDIP, Spotter).
HEAVE_LIMIT_M = 1.0e3
#: Largest |time stamp| [s] (about 31 700 years after 1970).
TIME_LIMIT = 1.0e12
#: Longest nominal sample period of a heave record [s].
DT_LIMIT = 60.0
#: Memory of one sample (a CSV's data row) while a reader turns a file into a record
#: [bytes]: the parsed values, the record's arrays and the gap bookkeeping. Measured
#: peak: 72 B per row of a two-column CSV (2 million rows), about 150 B per row of a
#: Spotter log; the margin is for the netCDF reader's masks and copies. A file whose
#: samples cannot fit in the memory budget (:mod:`heavecomp._budget`) is refused before
#: it is read.
READ_BYTES_PER_SAMPLE = 200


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
    n_infinite : int
        Heave values that were +-inf in the file (now NaN, missing) [-]; +-inf given in
        ``z`` are counted here too.

    Notes
    -----
    Both arrays are stored as read-only float64 copies.
    """

    t: np.ndarray
    z: np.ndarray
    dt: float
    source: str = ""
    notes: tuple[str, ...] = field(default_factory=tuple)
    n_infinite: int = 0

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
        n_inf = int(np.count_nonzero(np.isinf(z)))
        z[~np.isfinite(z)] = np.nan  # +-inf is missing too (and counted)
        t.flags.writeable = False
        z.flags.writeable = False
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "z", z)
        object.__setattr__(self, "dt", require_positive("dt [s]", self.dt))
        object.__setattr__(self, "source", str(self.source))
        object.__setattr__(self, "notes", tuple(str(n) for n in self.notes))
        object.__setattr__(self, "n_infinite", int(self.n_infinite) + n_inf)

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


def _require_increasing(t: np.ndarray, where: str, at: Callable[[int], str],
                        what: str = "time") -> None:
    """Raise unless ``t`` increases strictly; ``at(i)`` names sample ``i`` (a line, a row)."""
    d = np.diff(t)
    bad = ~(d > 0)
    if bad.any():
        i = int(np.argmax(bad)) + 1
        how = "repeats" if d[i - 1] == 0 else "goes back"
        raise HeavecompInputError(
            f"{where}, {at(i)}: {what} does not increase: it {how} ({t[i]:.12g} s after"
            f" {t[i - 1]:.12g} s)")


def _nominal_dt(t: np.ndarray, where: str = "") -> float:
    """Median positive time step [s], at most :data:`DT_LIMIT`."""
    prefix = f"{where}: " if where else ""
    d = np.diff(t)
    d = d[d > 0]
    if d.size == 0:
        raise HeavecompInputError(f"{prefix}cannot tell the sample period: fewer than two"
                                  " distinct times")
    med = float(np.median(d))
    if not (math.isfinite(med) and med <= DT_LIMIT):
        raise HeavecompInputError(f"{prefix}the median time step is {med:.4g} s; a heave record"
                                  f" is sampled at least every {DT_LIMIT:g} s (are the times"
                                  " in seconds?)")
    # absolute time stamps (e.g. epoch seconds) carry float noise of a few 1e-7 s:
    # round it away when it is within that noise
    short = float(f"{med:.6g}")
    return short if abs(short - med) <= 16.0 * float(np.spacing(np.max(np.abs(t)))) else med
