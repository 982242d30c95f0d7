"""The control law of one period, written once for the readable and the compiled controller.

:func:`law` is the whole law of :class:`heavecomp.control.ahc.AHCController` as one
pure compiled kernel, composed of the component kernels:

    reference r   (the reference source's (z, dz/dt), faded in by ``fade_weight``)
    gain          g = gain_update(...)            (online true/model drive gain)
    limits        speed_limits(disturbance ahead)  (the hook within the rated speed)
    feedback      f = y + g [Smith correction]     (eq. 11-14; speed mode: v, + hold)
    command       u = pid_step(r - f, u_ff)        (eq. 9-10, feedforward u_ff)
    guard         stroke_guard(u, y + g corr)      (slow to hold before the end stop)

Its parameters are :class:`LawParams` and its state :class:`LawState`, typed
NamedTuples whose field order is also the layout in which
:mod:`heavecomp.control.compiled` stores them: nothing is numbered by hand. The
readable controller keeps a :class:`LawState` as an attribute and calls :func:`law`
from Python; the compiled controller and the simulation engine call it inside their
compiled loops. The two differ only in where the state is kept.

:func:`select_reference` picks the reference source's output by code
(the ``code`` of a :mod:`heavecomp.controllers` reference source).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba

from heavecomp.control.health import (
    FAULT_MRU,
    FAULT_STATE,
    FAULT_WINCH,
    failsafe_u,
    state_ok,
    winch_ok,
)
from heavecomp.control.kernels import (
    disturbance_update,
    fade_weight,
    gain_update,
    position_hold,
    smoothstep,
    speed_limits,
    stroke_guard,
)
from heavecomp.control.pid import pid_step
from heavecomp.controllers import REF_AR, REF_KALMAN, REF_MEASURED

__all__ = ["LawParams", "LawState", "law", "select_reference", "initial_state", "clear_reset"]


class LawParams(NamedTuple):
    """What the law reads and never writes (SI units).

    Attributes
    ----------
    dt : float
        Controller period [s].
    speed, smith, feedforward, adapt_gain : bool
        Speed compensation (else displacement); Smith correction; feedforward of the
        reference speed; online gain adaptation.
    u_hold, u_min, u_max : float
        Holding spool and the nominal command range [-].
    stroke : float
        Compensation stroke limit [m].
    inv_margin : float
        1 / the stroke guard's margin [1/m].
    velocity_gain : float
        Model hook speed per unit command at no load [m/s].
    speed_per_command : float
        Model steady hook speed per unit command at the rated load [m/s].
    v_limit : float
        Hook speed limit [m/s].
    horizon : float
        The model's dead time tau, how far ahead a command acts [s].
    kp, ti, td, n_filter : float
        PID gains (:class:`heavecomp.control.pid.PIDGains`; ti = inf: no integral).
    t_on, w_on, t_off, w_off, ramp : float
        The fade (:func:`heavecomp.control.kernels.fade_weight`) [s, -, s, -, s].
    g_lam, g_gate, g_prior, g_lo, g_hi : float
        Gain estimate: forgetting per period [-], regressor gate [m/s], prior
        weight [m^2/s^2], clip range [-].
    d_alpha : float
        Low-pass coefficient of the speed disturbance [-].
    pos_alpha, inv_pos_time : float
        Speed mode's position hold: low-pass coefficient [-], 1 / pay-back time [1/s].
    inv_dt : float
        1 / dt [1/s].
    stale_time, hold_time, fault_ramp, recover_time : float
        The self-check's :class:`heavecomp.control.health.FaultRecovery` [s].
    z_max, v_max : float
        The MRU gate's range [m] and largest rate [m/s]: the reference's envelope.
    """

    dt: float
    speed: bool
    smith: bool
    feedforward: bool
    adapt_gain: bool
    u_hold: float
    u_min: float
    u_max: float
    stroke: float
    inv_margin: float
    velocity_gain: float
    speed_per_command: float
    v_limit: float
    horizon: float
    kp: float
    ti: float
    td: float
    n_filter: float
    t_on: float
    w_on: float
    t_off: float
    w_off: float
    ramp: float
    g_lam: float
    g_gate: float
    g_prior: float
    g_lo: float
    g_hi: float
    d_alpha: float
    pos_alpha: float
    inv_pos_time: float
    inv_dt: float
    stale_time: float
    hold_time: float
    fault_ramp: float
    recover_time: float
    z_max: float
    v_max: float


class LawState(NamedTuple):
    """What the law remembers between periods (all floats: also stored as an array).

    Attributes
    ----------
    integral, derivative, e_prev, have_prev : float
        The PID's state (:class:`heavecomp.control.pid.PIDState`).
    ratio, g_num, g_den : float
        Gain estimate [-] and its weighted sums [m^2/s^2].
    last_u : float
        Last command [-].
    limited : float
        1 if the speed limit clipped the last command, 2 if the stroke guard cut
        deeper, 3 both, 0 none (the flag bits 8 and 16 of a run's traces, >> 3).
    dist, d_slope : float
        Measured-minus-model hook speed, low-passed [m/s], and its rate [m/s^2].
    pos_lp : float
        Speed mode: low-passed measured residual [m].
    fault : float
        The fault being handled (:mod:`heavecomp.control.health` code; 0: none).
    t_fault, u_fault : float
        When it was declared [s] and the last good command then [-].
    faults : float
        Faults declared so far [-].
    t_good, t_winch_bad : float
        Since when the inputs have been fresh, and since when the encoders have
        given no plausible reading [s] (inf: not so now).
    t_rec, y_off : float
        The last re-engagement after a fault [s] (-inf: none) and the winch's
        position then [m] (faded out as a displacement offset).
    reset : float
        In the period of a re-engagement the caller resets the Smith model (1), and
        after a state fault the predictors too (2), then clears it (0).
    """

    integral: float
    derivative: float
    e_prev: float
    have_prev: float
    ratio: float
    g_num: float
    g_den: float
    last_u: float
    limited: float
    dist: float
    d_slope: float
    pos_lp: float
    fault: float
    t_fault: float
    u_fault: float
    faults: float
    t_good: float
    t_winch_bad: float
    t_rec: float
    y_off: float
    reset: float


def initial_state(u_now: float) -> LawState:
    """The state at engagement: the PID's integral preset to the command in the valve
    (bumpless transfer), gain ratio 1, nothing else remembered."""
    u = float(u_now)
    inf = math.inf
    return LawState(u, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, u, 0.0, 0.0, 0.0, 0.0,
                    0.0, 0.0, u, 0.0, -inf, inf, -inf, 0.0, 0.0)


@numba.njit(cache=True, inline="always", error_model="numpy")
def select_reference(ref, zk, v_est, fc_ref, pz, pv):
    """The reference (z [m], dz/dt [m/s]) of source code ``ref``: the MRU
    sample and its speed estimate, a predictor's forecast ``fc_ref``, or the preview."""
    if ref == REF_MEASURED:
        return zk, v_est
    if ref == REF_AR or ref == REF_KALMAN:
        return fc_ref
    return pz, pv


@numba.njit(cache=True, inline="always", error_model="numpy")
def law(p, st, t, r_pos, r_vel, zk, y, v, op_y, op_v, corr_pos, corr_vel, v_model, stale):
    """One period of the law: ``(u, state)``.

    Parameters
    ----------
    p : LawParams
    st : LawState
    t : float
        Time [s].
    r_pos, r_vel : float
        The reference source's crane-tip (z, dz/dt) [m, m/s] (:func:`select_reference`).
    zk : float
        MRU crane-tip displacement (last good sample) [m].
    y, v : float
        Winch compensation displacement [m] and speed [m/s]; not finite or not
        plausible: no encoder (the last command is held; a fault after
        ``stale_time``).
    op_y, op_v : float
        Operator's commanded hook travel [m] and speed [m/s].
    corr_pos, corr_vel, v_model : float
        The Smith model's corrections and delayed speed
        (:func:`heavecomp.control.smith.smith_outputs`) [m, m/s, m/s].
    stale : float
        Time since the last fresh MRU sample [s] (0: this one is fresh).

    Returns
    -------
    u : float
        Spool command, within [u_min, u_max] and finite [-].
    state : LawState

    Notes
    -----
    The self-check of :mod:`heavecomp.control.health` runs first: a fault hands the
    period to :func:`_fail_safe`, which also re-engages once the inputs are back.
    """
    good_w = winch_ok(y - op_y, v - op_v, p.stroke, p.v_limit)  # (less the hoisting)
    t_winch_bad = st.t_winch_bad
    if good_w:
        t_winch_bad = math.inf
    elif t_winch_bad == math.inf:
        t_winch_bad = t
    fresh = good_w and stale <= p.stale_time
    t_good = st.t_good
    if not fresh:
        t_good = math.inf
    elif t_good == math.inf:
        t_good = t
    w = fade_weight(t, p.t_on, p.w_on, p.t_off, p.w_off, p.ramp)
    w_rec = 1.0 if t - st.t_rec >= p.fault_ramp else smoothstep((t - st.t_rec) / p.fault_ramp)
    w *= w_rec
    fault = st.fault
    if fault == 0.0:
        if stale > p.stale_time:
            fault = float(FAULT_MRU)
        elif t - t_winch_bad > p.stale_time:
            fault = float(FAULT_WINCH)
        elif not state_ok(st.integral, st.derivative, st.ratio, st.dist, st.d_slope,
                          st.pos_lp, w * r_pos, w * r_vel, corr_pos, corr_vel, v_model,
                          p.u_hold,
                          p.u_max - p.u_min, p.stroke, p.v_limit, p.z_max, p.v_max):
            fault = float(FAULT_STATE)
        if fault != 0.0:
            return _fail_safe(p, _declare(p, st, t, fault), t, y, op_y, t_good, t_winch_bad)
    else:
        return _fail_safe(p, st, t, y, op_y, t_good, t_winch_bad)
    if not good_w:  # an encoder gap shorter than stale_time: hold the last command
        return st.last_u, _with_health(st, st.last_u, st.limited, t_good, t_winch_bad, 0.0)
    ratio, g_num, g_den = st.ratio, st.g_num, st.g_den
    if p.adapt_gain:  # EWLS of the hook speed on the delayed model's speed
        ratio, g_num, g_den = gain_update(g_num, g_den, v_model, v, p.g_lam, p.g_gate,
                                          p.g_prior, p.g_lo, p.g_hi)
    # the real drive's excess speed over its (gain-scaled) delayed model
    dist, d_slope = disturbance_update(st.dist, st.d_slope, v, ratio * v_model, p.d_alpha,
                                       p.d_alpha, p.inv_dt)
    # a command acts one dead time later: limit it for the disturbance then
    u_lo, u_hi = speed_limits(p.u_hold, p.v_limit, dist + p.horizon * d_slope,
                              p.speed_per_command * ratio, p.u_min, p.u_max)
    pos_lp = st.pos_lp
    if p.speed:
        pos_lp, v_pos = position_hold(pos_lp, zk - (y - op_y), p.pos_alpha, p.inv_pos_time)
        r = w * r_vel + v_pos + op_v
        f = v
    else:  # (after a fault: the winch's position then, faded out)
        r = w * r_pos + op_y + (1.0 - w_rec) * st.y_off
        f = y
    corr = ratio * corr_pos
    if p.smith:  # eq. (11)-(14)
        f += ratio * corr_vel if p.speed else corr
    u_ff = w * r_vel / (p.velocity_gain * ratio) if p.feedforward else 0.0
    u, integral, derivative, e_prev, have_prev = pid_step(
        p.kp, p.ti, p.td, p.n_filter, p.dt, st.integral, st.derivative, st.e_prev,
        st.have_prev, r - f, u_ff, u_lo, u_hi)
    # speed and stroke guard on the model-predicted displacement
    u, code = stroke_guard(u, y + corr - op_y, p.u_hold, u_lo, u_hi, p.stroke, p.inv_margin)
    if not math.isfinite(u):  # never the holding spool silently: a state fault
        return _fail_safe(p, _declare(p, st, t, float(FAULT_STATE)), t, y, op_y, t_good,
                          t_winch_bad)
    return u, LawState(integral, derivative, e_prev, have_prev, ratio, g_num, g_den, u,
                       float(code), dist, d_slope, pos_lp, 0.0, st.t_fault, st.u_fault,
                       st.faults, t_good, t_winch_bad, st.t_rec, st.y_off, 0.0)


@numba.njit(cache=True, inline="always", error_model="numpy")
def clear_reset(st):
    """``st`` with its re-engagement flag cleared (the caller has reset the arrays)."""
    return _with_health(st, st.last_u, st.limited, st.t_good, st.t_winch_bad, 0.0)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _with_health(st, u, limited, t_good, t_winch_bad, reset):
    """``st`` with the last command, the input-freshness times and the reset flag."""
    return LawState(st.integral, st.derivative, st.e_prev, st.have_prev, st.ratio, st.g_num,
                    st.g_den, u, limited, st.dist, st.d_slope, st.pos_lp, st.fault,
                    st.t_fault, st.u_fault, st.faults, t_good, t_winch_bad, st.t_rec,
                    st.y_off, reset)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _declare(p, st, t, fault):
    """``st`` with fault ``fault`` declared at ``t``: the last good command is kept."""
    u = st.last_u
    if not (math.isfinite(u) and p.u_min <= u <= p.u_max):
        u = p.u_hold
    return LawState(st.integral, st.derivative, st.e_prev, st.have_prev, st.ratio, st.g_num,
                    st.g_den, u, 0.0, st.dist, st.d_slope, st.pos_lp, fault, t, u,
                    st.faults + 1.0, st.t_good, st.t_winch_bad, st.t_rec, st.y_off, 0.0)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _fail_safe(p, st, t, y, op_y, t_good, t_winch_bad):
    """A period in fault: hold, ramp to the holding spool, re-engage when inputs are back
    (at the holding spool, so that the PID's preset is that of a first engagement).

    Re-engaging presets the PID to the command in the valve and restarts the fade
    (``t_rec``) with the winch's position as an offset; a state fault also resets
    the gain estimate, the disturbance and the position hold.
    """
    since = t - st.t_fault
    u = failsafe_u(since, st.u_fault, p.u_hold, p.hold_time, p.fault_ramp)
    if since >= p.hold_time + p.fault_ramp and t - t_good >= p.recover_time:
        state_fault = st.fault == float(FAULT_STATE)
        ratio = 1.0 if state_fault else st.ratio
        g_num = 0.0 if state_fault else st.g_num
        g_den = 0.0 if state_fault else st.g_den
        pos_lp = 0.0 if state_fault else st.pos_lp
        return u, LawState(u, 0.0, 0.0, 0.0, ratio, g_num, g_den, u, 0.0, 0.0, 0.0,
                           pos_lp, 0.0, st.t_fault, st.u_fault, st.faults, t_good,
                           t_winch_bad, t, y - op_y, 1.0 + state_fault)
    return u, LawState(st.integral, st.derivative, st.e_prev, st.have_prev, st.ratio,
                       st.g_num, st.g_den, u, 0.0, st.dist, st.d_slope, st.pos_lp, st.fault,
                       st.t_fault, st.u_fault, st.faults, t_good, t_winch_bad, st.t_rec,
                       st.y_off, 0.0)
