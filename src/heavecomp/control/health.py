"""The controller's self-check: stale inputs, a corrupt state, and the way back.

Every period the law (:func:`heavecomp.control.law.law`) checks what it is about to
use. A FAULT is declared when

* ``FAULT_MRU`` (1): no fresh, plausible MRU sample for more than ``stale_time``
  (samples lost, refused by the plausibility gate, or frozen: bit-identical for
  ``frozen_time``), or an MRU that carries an offset (re-based by the gate, or a
  one-sided level: an MRU's heave has zero mean, so a lasting offset is a sensor
  fault, never motion): no sample is fresh until it has ended
  (:mod:`heavecomp.control.gate`);
* ``FAULT_WINCH`` (2): the winch encoders give no finite, plausible (y, v) for more
  than ``stale_time`` (the compensation's part, less the operator's hoisting: |y|
  beyond twice the stroke plus 1 m, |v| beyond five times the speed limit plus
  1 m/s: no real drive gets there);
* ``FAULT_STATE`` (3): the controller's own state is not finite or outside its
  envelope: the PID's integral more than 10 command ranges from the holding spool,
  the Smith model's corrections beyond 10 strokes or 10 speed limits, the
  reference as the law uses it (faded in) beyond 100 times the MRU gate's range or
  largest rate (a corrupt predictor, not merely a poor one: after a short or gappy
  training an AR's first forecasts can be wild for a while, which the speed limiter
  and the stroke guard clip), or a command that is not finite.

A fault never gives a silent holding spool while the controller reports that it
compensates: the law then runs the fail-safe of the live loop
(:func:`heavecomp.live.safety.failsafe_command`): the last good command is held for
``hold_time``, then ramped linearly to the holding spool over ``ramp_time``. The
fault is counted and reported (``fault``, ``faults``, and the FAULT bit of a run's
flags). Once the ramp has reached the holding spool and the inputs have been fresh
for ``recover_time``, the controller re-engages by itself, bumplessly, as at a first
engagement: PID preset to the command in the valve, Smith model and (after a
state fault) the predictors reset to their trained models, the reference faded in
from zero over ``ramp_time`` and the winch's position at that moment
faded out as a displacement offset. The live loop additionally retrains a fresh
controller (:mod:`heavecomp.live.supervisor`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba

from heavecomp._validation import require_positive

__all__ = ["FaultRecovery", "FAULT_NONE", "FAULT_MRU", "FAULT_WINCH", "FAULT_STATE",
           "FAULT_NAMES", "failsafe_u", "state_ok", "winch_ok"]

FAULT_NONE, FAULT_MRU, FAULT_WINCH, FAULT_STATE = 0, 1, 2, 3
#: a fault code's name, as reported in logs and ``--json``
FAULT_NAMES = {FAULT_NONE: "none", FAULT_MRU: "mru", FAULT_WINCH: "winch",
               FAULT_STATE: "state"}


@dataclass(frozen=True)
class FaultRecovery:
    """When the controller declares a fault, and how it comes back (SI units).

    Attributes
    ----------
    stale_time : float
        Inputs (MRU or encoders) missing, refused or frozen longer than this are a
        fault [s]; shorter gaps are bridged (the last good sample is held).
    frozen_time : float
        An MRU output bit-identical for this long is frozen [s] (a real MRU's noise
        and quantisation never hold a value that long at sea).
    hold_time : float
        After a fault the last good command is held this long [s] ...
    ramp_time : float
        ... then ramped linearly to the holding spool over this time; a
        re-engagement fades the reference in over it too [s].
    recover_time : float
        Inputs fresh again for this long: the controller re-engages [s].
    """

    stale_time: float = 0.2
    frozen_time: float = 1.0
    hold_time: float = 0.2
    ramp_time: float = 2.0
    recover_time: float = 0.5

    def __post_init__(self) -> None:
        for name in ("stale_time", "frozen_time", "hold_time", "ramp_time", "recover_time"):
            require_positive(f"{name} [s]", getattr(self, name))


@numba.njit(cache=True, inline="always", error_model="numpy")
def failsafe_u(since, u_fault, u_hold, hold_time, ramp_time):
    """The command ``since`` seconds after a fault: ``u_fault`` held for ``hold_time``,
    then a linear ramp to ``u_hold`` over ``ramp_time`` [-]."""
    if since <= hold_time:
        return u_fault
    x = (since - hold_time) / ramp_time
    if x >= 1.0:
        return u_hold
    return u_fault + (u_hold - u_fault) * x


@numba.njit(cache=True, inline="always", error_model="numpy")
def winch_ok(y, v, stroke, v_limit):
    """Whether encoder readings (y [m], v [m/s]) are finite and physically possible."""
    return (math.isfinite(y) and math.isfinite(v) and abs(y) <= 2.0 * stroke + 1.0
            and abs(v) <= 5.0 * v_limit + 1.0)


@numba.njit(cache=True, inline="always", error_model="numpy")
def state_ok(integral, derivative, ratio, dist, d_slope, pos_lp, r_pos, r_vel, corr_pos,
             corr_vel, v_model, u_hold, u_span, stroke, v_limit, z_max, v_max):
    """Whether the law's state and inputs are finite and within their envelopes
    (see the module's docstring for the envelopes)."""
    for x in (integral, derivative, ratio, dist, d_slope, pos_lp, r_pos, r_vel, corr_pos,
              corr_vel, v_model):
        if not math.isfinite(x):
            return False
    return (abs(integral - u_hold) <= 10.0 * u_span + 1.0 and abs(r_pos) <= 100.0 * z_max
            and abs(r_vel) <= 100.0 * v_max and abs(corr_pos) <= 10.0 * stroke + 1.0
            and abs(corr_vel) <= 10.0 * v_limit + 1.0 and abs(v_model) <= 10.0 * v_limit + 1.0
            and abs(dist) <= 10.0 * v_limit + 1.0 and abs(pos_lp) <= 10.0 * stroke + z_max)
