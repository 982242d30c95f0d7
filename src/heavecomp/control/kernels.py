"""Control laws as small pure kernels, shared by the readable and the compiled controller.

Each function is numba-compiled and pure (state in, state out), so that
:class:`heavecomp.control.ahc.AHCController` (Python) and
:mod:`heavecomp.control.compiled` (the loop of the engine and of a real winch)
run the same arithmetic; the tests check the two controllers sample by sample.

- :func:`speed_limits`: the command range that keeps the hook within the rated
  speed, from the drive model and the measured speed (what a winch PLC's speed
  limiter does), not from a steady-state spool span alone;
- :func:`disturbance_update`: the measured hook speed less the Smith model's
  (delayed) speed, low-passed, and its rate: how much faster the real drive runs
  than its model (load, valve nonlinearity, gain error), extrapolated one dead
  time ahead by the speed limiter, since a command acts only that much later;
- :func:`position_hold`: the slow position correction that keeps a speed-mode
  compensation where the operator put the load.
"""

from __future__ import annotations

import numba

__all__ = ["speed_limits", "disturbance_update", "position_hold", "lowpass_coefficient"]


@numba.njit(cache=True, inline="always", error_model="numpy")
def disturbance_update(d: float, slope: float, v: float, v_model: float, alpha: float,
                       alpha_slope: float, dt: float) -> tuple[float, float]:
    """The speed disturbance v - v_model, low-passed, and its rate of change.

    ``alpha``, ``alpha_slope`` = dt / (T + dt) for the time constants of the two
    low-passes (:func:`lowpass_coefficient`). Returns (d [m/s], dd/dt [m/s^2]).
    """
    d_new = d + alpha * ((v - v_model) - d)
    slope = slope + alpha_slope * ((d_new - d) / dt - slope)
    return d_new, slope


@numba.njit(cache=True, inline="always", error_model="numpy")
def speed_limits(u_hold: float, v_limit: float, d: float, speed_per_command: float,
                 u_min: float, u_max: float) -> tuple[float, float]:
    """Command range (lo, hi) whose hook speed stays within +-``v_limit``.

    The model's steady hook speed is ``speed_per_command`` (u - u_hold); the real
    drive runs ``d`` faster (:func:`disturbance_update`), so the command may ask the
    model for v_limit - d paying out and -v_limit - d hoisting [m/s]. The range
    only ever narrows the drive's nominal one [u_min, u_max] (whatever the
    speed measurement says, the command stays within it) and always contains u_hold.
    """
    span_out = (v_limit - d) / speed_per_command
    span_in = (v_limit + d) / speed_per_command
    hi = min(max(u_hold + span_out, u_hold), u_max)
    lo = max(min(u_hold - span_in, u_hold), u_min)
    return lo, hi


@numba.njit(cache=True, inline="always", error_model="numpy")
def position_hold(lp: float, residual: float, alpha: float, time_constant: float
                  ) -> tuple[float, float]:
    """Slow position correction of a speed-mode compensation.

    ``residual`` is the load's displacement from where the operator put it, as
    measured (MRU crane-tip displacement less the winch's compensation) [m]; it is
    low-passed (``alpha`` = dt / (T_f + dt)) so that the wave-frequency residual
    and the MRU noise stay out, and returned as a speed that pays the drift back
    over ``time_constant`` [s]: v = lp / T. Returns (new low-pass state [m],
    correction speed [m/s], positive pays out).
    """
    lp = lp + alpha * (residual - lp)
    return lp, lp / time_constant


def lowpass_coefficient(dt: float, time_constant: float) -> float:
    """alpha = dt / (T + dt) of the backward-Euler first-order low-pass [-]."""
    return dt / (time_constant + dt)
