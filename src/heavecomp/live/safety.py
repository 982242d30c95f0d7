"""The safe stop on lost inputs, and the bumpless way back: pure functions.

When the controller's inputs (MRU samples, winch feedback) stop, the command is

    u(a) = u_last                                         for a <= hold_time
    u(a) = u_last + (u_hold - u_last) (a - hold_time) / ramp_time
                                                          up to a = hold_time + ramp_time
    u(a) = u_hold                                         after,

with ``a`` the age of the newest fresh input: first held (a short gap is ridden
out without a bump), then ramped linearly to the winch's holding spool
``u_hold`` (zero hook speed: a safe stop), then kept there.

Compensation comes back only after a fresh controller has been trained on fresh
inputs (see :mod:`heavecomp.live.runtime`, mode RETRAIN). It is engaged
bumplessly, at the start as after a loss: the controller's PID and Smith model
start from the command the valve holds, its reference fades in from zero, and in
displacement mode the winch position at that moment becomes an offset that fades
out with the same smoothstep, so that the feedback error starts at zero:

    y_fed = y - y0 (1 - s),    v_fed = v + y0 ds/dt,    s = smoothstep((t - t_r) / T_r).

The hook then moves from where it stopped, y0, to compensating around zero, a
convex combination of the two that stays within the stroke.
"""

from __future__ import annotations

import math

from heavecomp.control.kernels import smoothstep

__all__ = ["failsafe_command", "smoothstep", "fading_offset", "clip_command", "WinchGate"]


def failsafe_command(
    u_last: float, u_hold: float, age: float, hold_time: float, ramp_time: float
) -> float:
    """Command after the inputs have been missing for ``age`` seconds.

    Parameters
    ----------
    u_last : float
        Last command computed from fresh inputs [-].
    u_hold : float
        The winch's holding spool (zero speed) [-].
    age : float
        Time since the newest fresh input [s], >= 0.
    hold_time : float
        How long ``u_last`` is held [s].
    ramp_time : float
        Duration of the linear ramp to ``u_hold`` [s]; 0 steps to it at once.

    Returns
    -------
    float
        The command [-], always between ``u_last`` and ``u_hold``.
    """
    if age <= hold_time:
        return u_last
    if ramp_time <= 0.0 or age >= hold_time + ramp_time:
        return u_hold  # exactly: the caller may test for arrival
    return u_last + (u_hold - u_last) * (age - hold_time) / ramp_time


def fading_offset(y0: float, t: float, t_start: float, duration: float) -> tuple[float, float]:
    """Offset ``y0 (1 - s)`` and its rate ``-y0 ds/dt`` with s = smoothstep [m, m/s].

    Parameters
    ----------
    y0 : float
        Offset at ``t_start`` [m].
    t : float
        Time [s].
    t_start : float
        Start of the fade [s].
    duration : float
        Fade time [s], > 0.
    """
    x = (t - t_start) / duration
    if x >= 1.0:
        return 0.0, 0.0
    if x <= 0.0:
        return y0, 0.0
    ds = 6.0 * x * (1.0 - x) / duration
    return y0 * (1.0 - smoothstep(x)), -y0 * ds


def clip_command(u: float, u_min: float, u_max: float, fallback: float) -> tuple[float, bool]:
    """``u`` clipped to [u_min, u_max], ``fallback`` if not finite; and whether it changed."""
    if not math.isfinite(u):
        return fallback, True
    c = min(max(u, u_min), u_max)
    return c, c != u


class WinchGate:
    """Plausibility gate of the winch feedback: range, jump and a frozen encoder.

    A sample (y [m], v [m/s]) that arrived at ``t`` [s] is refused when

    - ``|y| > y_max`` (the stroke plus a margin: the end stops are at +-stroke);
    - ``|y - y_good| > v_max (t - t_good + period) + margin``, with ``y_good`` the last
      sample taken at ``t_good``: faster than the drive can move (the winch's rated
      speed plus a margin). After ``resync`` such refusals in a row the winch really
      is there (an encoder re-zeroed, a bias that stays): the next in-range sample
      is taken;
    - (y, v) is bit-identical to the previous ``r`` samples while the reported speed
      would have moved the winch by more than ``quantum`` meanwhile,
      ``|v| r period > quantum``, or with any v != 0 for ``r >= frozen`` samples: a
      moving winch whose position does not change, or a speed signal without its
      noise, is a frozen encoder (at rest, v = 0, repeated samples are normal; a
      frozen encoder that reports v = 0 cannot be told from a winch at rest by the
      feedback alone).

    Refused samples are counted (``refused``) and treated like lost ones (the
    supervisor holds, ramps and, after a long refusal, retrains).

    Parameters
    ----------
    y_max : float
        Largest plausible displacement [m].
    v_max : float
        Largest plausible speed [m/s].
    period : float
        Nominal sample period [s].
    margin : float
        Jump allowance on top of ``v_max`` times the elapsed time [m].
    resync : int
        Refused jumps in a row after which the next in-range sample is taken [-].
    quantum : float
        Travel the reported speed must imply before repeated samples are frozen [m]
        (above an encoder's resolution).
    frozen : int
        Repeats with a nonzero speed that are frozen whatever the speed [-].
    """

    def __init__(self, y_max: float, v_max: float, period: float, margin: float = 0.02,
                 resync: int = 10, quantum: float = 1e-3, frozen: int = 10) -> None:
        self.y_max, self.v_max, self.period = float(y_max), float(v_max), float(period)
        self.margin, self.resync, self.quantum = float(margin), int(resync), float(quantum)
        self.frozen = int(frozen)
        self._repeats = 0  # samples in a row identical to the one before
        self.refused = 0
        self._good: tuple[float, float] | None = None  # (y, t) of the last sample taken
        self._prev: tuple[float, float] | None = None  # the last sample received
        self._jumps = 0

    def check(self, y: float, v: float, t: float) -> bool:
        """Whether the sample (y [m], v [m/s]) received at ``t`` [s] is taken."""
        prev, self._prev = self._prev, (y, v)
        self._repeats = self._repeats + 1 if prev == (y, v) else 0
        ok = math.isfinite(y) and math.isfinite(v) and abs(y) <= self.y_max
        r = self._repeats
        moving = abs(v) * r * self.period > self.quantum or (v != 0.0 and r >= self.frozen)
        if ok and r and moving:
            ok = False  # frozen
        elif ok and self._good is not None:
            y0, t0 = self._good
            if abs(y - y0) > self.v_max * (t - t0 + self.period) + self.margin:
                self._jumps += 1
                ok = self._jumps > self.resync
        if ok:
            self._good, self._jumps = (y, t), 0
        else:
            self.refused += 1
        return ok
