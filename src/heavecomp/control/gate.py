"""The MRU plausibility gate: one kernel for the controller, the live stream and records.

An MRU's heave output is high-pass filtered: it has zero mean by construction. A
sample that cannot be motion is refused, and a lasting offset is a sensor fault,
never motion. :func:`gate` takes one sample through these checks (all in metres, per
sample; the state is a :class:`GateState`, the limits a :class:`GateParams`):

* not finite: lost (code 1); beyond +-``z_max`` (after the offset): implausible (2);
* bit-identical to the previous raw sample ``frozen_n`` times in a row: frozen (3;
  the next changing sample is then taken as it is);
* within ``jump_max`` of the last good sample (or the first sample): taken (0);
* further: refused (2), and a *run* starts: the samples that follow and agree with
  their predecessor within ``jump_max`` continue it (a burst of outliers never
  agrees with itself, so it is never taken). A run whose first sample was within
  what the motion could have travelled since the last good one (``jump_max +
  jump_rate`` per sample without a fresh one: after an outage the motion is
  elsewhere) is the motion: taken from its second sample (but if that first sample
  was beyond the recent envelope, 2.5 RMS of the taken samples plus 0.1 m,
  the level is *suspect*: an MRU that came back with an offset; it stays suspect,
  and biased, until the level monitor, restarted there, has seen a window of it
  that is not one-sided). A run that began with a
  step beyond that is an offset (a sensor re-initialised, a bias): after ``resync``
  agreeing samples it is *re-based*, the step becoming the offset ``off`` that is
  taken off every later sample, so that the gate follows the motion through it;
* while an offset is re-based, a raw sample that agrees with the motion again (within
  ``jump_max`` of the last good sample, and closer to it than the corrected one)
  ends the offset: ``off`` back to 0, the sample taken;
* the *level monitor*: the mean and the mean sign of the taken samples, over an
  exponential window of ``1 / lvl_alpha`` samples (a running mean until it has
  seen that many). Once it has seen ``lvl_n`` samples (two windows: a window
  shorter than a long swell's period is one-sided by itself), a level whose mean
  is beyond ``lvl_min`` and whose mean sign is beyond ``lvl_sign`` is an offset
  the gate saw no step of (a bias that began in a gap, or was there from the
  start). A run that moves the level back towards zero (the offset ending) is then
  the motion, taken at once, and the monitor's memory is shifted by the step. A
  one-sided level is re-based onto zero mean (its mean since the last discontinuity,
  or the monitor's, added to the offset; what is left below ``lvl_min`` is the sea's
  own and dropped), so that a wrong re-base (the
  end of an unseen offset taken for the start of one) heals within a window.

A sample taken while an offset is re-based or the level is one-sided is code 4
(*biased*): the gate hands on its best estimate of the motion, but the MRU is
faulty, so the controller's self-check treats it as no fresh sample
(:func:`stale_time`): it declares an MRU fault and does not compensate on it, and a
training never takes it (:mod:`heavecomp.live.runtime` runs the same gate on the
stream, across controller renewals, so that a fresh controller never starts on a
level the gate has classed as an offset).

The defaults (:meth:`GateParams.for_period`): a crane tip moves less than 30 m from
its mean (Hs 16 m, the IACS table's largest, has a tip amplitude under 15 m); a
sample may not jump more than 10 m/s x dt (twice a 4 m/s wave-frequency tip
speed) plus 0.5 m (25 standard deviations of AHC-Bench's 0.02 m MRU noise); 50
agreeing samples (0.5 s at 100 Hz) make an offset; the level window is 10 s and it
judges after 20 s, with a mean beyond 0.25 m and a mean sign beyond 0.7 (a zero-mean
sea's mean sign over a 10 s exponential window stays below about 0.2 Tp / 10 s for a
sinusoid of period Tp: 0.4 for a 20 s swell).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

__all__ = ["GateParams", "GateState", "MRUGate", "gate", "stale_time", "gate_series",
           "gate_codes", "TAKEN", "LOST", "IMPLAUSIBLE", "FROZEN", "BIASED", "CODE_NAMES",
           "MRU_MAX_HEAVE", "MRU_MAX_RATE", "MRU_JUMP_NOISE", "MRU_RESYNC", "LEVEL_TIME",
           "LEVEL_MIN", "LEVEL_SIGN"]

TAKEN, LOST, IMPLAUSIBLE, FROZEN, BIASED = 0, 1, 2, 3, 4
#: a gate code's name, as counted and reported
CODE_NAMES = {TAKEN: "taken", LOST: "lost", IMPLAUSIBLE: "implausible", FROZEN: "frozen",
              BIASED: "biased"}

MRU_MAX_HEAVE = 30.0  # [m]
MRU_MAX_RATE = 10.0  # [m/s]
MRU_JUMP_NOISE = 0.5  # [m]
MRU_RESYNC = 50  # [samples]
LEVEL_TIME = 20.0  # [s] the level monitor's window (it judges once it has seen one)
LEVEL_MIN = 0.25  # [m] a mean below this is never an offset
LEVEL_SIGN = 0.8  # [-] the mean sign of a one-sided level
#: after a gap, a first sample beyond this many RMS of the taken samples plus ENVELOPE_MIN
#: makes the level suspect (a zero-mean Gaussian sea is there 1.2 % of the time)
ENVELOPE_RMS = 2.5  # [-]
ENVELOPE_MIN = 0.1  # [m] (five standard deviations of the MRU's 0.02 m noise)


class GateParams(NamedTuple):
    """The gate's limits, per sample (SI units).

    Attributes
    ----------
    z_max : float
        Largest plausible |heave| [m].
    jump_max : float
        Largest plausible change from the last good sample [m].
    jump_rate : float
        Growth of that allowance per sample without a fresh one [m].
    resync : float
        Agreeing samples after a step that make an offset (re-based) [-].
    frozen_n : float
        Bit-identical samples in a row that make a frozen MRU [-].
    lvl_alpha : float
        The level monitor's exponential weight per sample, dt / window [-].
    lvl_n : float
        Samples the monitor must have seen before it judges [-].
    lvl_min : float
        A level mean beyond this [m] ...
    lvl_sign : float
        ... with a mean sign beyond this [-] is an offset.
    """

    z_max: float
    jump_max: float
    jump_rate: float
    resync: float
    frozen_n: float
    lvl_alpha: float
    lvl_n: float
    lvl_min: float
    lvl_sign: float

    @classmethod
    def for_period(cls, dt: float, *, z_max: float = MRU_MAX_HEAVE,
                   jump_max: float | None = None, frozen_time: float = 1.0,
                   level_time: float = LEVEL_TIME) -> GateParams:
        """The defaults for samples ``dt`` [s] apart (see the module docstring).

        ``jump_max`` [m] (None: 10 m/s x dt + 0.5 m), ``frozen_time`` [s] and
        ``level_time`` [s] (the monitor's window; it judges after twice that).
        """
        jm = MRU_MAX_RATE * dt + MRU_JUMP_NOISE if jump_max is None else float(jump_max)
        n_win = max(level_time / dt, 1.0)
        return cls(float(z_max), jm, MRU_MAX_RATE * dt, float(MRU_RESYNC),
                   float(math.ceil(frozen_time / dt)), 1.0 / n_win, n_win,
                   LEVEL_MIN, LEVEL_SIGN)


class GateState(NamedTuple):
    """What the gate remembers (all floats; also stored in the controller's state array).

    Attributes
    ----------
    z_last : float
        The last good sample, less the offset [m].
    have : float
        1 once a sample was taken (else the next one is taken as it is).
    n_jump : float
        Length of the run of refused agreeing samples [-].
    z_raw : float
        The previous raw sample [m] (NaN: none).
    n_same : float
        How often in a row it repeated [-].
    n_bad : float
        Samples in a row without a fresh one [-].
    run_ok : float
        1 if the run is the motion (after a gap), 0 if it is an offset.
    off : float
        The re-based offset taken off every sample [m].
    z_jump0 : float
        The run's first sample [m].
    lvl, lvl2, lvl_s : float
        The level monitor's mean [m], mean square [m^2] and mean sign [-] of the taken
        samples.
    n_lvl : float
        Samples the monitor has seen since it (re)started (capped at ``lvl_n``) [-].
    seg_s, seg_n : float
        Sum [m] and count [-] of the taken samples since the last discontinuity (a gap,
        a re-base, the end of an offset): the mean a level re-base takes.
    sus : float
        1 while the level is suspect: the motion was taken back after a gap with a
        first sample beyond the recent envelope, and the monitor has not yet seen a
        window of it.
    biased : float
        1 while an offset is re-based, the level is one-sided, or it is suspect.
    """

    z_last: float
    have: float
    n_jump: float
    z_raw: float
    n_same: float
    n_bad: float
    run_ok: float
    off: float
    z_jump0: float
    lvl: float
    lvl2: float
    lvl_s: float
    n_lvl: float
    seg_s: float
    seg_n: float
    sus: float
    biased: float

    @classmethod
    def fresh(cls) -> GateState:
        """The state before the first sample."""
        return cls(0.0, 0.0, 0.0, math.nan, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                   0.0, 0.0, 0.0)


@numba.njit(cache=True, inline="always", error_model="numpy")
def gate(gp, g, z):
    """Sample ``z`` [m] through the gate: ``(state, code)``; the sample to use is the new
    state's ``z_last`` (the last good one for a refused sample). See the module docstring.
    """
    z_last, have, n_jump, z_raw, n_same = g.z_last, g.have, g.n_jump, g.z_raw, g.n_same
    n_bad, run_ok, off, z_jump0 = g.n_bad, g.run_ok, g.off, g.z_jump0
    lvl, lvl2, lvl_s, n_lvl, sus, biased = g.lvl, g.lvl2, g.lvl_s, g.n_lvl, g.sus, g.biased
    seg_s, seg_n = g.seg_s, g.seg_n
    code = IMPLAUSIBLE
    take = False
    cut = False  # a discontinuity: the segment starts afresh
    shift = 0.0  # the level monitor's memory moves by this (an offset that ended) [m]
    restart = False  # the level monitor starts afresh (a suspect level)
    if not math.isfinite(z):
        n_bad += 1.0
        code = LOST
    else:
        n_same = n_same + 1.0 if z == z_raw else 0.0
        agrees = abs(z - z_raw) <= gp.jump_max  # (False while z_raw is NaN)
        z_raw = z
        zc = z - off
        if n_same >= gp.frozen_n:
            have, n_jump, run_ok = 0.0, 0.0, 0.0
            n_bad = max(n_bad + 1.0, n_same)
            code = FROZEN
        elif off != 0.0 and have != 0.0 and abs(z - z_last) <= gp.jump_max and (
                abs(z - z_last) < abs(zc - z_last)):  # the re-based offset has ended
            off, zc, take, cut = 0.0, z, True, True
        elif abs(zc) > gp.z_max:
            n_jump, run_ok = 0.0, 0.0
            n_bad += 1.0
        elif have == 0.0 or abs(zc - z_last) <= gp.jump_max:
            take = True
        elif n_jump > 0.0 and agrees:  # the run goes on
            n_jump += 1.0
            step = z_jump0 - z_last
            if run_ok != 0.0:  # the motion, after a gap (2: beyond the recent envelope)
                take, cut = True, True
                restart = run_ok == 2.0
            elif biased != 0.0 and off == 0.0 and abs(lvl + step) < abs(lvl):
                take, cut = True, True  # a step back towards zero mean: the unseen
                shift = step  # offset has ended
            elif n_jump >= gp.resync:  # an offset: re-based
                off += step
                zc -= step
                take, cut = True, True
            else:
                n_bad += 1.0
        else:  # a new run: is its first sample where the motion could be by now?
            reach = abs(zc - z_last) <= gp.jump_max + gp.jump_rate * n_bad
            run_ok = 0.0
            if n_bad > 0.0 and reach:
                envelope = ENVELOPE_RMS * math.sqrt(lvl2) + ENVELOPE_MIN
                run_ok = 1.0 if (n_lvl < gp.lvl_n or abs(zc) <= envelope) else 2.0
            n_jump, z_jump0 = 1.0, zc
            n_bad += 1.0
        if take:
            if restart:
                lvl, lvl2, lvl_s, n_lvl, sus = 0.0, 0.0, 0.0, 0.0, 1.0
            if cut:
                seg_s, seg_n = 0.0, 0.0
            seg_s += zc
            seg_n += 1.0
            if shift != 0.0:
                lvl2 += 2.0 * shift * lvl + shift * shift
                lvl += shift
                lvl_s = 0.0
                sus = 0.0
            n_lvl = min(n_lvl + 1.0, gp.lvl_n)
            a = max(1.0 / n_lvl, gp.lvl_alpha)
            lvl += a * (zc - lvl)
            lvl2 += a * (zc * zc - lvl2)
            lvl_s += a * ((1.0 if zc > 0.0 else (-1.0 if zc < 0.0 else 0.0)) - lvl_s)
            judged = n_lvl >= gp.lvl_n
            one_sided = judged and abs(lvl) > gp.lvl_min and abs(lvl_s) > gp.lvl_sign
            if judged and not one_sided:
                sus = 0.0
            biased = 1.0 if (off != 0.0 or one_sided or sus != 0.0) else 0.0
            if one_sided:  # zero mean is the truth: the level is the offset, re-based
                # (onto the mean since the last discontinuity if it spans a quarter window)
                mean = seg_s / seg_n if seg_n >= 0.25 * gp.lvl_n else lvl
                off += mean
                zc -= mean
                lvl2 = max(lvl2 - 2.0 * mean * lvl + mean * mean, 0.0)
                lvl, lvl_s, seg_s, seg_n = 0.0, 0.0, 0.0, 0.0
                if abs(off) < gp.lvl_min:  # what is left is the sea's own mean
                    off = 0.0
            z_last, have, n_jump, n_bad, run_ok = zc, 1.0, 0.0, 0.0, 0.0
            code = BIASED if biased != 0.0 else TAKEN
    return GateState(z_last, have, n_jump, z_raw, n_same, n_bad, run_ok, off, z_jump0, lvl,
                     lvl2, lvl_s, n_lvl, seg_s, seg_n, sus, biased), code


@numba.njit(cache=True, inline="always", error_model="numpy")
def stale_time(g, dt):
    """How long the controller has had no fresh, unbiased MRU sample [s] (inf while the
    MRU carries an offset: a biased sample is never fresh)."""
    if g.biased != 0.0:
        return math.inf
    return g.n_bad * dt


@numba.njit(cache=True)
def _series(gp, g, z):
    out = np.empty_like(z)
    codes = np.empty(z.shape[0], dtype=np.int8)
    for k in range(z.shape[0]):
        g, code = gate(gp, g, z[k])
        out[k] = g.z_last
        codes[k] = code
    return out, codes, g


def gate_series(z: np.ndarray, gp: GateParams,
                state: GateState | None = None) -> tuple[np.ndarray, np.ndarray, GateState]:
    """``z`` [m] through the gate from ``state`` (None: a fresh one).

    Returns the samples the controller takes (a refused one replaced by the last good
    one) [m], each sample's code (int8) and the final state.
    """
    g = GateState.fresh() if state is None else state
    out, codes, g = _series(gp, g, np.ascontiguousarray(z, dtype=float))
    return out, codes, GateState(*(float(v) for v in g))


def gate_codes(z: np.ndarray, dt: float) -> np.ndarray:
    """Each sample's code (int8: 0 taken, 1 lost, 2 implausible, 3 frozen, 4 biased) of a
    record sampled every ``dt`` [s], through a fresh gate with the defaults."""
    return gate_series(z, GateParams.for_period(dt))[1]


class MRUGate:
    """The gate with its state, for a stream of samples (the live loop) [m].

    :meth:`offer` takes one sample (NaN: none this period) and returns its code;
    :attr:`z` is the sample to use; :attr:`counts` the samples of each code.
    """

    def __init__(self, dt: float, params: GateParams | None = None) -> None:
        self.params = GateParams.for_period(dt) if params is None else params
        self.state = GateState.fresh()
        self.counts = dict.fromkeys(CODE_NAMES.values(), 0)

    def offer(self, z: float) -> int:
        """Take sample ``z`` [m] (NaN: no sample this period); its code."""
        self.state, code = gate(self.params, self.state, float(z))
        self.counts[CODE_NAMES[int(code)]] += 1
        return int(code)

    def skip(self, n: int) -> None:
        """``n`` periods without a sample (as ``n`` NaN offers, at once)."""
        self.state = self.state._replace(n_bad=self.state.n_bad + float(n))
        self.counts["lost"] += int(n)

    @property
    def level(self) -> float:
        """The level monitor's mean of the taken samples [m]."""
        return float(self.state.lvl)

    @property
    def z(self) -> float:
        """The sample to use: the last good one, less the offset [m]."""
        return float(self.state.z_last)

    @property
    def biased(self) -> bool:
        """Whether the MRU carries an offset now (re-based, or a one-sided level)."""
        return bool(self.state.biased)

    @property
    def offset(self) -> float:
        """The re-based offset [m] (0: none)."""
        return float(self.state.off)
