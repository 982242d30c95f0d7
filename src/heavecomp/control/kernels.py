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
  compensation where the operator put the load;
- :func:`stroke_guard`: the clip to the speed range, slowed to the holding command
  before the stroke limit;
- :func:`smoothstep` and :func:`fade_weight`: the bumpless fade of the compensation in
  and out;
- :func:`gain_update`: the online estimate of the real drive's gain over its model's;

The kernels of the other parts live beside their readable classes: the PID of eq.
(9)-(10) in :mod:`heavecomp.control.pid`, the Smith model of eq. (11)-(14) in
:mod:`heavecomp.control.smith`, the differentiator, the AR data acquisition and the
forecast interpolation in :mod:`heavecomp.control.reference`; the law that composes
them all is :func:`heavecomp.control.law.law`.
"""

from __future__ import annotations

import numba

__all__ = ["speed_limits", "disturbance_update", "position_hold", "stroke_guard",
           "lowpass_coefficient", "smoothstep", "fade_weight", "gain_update"]



@numba.njit(cache=True, inline="always", error_model="numpy")
def disturbance_update(d: float, slope: float, v: float, v_model: float, alpha: float,
                       alpha_slope: float, inv_dt: float) -> tuple[float, float]:
    """The speed disturbance v - v_model, low-passed, and its rate of change.

    ``alpha``, ``alpha_slope`` = dt / (T + dt) for the time constants of the two
    low-passes (:func:`lowpass_coefficient`); ``inv_dt`` = 1 / dt [1/s]. Returns
    (d [m/s], dd/dt [m/s^2]).
    """
    d_new = d + alpha * ((v - v_model) - d)
    slope = slope + alpha_slope * ((d_new - d) * inv_dt - slope)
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
    inv = 1.0 / speed_per_command
    span_out = (v_limit - d) * inv
    span_in = (v_limit + d) * inv
    hi = min(max(u_hold + span_out, u_hold), u_max)
    lo = max(min(u_hold - span_in, u_hold), u_min)
    return lo, hi


@numba.njit(cache=True, inline="always", error_model="numpy")
def position_hold(lp: float, residual: float, alpha: float, inv_time: float
                  ) -> tuple[float, float]:
    """Slow position correction of a speed-mode compensation.

    ``residual`` is the load's displacement from where the operator put it, as
    measured (MRU crane-tip displacement less the winch's compensation) [m]; it is
    low-passed (``alpha`` = dt / (T_f + dt)) so that the wave-frequency residual
    and the MRU noise stay out, and returned as a speed that pays the drift back
    over a time T (``inv_time`` = 1 / T [1/s]): v = lp / T. Returns (new low-pass
    state [m], correction speed [m/s], positive pays out).
    """
    lp = lp + alpha * (residual - lp)
    return lp, lp * inv_time


@numba.njit(cache=True, inline="always", error_model="numpy")
def stroke_guard(u: float, y_pred: float, u_hold: float, u_lo: float, u_hi: float,
                 stroke: float, inv_margin: float) -> tuple[float, int]:
    """Clip ``u`` to the speed range [u_lo, u_hi], narrowed to the holding command over
    the last ``1 / inv_margin`` metres before the stroke limit.

    ``y_pred`` is the Smith model's displacement one dead time ahead [m]. Returns
    (the command, 1 if the speed limit clipped it | 2 if the stroke guard cut deeper).
    """
    room_out = min(max((stroke - y_pred) * inv_margin, 0.0), 1.0)
    room_in = min(max((stroke + y_pred) * inv_margin, 0.0), 1.0)
    hi = u_hold + (u_hi - u_hold) * room_out
    lo = u_hold - (u_hold - u_lo) * room_in
    code = (1 if (u >= u_hi or u <= u_lo) else 0) + (2 if (u > hi or u < lo) else 0)
    return min(max(u, lo), hi), code


@numba.njit(cache=True, inline="always", error_model="numpy")
def smoothstep(s: float) -> float:
    """0 for s <= 0, 1 for s >= 1, 3 s^2 - 2 s^3 between (continuous slope)."""
    s = min(max(s, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


@numba.njit(cache=True, inline="always", error_model="numpy")
def fade_weight(t: float, t_on: float, w_on: float, t_off: float, w_off: float,
                ramp: float) -> float:
    """Compensation weight at ``t``, 0 (off) .. 1 (on) [-].

    From ``t_on`` it rises from ``w_on`` (0 at a first engagement) to 1 over ``ramp``
    seconds; from ``t_off`` on (``inf``: never) it falls from ``w_off``, the weight
    reached then, to 0 over ``ramp`` seconds. Both with :func:`smoothstep`'s shape.
    """
    if t >= t_off:
        return w_off * (1.0 - smoothstep((t - t_off) / ramp))
    return w_on + (1.0 - w_on) * smoothstep((t - t_on) / ramp)


@numba.njit(cache=True, inline="always", error_model="numpy")
def gain_update(g_num: float, g_den: float, phi: float, v: float, lam: float, gate: float,
                prior: float, lo: float, hi: float) -> tuple[float, float, float]:
    """Exponentially weighted least squares of the hook speed ``v`` on the model's ``phi``.

    The ratio true drive gain / model gain: sums of phi v and phi^2 with forgetting
    ``lam`` per period, updated only while |phi| > ``gate`` [m/s] (selecting on the
    regressor does not bias least squares), with ``prior`` [m^2/s^2] of weight on
    ratio 1 and the estimate clipped to [lo, hi]. Returns (ratio, g_num, g_den).
    """
    if abs(phi) > gate:
        g_num = lam * g_num + phi * v
        g_den = lam * g_den + phi * phi
    ratio = min(max((g_num + prior) / (g_den + prior), lo), hi)
    return ratio, g_num, g_den


def lowpass_coefficient(dt: float, time_constant: float) -> float:
    """alpha = dt / (T + dt) of the backward-Euler first-order low-pass [-]."""
    return dt / (time_constant + dt)
