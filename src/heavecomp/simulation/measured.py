"""Measured motion through the closed loop: a heave record as the crane tip's motion.

:func:`screen_record` takes a :class:`heavecomp.io.HeaveRecord` (CSV, CDIP netCDF or
Spotter, :func:`heavecomp.io.read_record`) through the checks every record gets
before it is used, by ``simulate --motion`` and ``predict --input`` alike (io reads
files; what is plausible motion is decided here, above it):

* a flat record (every sample the same value) is refused;
* each stretch between time jumps longer than :data:`MAX_BRIDGE` goes through the
  live MRU's plausibility gate (:func:`heavecomp.control.gate.gate_codes`, on the
  record's own grid: a shorter jump's skipped samples are lost samples to it).
  Samples it classes *implausible* (beyond 30 m, or a jump no motion makes) become
  missing samples (NaN, then the gap rules below apply), counted and located in a
  warning; more than :data:`IMPLAUSIBLE_MAX` of them refuses the record. The first
  sample after a gap that the gate holds back only because the motion moved on
  during the gap (the gate takes the motion back from the second sample) is data.
  Samples it classes *biased* (the record carries an offset) are kept, with a
  warning of how long; *frozen* ones (bit-identical for 1 s) are kept and counted
  in the notes (a record quantised to 1 cm repeats at a slow crest);
* a record whose plausible samples have a std above :data:`STD_MAX` (10 m) or a range
  above :data:`RANGE_MAX` (40 m) is refused, with the option that scales it (a record
  in mm or cm read as metres); one whose Hs (4 std) is under 1 cm gets a warning;
* infinite values (already missing samples, :attr:`HeaveRecord.n_infinite`) are
  warned of;
* a record sampled below :data:`MIN_RATE_HZ`, or whose spectrum is still high at its
  Nyquist frequency (the mean density in the top :data:`ALIAS_BAND` of the band above
  :data:`ALIAS_SHARE` of its peak: the waves are aliased), gets a warning. The rate
  warning says how much of the spectrum is near the Nyquist frequency: the CDIP buoy
  record of ``shared/data/real`` (1.28 Hz) gets it with 0.2 %, i.e. little is missing.
  Warnings change nothing in the record.

:func:`record_motion` turns a (screened) record into the :class:`TipMotion` of a run at
the controller's period:

1. the record is put on its own uniform grid: a time step of ``d`` is ``round(d /
   dt)`` samples, those it skips missing, exactly like NaN samples. Gaps (missing
   samples and time jumps) of at most :data:`MAX_BRIDGE` are bridged by linear
   interpolation on that grid; across longer ones the sea is unknown, so the run takes
   the longest stretch between them (both said in the notes, with the stretch's times);
2. the record is resampled band-limited to the controller rate by polyphase
   filtering (:func:`scipy.signal.resample_poly`, Kaiser-windowed FIR whose cut-off
   is the record's Nyquist frequency), at the rational rate ratio nearest to the
   exact one (denominator <= 1000); when that ratio is not exact, the last step is a
   linear interpolation onto the exact grid (its error, ~(omega h)^2 / 8, is far
   below 1e-4 of the motion for wave frequencies);
3. speed and acceleration are the central differences of the resampled motion
   (error ~(omega dt)^2 / 6: 2e-4 relative at 0.6 Hz and 100 Hz);
4. the MRU model adds its white noise from the run's seed (0 allowed).

``kind="tip"``: the record is the crane tip's vertical motion. ``kind="vessel"``:
it is the vessel's heave at the body-frame origin; the tip's vertical motion is
heave + y_P roll - x_P pitch, and the instrument formats carry no roll or pitch, so
the tip then moves with the heave (said in the run's notes).

The oracle's preview is the record itself, ``preview`` seconds on (the last sample
held beyond the record's end).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import NamedTuple

import numpy as np

from heavecomp._validation import HeavecompInputError, require_finite, require_nonnegative
from heavecomp.io.record import HeaveRecord
from heavecomp.simulation.signals import TipMotion, streams

__all__ = ["MeasuredMotion", "ScreenedRecord", "record_motion", "screen_record",
           "MOTION_KINDS", "MAX_BRIDGE", "IMPLAUSIBLE_MAX", "MIN_RATE_HZ", "ALIAS_BAND",
           "ALIAS_SHARE", "ALIASED_BELOW_HZ", "STD_MAX", "RANGE_MAX"]

MOTION_KINDS = ("tip", "vessel")


@dataclass(frozen=True)
class MeasuredMotion:
    """A record prepared for a run: the motion and what was done to it.

    Attributes
    ----------
    motion : TipMotion
        At the controller's period, with the MRU noise added.
    duration : float
        Length of the resampled record [s].
    method : str
        How the record was resampled (for the run's output).
    notes : tuple of str
        The reader's notes and this function's (gaps bridged, kind, scale).
    source : str
        The record's file.
    rate_hz : float
        The record's own sample rate [Hz].
    stretch : str
        Where the run's stretch lies in the record when gaps longer than
        :data:`MAX_BRIDGE` cut it ("" when the run uses the whole record).
    warnings : tuple of str
        What :func:`screen_record` warned of (empty when the record came screened).
    """

    motion: TipMotion
    duration: float
    method: str
    notes: tuple[str, ...]
    source: str
    rate_hz: float
    stretch: str = ""
    warnings: tuple[str, ...] = ()

    def sea_estimate(self) -> tuple[float, float]:
        """What the record measures: (Hs = 4 std(z) [m], Tp = 1 / Welch peak [s]).

        The peak of a Welch periodogram with 256 s segments, above 0.02 Hz (swell's
        lower end); nominal figures for the run's output, not used to synthesise.
        """
        from scipy.signal import welch

        z, dt = self.motion.z, self.motion.dt
        hs = 4.0 * float(np.std(z))
        f, pxx = welch(z, fs=1.0 / dt, nperseg=min(z.size, int(round(256.0 / dt))))
        band = f > 0.02
        return hs, 1.0 / float(f[band][np.argmax(pxx[band])])


MAX_BRIDGE = 2.0
"""Longest gap bridged by linear interpolation [s]; across a longer one the sea is unknown,
and the run takes the longest stretch of the record between such gaps instead."""

IMPLAUSIBLE_MAX = 0.05
"""Largest share of a record's samples the plausibility gate may class implausible [-].
A sensor's spikes and dropouts are a few per mille of a record; beyond 5 % it is not
spikes but a wrong unit (mm read as m), a wrong column or a corrupt file, refused."""

MIN_RATE_HZ = 2.0
"""Slowest record that gets no warning [Hz]: its Nyquist frequency (1 Hz, a period of 1 s)
is well above a vessel's and crane tip's motion (periods of about 3 s and more). A wave
buoy's 1.28 Hz (CDIP, Datawell) resolves the sea to 0.64 Hz, which is enough for a
vessel's motion, but not for every record: the warning then says how much of the
record's spectrum lies near its Nyquist frequency, so that the user can judge."""

ALIASED_BELOW_HZ = 0.5
"""A Nyquist frequency below this (periods over 2 s cut off) cannot be judged by the
record's own spectrum: sea waves of 2-4 s periods would be aliased into it unseen [Hz]."""

ALIAS_BAND = 0.1
"""Top share of a record's band, below its Nyquist frequency, where :func:`screen_record`
looks for aliased waves [-]."""

ALIAS_SHARE = 0.05
"""A mean spectral density in :data:`ALIAS_BAND` above this share of the spectrum's
peak means the waves reach beyond the Nyquist frequency: aliased [-]."""

STD_MAX = 10.0
"""Largest heave std of a record [m]: 4 std is Hs, and an Hs of 40 m is above any sea (the
largest measured are about 20 m); a record beyond it is in another unit (mm, cm)."""

RANGE_MAX = 40.0
"""Largest heave range (max - min) of a record [m]: the largest individual waves measured,
crest to trough, are about 30 m (the Draupner wave: 25.6 m); beyond it, another unit."""

_HS_TINY = 0.01  # [m] a record whose Hs (4 std, std 2.5 mm) is below this gets a warning
#                  (it covers issue 19's "std < 1 mm": that is Hs < 4 mm)
_SPECTRUM_MIN = 64  # samples of the longest clean run needed to judge the spectrum
_SHOWN = 3  # places named in a warning at most


class ScreenedRecord(NamedTuple):
    """A record through :func:`screen_record`.

    Attributes
    ----------
    record : HeaveRecord
        The record, the samples the gate classed implausible now NaN (missing), the
        gate's counts appended to its notes.
    warnings : tuple of str
        One line each (the record's source first), to show the user.
    """

    record: HeaveRecord
    warnings: tuple[str, ...]


def _runs_of(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of the runs of True in ``mask``."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(),
                    strict=True))


def _on_grid(t: np.ndarray, z: np.ndarray,
             dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The record on its own uniform grid: ``(z, t, cut)`` there, and where its samples went.

    A time step ``d`` is ``round(d / dt)`` grid steps (at least one): the samples that a
    jump skips are NaN, as missing samples are. A jump that skips more than
    :data:`MAX_BRIDGE` is not filled: ``cut[i]`` marks it before grid sample ``i`` (the
    sea is unknown across it, however long it is). ``t`` on the grid: a sample's own
    time, a skipped one's ``dt`` steps after the sample before it [s].

    Returns
    -------
    zg, tg : numpy.ndarray
        Heave [m] (NaN: missing) and time [s] on the grid.
    cut : numpy.ndarray of bool
        A jump longer than :data:`MAX_BRIDGE` just before the grid sample.
    where : numpy.ndarray of int
        The grid index of each of the record's samples (returned fourth).
    """
    steps = np.maximum(np.rint(np.diff(t) / dt), 1.0)
    long_jump = (steps - 1.0) * dt > MAX_BRIDGE
    steps = np.where(long_jump, 1.0, steps).astype(np.int64)
    where = np.r_[0, np.cumsum(steps)]
    zg = np.full(int(where[-1]) + 1, np.nan)
    zg[where] = z
    owner = np.searchsorted(where, np.arange(zg.size), side="right") - 1
    tg = t[owner] + (np.arange(zg.size) - where[owner]) * dt
    cut = np.zeros(zg.size, dtype=bool)
    cut[where[1:][long_jump]] = True
    return zg, tg, cut, where


def _breaks(bad: np.ndarray, cut: np.ndarray, dt: float) -> list[tuple[int, int, str]]:
    """The gaps longer than :data:`MAX_BRIDGE` on the grid, in order, merged where they
    touch: ``(start, stop, kind)``, samples ``start..stop-1`` missing (a time jump alone:
    ``start == stop``, before sample ``start``); ``kind`` "jump", "missing" or "both"."""
    found = [(a, b, "missing") for a, b in _runs_of(bad) if (b - a) * dt > MAX_BRIDGE]
    found += [(int(j), int(j), "jump") for j in np.flatnonzero(cut)]
    merged: list[tuple[int, int, str]] = []
    for a, b, kind in sorted(found):
        if merged and a <= merged[-1][1]:
            a0, b0, k0 = merged[-1]
            merged[-1] = (a0, max(b, b0), k0 if k0 == kind else "both")
        else:
            merged.append((a, b, kind))
    return merged


def _usable(t: np.ndarray, z: np.ndarray, dt: float) -> tuple[np.ndarray, list[str], str]:
    """The record's longest stretch without a gap over :data:`MAX_BRIDGE`, short gaps
    bridged: ``(z on the grid [m], notes, stretch)`` (``stretch``: where it lies, "" for
    the whole record)."""
    notes = []
    z, tg, cut, _ = _on_grid(np.asarray(t, dtype=float), z, dt)
    bad = ~np.isfinite(z)
    breaks = _breaks(bad, cut, dt)
    stretch = ""
    if breaks:
        cuts = [0, *[x for a, b, _ in breaks for x in (a, b)], z.size]
        pieces = [(cuts[i], cuts[i + 1]) for i in range(0, len(cuts), 2)]
        a, b = max(pieces, key=lambda p: p[1] - p[0])
        good = np.flatnonzero(~bad[a:b])
        if good.size:  # the stretch's own ends, not the missing samples at its edges
            a, b = a + int(good[0]), a + int(good[-1]) + 1
        t0 = float(t[0])
        jumps = [tg[j] - tg[j - 1] for j in np.flatnonzero(cut)]
        n_runs = sum(k != "jump" for *_, k in breaks)
        what = []
        if len(jumps) == 1:
            what.append(f"a time jump of {jumps[0]:.4g} s")
        elif jumps:
            what.append(f"{len(jumps)} time jumps, the longest {max(jumps):.4g} s")
        if n_runs:
            what.append(f"{n_runs} run(s) of missing samples")
        span = (f"{tg[a] - t0:.1f} s to {tg[b - 1] - t0 + dt:.1f} s of the record's"
                f" {float(t[-1]) - t0 + dt:.0f} s")
        gaps = f"{len(breaks)} gap(s) longer than {MAX_BRIDGE:g} s ({' and '.join(what)})"
        stretch = f"the longest stretch, {span}, between {gaps}"
        notes.append(f"{gaps}: the run uses the longest stretch between them, {span}"
                     f" ({(b - a) * dt:.0f} s)")
        z = z[a:b]
        bad = bad[a:b]
    good = np.flatnonzero(~bad)
    if good.size:
        z, bad = z[good[0]:good[-1] + 1], bad[good[0]:good[-1] + 1]
    short = _runs_of(bad)
    if short:
        idx = np.arange(z.size)
        z = z.copy()
        z[bad] = np.interp(idx[bad], idx[~bad], z[~bad])
        notes.append(f"{len(short)} gap(s) of at most {MAX_BRIDGE:g} s (missing samples or"
                     " time jumps) bridged by linear interpolation")
    return z, notes, stretch


def _places(t: np.ndarray, mask: np.ndarray, t0: float) -> str:
    """Where ``mask`` is True, as times from the record's start [s] (the first few runs)."""
    runs = _runs_of(mask)
    shown = [f"{t[a] - t0:.1f} s" if b - a == 1 else f"{t[a] - t0:.1f}-{t[b - 1] - t0:.1f} s"
             for a, b in runs[:_SHOWN]]
    more = f" and {len(runs) - _SHOWN} more place(s)" if len(runs) > _SHOWN else ""
    return ", ".join(shown) + more


def _gate(record: HeaveRecord, z: np.ndarray) -> np.ndarray:
    """The plausibility gate's code of each of the record's samples ``z`` [m].

    On the record's grid (:func:`_on_grid`: the samples a short time jump skips are lost
    samples to the gate), each stretch between jumps longer than :data:`MAX_BRIDGE`
    through a fresh gate (:func:`heavecomp.control.gate.gate_codes`). A sample refused
    right after lost ones, whose next sample is taken, is the motion after an outage
    (the gate held it back only to see that the motion goes on from there): taken.
    """
    from heavecomp.control.gate import IMPLAUSIBLE, LOST, TAKEN, gate_codes

    zg, _, cut, where = _on_grid(record.t, z, record.dt)
    codes = np.empty(zg.size, dtype=np.int8)
    edges = [0, *np.flatnonzero(cut).tolist(), zg.size]
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        codes[a:b] = gate_codes(zg[a:b], record.dt)
    if codes.size >= 3:
        after_outage = np.r_[False, (codes[1:-1] == IMPLAUSIBLE) & (codes[:-2] == LOST)
                             & ~np.isin(codes[2:], (LOST, IMPLAUSIBLE)), False]
        codes[after_outage] = TAKEN
    return codes[where]


def _sampling(record: HeaveRecord) -> str:
    """A warning ("" for none) when the record is sampled too slowly for its waves."""
    from scipy.signal import welch

    rate, fn = record.sample_rate_hz, 0.5 * record.sample_rate_hz
    segs = record.segments()
    a, b = max(segs, key=lambda s: s[1] - s[0]) if segs else (0, 0)
    share = math.nan
    if b - a >= _SPECTRUM_MIN:
        z = record.z[a:b] - float(np.mean(record.z[a:b]))
        f, pxx = welch(z, fs=rate, nperseg=min(b - a, int(round(256.0 / record.dt))))
        peak = float(np.max(pxx[f > 0.02], initial=0.0))
        if peak > 0.0:
            share = float(np.mean(pxx[f >= (1.0 - ALIAS_BAND) * fn])) / peak
    src = record.source or "record"
    if share > ALIAS_SHARE:
        return (f"{src}: sampled at {rate:.4g} Hz, too slowly for its waves: its spectrum in"
                f" the top {100 * ALIAS_BAND:g} % of its band (up to its Nyquist frequency"
                f" {fn:.4g} Hz) is still {100 * share:.0f} % of its peak, so motion faster"
                f" than {fn:.4g} Hz is aliased to lower frequencies and Tp and the results"
                " are not the sea's; give a record sampled faster"
                + (f" (at least {MIN_RATE_HZ:g} Hz)" if rate < MIN_RATE_HZ else ""))
    if rate < MIN_RATE_HZ:
        if fn < ALIASED_BELOW_HZ:  # periods the sea has are beyond its reach
            judged = (f"; waves shorter than {2 * record.dt:.3g} s are common at sea and would"
                      " be aliased into longer ones, which a record cannot show: its Tp and"
                      f" the results may not be the sea's (give at least {MIN_RATE_HZ:g} Hz)")
        elif math.isfinite(share):
            judged = (f"; its spectrum near {fn:.4g} Hz is {100 * share:.1f} % of its peak,"
                      " so little wave motion is lost")
        else:
            judged = ""
        return (f"{src}: sampled at {rate:.4g} Hz, below {MIN_RATE_HZ:g} Hz: it cannot hold"
                f" motion faster than its Nyquist frequency {fn:.4g} Hz (periods under"
                f" {2 * record.dt:.3g} s: filtered out or aliased){judged}")
    return ""


def screen_record(record: HeaveRecord, *, scale: float = 1.0, column_option: str = "",
                  scale_option: str = "") -> ScreenedRecord:
    """A measured record through the checks of the module docstring, before any use.

    Parameters
    ----------
    record : HeaveRecord
        As read (:func:`heavecomp.io.read_record`).
    scale : float
        The factor the record will be used with (the gate judges metres), != 0.
    column_option, scale_option : str
        The options that would fix a refused record (``--heave-column``,
        ``--motion-scale``), named in the refusal ("": none).

    Returns
    -------
    ScreenedRecord
        The record, its implausible samples NaN, and the warnings.

    Raises
    ------
    HeavecompInputError
        One line naming the record: it is flat, or more than :data:`IMPLAUSIBLE_MAX` of
        its samples are implausible.
    """
    from heavecomp.control.gate import (
        BIASED,
        FROZEN,
        IMPLAUSIBLE,
        MRU_JUMP_NOISE,
        MRU_MAX_HEAVE,
        MRU_MAX_RATE,
    )

    src = record.source or "record"
    z = np.asarray(record.z, dtype=float) * scale
    have = np.isfinite(z)
    n = int(np.count_nonzero(have))
    if n == 0:  # nothing to judge (the readers refuse such a record, record_motion too)
        return ScreenedRecord(record, ())
    column = (f" (for a generic CSV, {column_option} names the heave column)"
              if column_option else "")
    if float(np.ptp(z[have])) == 0.0:
        raise HeavecompInputError(
            f"{src}: the record is flat: all {n} heave samples are {float(z[have][0]):g} m,"
            f" no motion; give a record of the motion{column}")
    codes = _gate(record, z)
    implausible = codes == IMPLAUSIBLE
    n_bad = int(np.count_nonzero(implausible))
    rule = (f"beyond +-{MRU_MAX_HEAVE:g} m, or a jump beyond {MRU_MAX_RATE:g} m/s x dt +"
            f" {MRU_JUMP_NOISE:g} m from the last good sample")
    convert = f" ({scale_option} 0.001 converts mm)" if scale_option else ""
    if n_bad > IMPLAUSIBLE_MAX * n:
        raise HeavecompInputError(
            f"{src}: {n_bad} of {n} heave samples ({100 * n_bad / n:.1f} %) are implausible"
            f" ({rule}), more than the {100 * IMPLAUSIBLE_MAX:g} % a sensor's spikes make:"
            f" a wrong unit, column or file; is the heave in metres{convert}?{column}")
    kept = z[have & ~implausible]
    std, span = float(np.std(kept)), float(np.ptp(kept))
    if std > STD_MAX or span > RANGE_MAX:
        raise HeavecompInputError(
            f"{src}: heave std {std:.4g} m, range {span:.4g} m: implausible for a sea's motion"
            f" in metres (std <= {STD_MAX:g} m, range <= {RANGE_MAX:g} m: an Hs of 40 m, above"
            f" any sea); is the heave in mm or cm{convert}?{column}")
    t0 = float(record.t[0])
    warnings = []
    if record.n_infinite:
        warnings.append(f"{src}: {record.n_infinite} heave value(s) are infinite (inf):"
                        " treated as missing samples (NaN), as gaps")
    if n_bad:
        warnings.append(f"{src}: {n_bad} heave sample(s) implausible ({rule}; the MRU"
                        f" plausibility gate) at {_places(record.t, implausible, t0)}: set to"
                        " NaN, as gaps")
    biased = codes == BIASED
    if biased.any():
        warnings.append(
            f"{src}: {np.count_nonzero(biased) * record.dt:.1f} s of the record carry an"
            f" offset (the MRU plausibility gate: a lasting step, or a one-sided mean) at"
            f" {_places(record.t, biased, t0)}: kept as they are")
    z_clean = np.array(record.z, dtype=float)
    z_clean[implausible] = np.nan
    hs = 4.0 * float(np.std(z[have & ~implausible]))
    if hs < _HS_TINY:
        warnings.append(f"{src}: its Hs (4 std) is only {hs:.2g} m (std {hs / 4:.2g} m):"
                        " barely any motion; is the heave in metres?")
    notes = [f"plausibility gate (the live MRU's, heavecomp.control.gate):"
             f" {n_bad} implausible sample(s) set to NaN, {np.count_nonzero(biased)} biased"
             f" and {np.count_nonzero(codes == FROZEN)} frozen (repeating) kept as data"]
    screened = HeaveRecord(record.t, z_clean, record.dt, record.source,
                           (*record.notes, *notes), n_infinite=record.n_infinite)
    rate = _sampling(screened)
    if rate:
        warnings.append(rate)
    return ScreenedRecord(screened, tuple(warnings))


def record_motion(
    record,
    dt: float,
    noise_std: float,
    preview: float,
    seed: int,
    *,
    kind: str = "tip",
    scale: float = 1.0,
    latency: float = 0.0,
    screen: bool = True,
) -> MeasuredMotion:
    """The crane-tip motion of a run from a measured heave ``record``.

    Parameters
    ----------
    record : heavecomp.io.HeaveRecord
        The measured motion [m] (gaps allowed).
    dt : float
        Controller period [s].
    noise_std : float
        MRU noise standard deviation added to every sample [m] (0: none).
    preview : float
        The oracle's look-ahead [s] (the loop's dead time).
    seed : int
        Seed of the MRU noise (the same stream as a synthetic run's).
    kind : str
        "tip" or "vessel" (see the module docstring).
    scale : float
        Factor on the record (e.g. 0.001 for a record in mm), != 0.
    latency : float
        The MRU's lag [s]: the measured sample at t_k is the motion at t_k - latency
        (linear interpolation of the resampled record; the first value before it starts).
    screen : bool
        Take the record through :func:`screen_record` first (its warnings in the
        result); False for a record that has been.
    """
    from scipy.signal import resample_poly

    if kind not in MOTION_KINDS:
        raise HeavecompInputError(f"--motion-kind must be one of {', '.join(MOTION_KINDS)},"
                                  f" got {kind!r}")
    scale = require_finite("--motion-scale", scale)
    if scale == 0.0:
        raise HeavecompInputError("--motion-scale must not be 0")
    noise_std = require_nonnegative("MRU noise std [m]", noise_std)
    warnings: tuple[str, ...] = ()
    if screen:
        record, warnings = screen_record(record, scale=scale)
    z, gap_notes, stretch = _usable(record.t, np.asarray(record.z, dtype=float), record.dt)
    if np.count_nonzero(np.isfinite(z)) < 16:
        raise HeavecompInputError(
            f"{record.source}: too few valid samples between gaps"
            f"{f' ({stretch})' if stretch else ''}; a run needs a longer record")
    z = z * scale
    z = z - float(np.mean(z))  # the motion about its mean position
    ratio = Fraction(record.dt / dt).limit_denominator(1000)
    up, down = ratio.numerator, ratio.denominator
    fine = resample_poly(z, up, down, padtype="line")  # the ends extended, not zero
    h = record.dt * down / up  # the resampled grid's step
    n = int(math.floor((z.size - 1) * record.dt / dt)) + 1
    if math.isclose(h, dt, rel_tol=1e-12):
        zs = fine[:n]
        method = (f"polyphase band-limited resampling (scipy.signal.resample_poly, ends"
                  f" padded linearly, up {up}, down {down}) from {1 / record.dt:.6g} Hz to"
                  f" {1 / dt:.6g} Hz")
    else:
        zs = np.interp(np.arange(n) * dt, np.arange(fine.size) * h, fine)
        method = (f"polyphase band-limited resampling (up {up}, down {down}) to"
                  f" {1 / h:.6g} Hz, then linear interpolation to {1 / dt:.6g} Hz")
    if zs.size < 3:
        raise HeavecompInputError(f"{record.source}: the record is too short for a run")
    vz = np.gradient(zs, dt)
    az = np.gradient(vz, dt)
    m = int(round(preview / dt))
    idx = np.minimum(np.arange(zs.size) + m, zs.size - 1)
    _, noise_rng = streams(seed)
    lagged = zs
    if latency > 0.0:
        t = np.arange(zs.size) * dt
        lagged = np.interp(t - latency, t, zs)  # left of the record: its first value
    z_meas = (lagged + noise_std * noise_rng.standard_normal(zs.size) if noise_std
              else lagged.copy())
    arrays = [np.ascontiguousarray(a) for a in (zs, vz, az, z_meas, zs[idx], vz[idx])]
    for a in arrays:
        a.flags.writeable = False
    motion = TipMotion(dt, *arrays[:4], arrays[4], arrays[5], m * dt, float(latency))
    notes = list(record.notes) + gap_notes
    if kind == "vessel":
        notes.append("kind 'vessel': the record has no roll or pitch, so the crane tip moves"
                     " with the vessel's heave")
    if scale != 1.0:
        notes.append(f"record scaled by {scale:g}")
    notes.append("derivatives: central differences of the resampled motion")
    return MeasuredMotion(motion, (zs.size - 1) * dt, method, tuple(notes), record.source,
                          1.0 / record.dt, stretch, warnings)
