"""The AHC controller compiled: one numba call per period, for simulation and real time.

:class:`CompiledController` is :class:`heavecomp.control.ahc.AHCController`
with its state flattened into float arrays (:class:`ControllerArrays`) and its
period split into two compiled functions:

* :func:`measure` (every MRU sample, engaged or not): the speed estimate
  (filtered differentiator), the steady-state Kalman filter on the MRU samples,
  the AR data acquisition (block means) with its recursive least-squares
  update (eq. 24-25) and forecast (eq. 28);
* :func:`command` (every period while engaged): the reference (measured, AR
  forecast tau ahead, Kalman forecast or a handed-in preview), the online
  valve-gain estimate, the Smith correction (eq. 11-14), the PID of eq.
  (9)-(10) with anti-windup, the feedforward, the speed and stroke guard, and
  the update of the Smith predictor's two model copies.

Both are compositions of small kernels: the ones without arrays (``differentiate_``,
``law_``, ``smith_update`` on the Smith model as a tuple of floats) and the ones
that need arrays (``acquire_``, ``forecast_``: the predictors; ``delay_push``: the
model's delay line, not inlined). The engine's loop calls the same kernels, the
array ones only where the controller has a predictor: every array handed to an
inlined numba function costs two atomic reference-count operations per period,
which made up 40 % of the loop's time before this split.

The simulation engine (:mod:`heavecomp.simulation.kernel`) calls the same two
functions inside its compiled loop, so the controller that is simulated is the
controller that runs a winch; a test checks both against the readable
:class:`AHCController` sample by sample. Training (AIC order selection, the
Kalman model fit) happens once, in Python, at :meth:`CompiledController.engage`.

The arrays are owned by the controller; the compiled functions do no input
checking. :meth:`CompiledController.step` never returns NaN or a command outside
the drive's command limits: a non-finite MRU sample is replaced by the last good
one, and non-finite encoder readings make the controller send the holding spool
for that period (its PID and estimates are left untouched).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from heavecomp.control.ahc import (
    GAIN_BOUNDS,
    GAIN_GATE,
    GAIN_MEMORY,
    GAIN_PRIOR,
    AHCController,
    ControllerConfig,
    smoothstep,
)
from heavecomp.control.kernels import (
    disturbance_update,
    position_hold,
    speed_limits,
    stroke_guard,
)
from heavecomp.control.pid import PIDGains
from heavecomp.hydraulics import GRAVITY
from heavecomp.plant import DiscreteDrive
from heavecomp.predict._kernels import ar_forecast, rls_update

__all__ = [
    "ControllerArrays", "CompiledController", "measure", "command", "measure_", "command_",
    "differentiate_", "acquire_", "forecast_", "law_", "delay_push", "smith_update", "step",
    "REF_CODE",
]

# reference codes
REF_MEASURED, REF_AR, REF_PREVIEW, REF_KALMAN = 0, 1, 2, 3
REF_CODE = {
    "measured": REF_MEASURED, "ar": REF_AR, "oracle": REF_PREVIEW,
    "kalman": REF_KALMAN, "wiener": REF_PREVIEW,  # wiener: Wiener forecasts as preview
}

# parameter vector ``p`` (floats; flags are 0/1, counts are whole numbers)
(P_DT, P_SPEED, P_SMITH, P_REF, P_FF, P_T_ON, P_U_HOLD, P_U_MIN, P_U_MAX, P_STROKE,
 P_MARGIN, P_VGAIN, P_RAMP, P_KP, P_TI, P_TD, P_NF, P_DB0, P_DB1, P_DB2, P_DA1, P_DA2,
 P_LAM, P_DEC, P_HORIZON, P_USE_KF, P_PREFILTER, P_ADAPT, P_G_LAM, P_G_PRIOR, P_G_GATE,
 P_G_LO, P_G_HI, P_K_ON, P_K_OFF, P_K_BLK0, P_M_MODEL, P_W_OFF, P_VLIM, P_SPC, P_D_ALPHA,
 P_POS_ALPHA, P_INV_POS_T, P_M_SPLIT, P_INV_DT, P_INV_MARGIN) = range(46)
N_PARAMS = 46
# state vector ``s``
(S_INTEG, S_DERIV, S_E_PREV, S_HAVE_PREV, S_X1, S_X2, S_Y1, S_Y2, S_ACC, S_T_LAST,
 S_RATIO, S_G_NUM, S_G_DEN, S_IM, S_LAST_U, S_LIMITED, S_Z_LAST, S_DIST, S_POS_LP,
 S_DSLOPE) = range(20)
N_STATE = 20
NEVER = 1e18  # k_off while compensation has not been switched off


class ControllerArrays(NamedTuple):
    """Everything :func:`measure` and :func:`command` read and write (float64 arrays).

    ``p`` are the parameters and ``s`` the scalar state (indices ``P_*`` and
    ``S_*`` of this module); ``smith`` the Smith model as a tuple of floats
    (:func:`smith_tuple`: the delay-free copy's period step, the delayed copy's
    split steps, the output rows), ``xf``/``xs`` the two copies' states (the
    compiled functions carry them as tuples, in registers) and ``ring`` the
    model's dead-time delay line; ``a, P, hist, fc`` the AR
    model (size 0: none) and its forecasts; ``kf_*`` the steady-state Kalman
    filter (size 1, unused, when the controller has none).
    """

    p: np.ndarray
    s: np.ndarray
    smith: tuple
    xf: np.ndarray
    xs: np.ndarray
    ring: np.ndarray
    a: np.ndarray
    P: np.ndarray
    hist: np.ndarray
    fc: np.ndarray
    kf_phi: np.ndarray
    kf_gain: np.ndarray
    kf_c: np.ndarray
    kf_x: np.ndarray
    kf_rowp: np.ndarray
    kf_rowv: np.ndarray
    kf_tmp: np.ndarray


# layout of the Smith model tuple (smith_tuple): three ZOH steps of 24 floats (phi
# row-major, then gam's rows (u, g)), then the output rows' entries that the law reads
SM_FAST, SM_A, SM_B, SM_CPOS, SM_CVEL = 0, 24, 48, 72, 73


@numba.njit(cache=True, inline="always")
def zoh4(m, o, x, u, d):
    """phi @ x + gam @ (u, d) for 4 states; phi = m[o:o+16] row-major, gam = m[o+16:o+24].

    ``m`` is a tuple of floats and ``x`` a 4-tuple: no arrays, so the compiled loop
    keeps both in registers (an array handed to an inlined function costs reference
    counting in every period).
    """
    x0, x1, x2, x3 = x
    return (m[o + 16] * u + m[o + 17] * d + m[o] * x0 + m[o + 1] * x1 + m[o + 2] * x2
            + m[o + 3] * x3,
            m[o + 18] * u + m[o + 19] * d + m[o + 4] * x0 + m[o + 5] * x1 + m[o + 6] * x2
            + m[o + 7] * x3,
            m[o + 20] * u + m[o + 21] * d + m[o + 8] * x0 + m[o + 9] * x1 + m[o + 10] * x2
            + m[o + 11] * x3,
            m[o + 22] * u + m[o + 23] * d + m[o + 12] * x0 + m[o + 13] * x1 + m[o + 14] * x2
            + m[o + 15] * x3)


@numba.njit(cache=True, inline="always")
def smith_update(sm, xf, xs, u, u1, u2, split):
    """Both Smith model copies one period on: the delay-free one under ``u``, the
    delayed one under ``u1`` for the dead time's fraction, then ``u2`` (``split``
    False: a whole number of periods of dead time, the first part is the identity)."""
    xf = zoh4(sm, SM_FAST, xf, u, GRAVITY)
    if split:
        xs = zoh4(sm, SM_A, xs, u1, GRAVITY)
    xs = zoh4(sm, SM_B, xs, u2, GRAVITY)
    return xf, xs


def smith_tuple(model: DiscreteDrive) -> tuple[float, ...]:
    """The Smith model of :func:`smith_update` and the law (layout ``SM_*``) as floats."""
    def step(phi, gam):
        return [*np.asarray(phi, dtype=float).ravel(), *np.asarray(gam, dtype=float).ravel()]

    fast = step(model.phi_b @ model.phi_a, model.phi_b @ model.gam_a + model.gam_b)
    out = (fast + step(model.phi_a, model.gam_a) + step(model.phi_b, model.gam_b)
           + [float(model.c_pos[2]), float(model.c_vel[3])])
    return tuple(float(v) for v in out)


@numba.njit(cache=True, inline="always")
def smooth(s):
    """Smoothstep 3 s^2 - 2 s^3 on [0, 1], clamped outside."""
    s = min(max(s, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


@numba.njit(cache=True, inline="always")
def _interp(f, h):
    h = min(max(h, 0.0), f.shape[0] - 1.000001)
    j = int(h)
    w = h - j
    return (1.0 - w) * f[j] + w * f[j + 1]


@numba.njit(cache=True)
def params_tuple(p):
    """The parameter vector as a tuple (see :data:`N_PARAMS`).

    Loop-invariant values the compiler can keep in registers: an array element
    must be re-read after every store to any array, which may alias it.
    """
    return (p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11], p[12],
            p[13], p[14], p[15], p[16], p[17], p[18], p[19], p[20], p[21], p[22], p[23], p[24],
            p[25], p[26], p[27], p[28], p[29], p[30], p[31], p[32], p[33], p[34], p[35], p[36],
            p[37], p[38], p[39], p[40], p[41], p[42], p[43], p[44], p[45])


@numba.njit(cache=True, inline="always")
def load_state(s):
    """The state vector as locals: (measurement tuple, controller tuple, ring index).

    The compiled loops carry the state in these tuples, i.e. in registers: a state
    kept in an array element must be re-read after every store to any array (they
    may alias), which made the loop about 1.7 times slower.
    """
    m = (s[S_Z_LAST], s[S_X1], s[S_X2], s[S_Y1], s[S_Y2], s[S_ACC], s[S_T_LAST])
    c = (s[S_INTEG], s[S_DERIV], s[S_E_PREV], s[S_HAVE_PREV], s[S_RATIO], s[S_G_NUM],
         s[S_G_DEN], s[S_LAST_U], s[S_LIMITED], s[S_DIST], s[S_POS_LP], s[S_DSLOPE])
    return m, c, int(s[S_IM])


@numba.njit(cache=True, inline="always")
def store_state(s, m, c, im):
    """Write the locals of :func:`load_state` back into the state vector ``s``."""
    s[S_Z_LAST], s[S_X1], s[S_X2], s[S_Y1], s[S_Y2], s[S_ACC], s[S_T_LAST] = m
    (s[S_INTEG], s[S_DERIV], s[S_E_PREV], s[S_HAVE_PREV], s[S_RATIO], s[S_G_NUM],
     s[S_G_DEN], s[S_LAST_U], s[S_LIMITED], s[S_DIST], s[S_POS_LP], s[S_DSLOPE]) = c
    s[S_IM] = float(im)


@numba.njit(cache=True, inline="always")
def load_smith(xf, xs):
    """The Smith model copies' states as two 4-tuples (see :func:`load_state`)."""
    return (xf[0], xf[1], xf[2], xf[3]), (xs[0], xs[1], xs[2], xs[3])


@numba.njit(cache=True, inline="always")
def store_smith(xf_arr, xs_arr, xf, xs):
    """Write the tuples of :func:`load_smith` back."""
    xf_arr[0], xf_arr[1], xf_arr[2], xf_arr[3] = xf
    xs_arr[0], xs_arr[1], xs_arr[2], xs_arr[3] = xs


@numba.njit(cache=True, inline="always", error_model="numpy")
def differentiate_(p, m, zk):
    """The MRU sample's part of a period without arrays: the filtered differentiator.

    Returns ``(v_est, zk, m)``: the speed estimate [m/s], the sample used [m] (the
    last good one if ``zk`` is not finite) and the new measurement tuple.
    """
    z_last, x1, x2, y1, y2, acc, t_last = m
    if not math.isfinite(zk):  # a lost or corrupt sample: hold the last good one
        zk = z_last
    v_est = p[P_DB0] * zk + p[P_DB1] * x1 + p[P_DB2] * x2 - p[P_DA1] * y1 - p[P_DA2] * y2
    return v_est, zk, (zk, zk, x1, v_est, y1, acc, t_last)


@numba.njit(cache=True, inline="always", error_model="numpy")
def acquire_(p, m, a, P, hist, fc, kf_phi, kf_gain, kf_c, kf_x, kf_tmp, k, zk):
    """The predictors' part of a period: the steady-state Kalman filter and the AR data
    acquisition (block means, RLS update eq. 24-25, forecast eq. 28); returns ``m``."""
    z_last, x1, x2, y1, y2, acc, t_last = m
    nk = kf_x.shape[0]
    if p[P_USE_KF] != 0.0 and k >= p[P_K_ON]:  # steady-state Kalman filter
        innov = zk
        tmp = kf_tmp
        for i in range(nk):
            acc_i = 0.0
            for j in range(nk):
                acc_i += kf_phi[i, j] * kf_x[j]
            tmp[i] = acc_i
            innov -= kf_c[i] * acc_i
        for i in range(nk):
            kf_x[i] = tmp[i] + kf_gain[i] * innov
    if a.shape[0] > 0 and k >= p[P_K_BLK0]:  # AR data acquisition: block means
        if p[P_PREFILTER] != 0.0:  # the AR sees the Kalman-filtered motion
            zf = 0.0
            for i in range(nk):
                zf += kf_c[i] * kf_x[i]
            acc += zf
        else:
            acc += zk
        dec = int(p[P_DEC])
        if k % dec == dec - 1:
            value = acc / dec
            acc = 0.0
            t_last = (k - 0.5 * (dec - 1)) * p[P_DT]
            rls_update(a, P, hist, value, p[P_LAM])  # eq. (24)-(25)
            fc[0] = value
            ar_forecast(a, hist, fc.shape[0] - 1, fc[1:])  # eq. (28)
    return (z_last, x1, x2, y1, y2, acc, t_last)


@numba.njit(cache=True, inline="always", error_model="numpy")
def measure_(p, m, a, P, hist, fc, kf_phi, kf_gain, kf_c, kf_x, kf_tmp, k, zk):
    """:func:`measure` on unpacked arrays: :func:`differentiate_` then :func:`acquire_`.

    Returns ``(v_est, zk, m)``. (The engine's loop calls the two parts itself, the
    second only for controllers with a predictor.)
    """
    v_est, zk, m = differentiate_(p, m, zk)
    return v_est, zk, acquire_(p, m, a, P, hist, fc, kf_phi, kf_gain, kf_c, kf_x, kf_tmp, k, zk)


@numba.njit(cache=True)
def measure(c, k, zk):
    """Take MRU sample ``zk`` [m] at sample index ``k``; returns the speed estimate [m/s]."""
    m, cs, im = load_state(c.s)
    v_est, _, m = measure_(params_tuple(c.p), m, c.a, c.P, c.hist, c.fc, c.kf_phi, c.kf_gain,
                           c.kf_c, c.kf_x, c.kf_tmp, k, zk)
    store_state(c.s, m, cs, im)
    return v_est


@numba.njit(cache=True, inline="always", error_model="numpy")
def forecast_(p, m, fc, kf_x, kf_rowp, kf_rowv, k):
    """The predictor's reference (z, dz/dt) at t + tau: the AR forecast (eq. 28,
    interpolated between block means) or the Kalman preview; (0, 0) for the others."""
    ref = int(p[P_REF])
    if ref == REF_AR:
        dt = p[P_DT]
        dec = p[P_DEC]
        hh = (k * dt + p[P_HORIZON] - m[6]) / (dt * dec)
        return _interp(fc, hh), (_interp(fc, hh + 0.5) - _interp(fc, hh - 0.5)) / (dt * dec)
    if ref == REF_KALMAN:
        r_pos = 0.0
        r_vel = 0.0
        for i in range(kf_x.shape[0]):
            r_pos += kf_rowp[i] * kf_x[i]
            r_vel += kf_rowv[i] * kf_x[i]
        return r_pos, r_vel
    return 0.0, 0.0


@numba.njit(cache=True, inline="always", error_model="numpy")
def law_(p, cs, sm, xf, xs, k, zk, v_est, y, v, op_y, op_v, fc_ref, pz, pv):
    """The control law of one period, without arrays: ``(u, cs)``.

    The reference (measured ``zk``/``v_est``, the predictor's ``fc_ref`` from
    :func:`forecast_`, or the preview ``pz``/``pv``), the fade, the online
    valve-gain estimate, the speed limits, the position hold, the Smith correction
    (eq. 11-14) from the model copies' states ``xf``/``xs``, the feedforward, the
    PID of eq. (9)-(10) with anti-windup and the stroke guard.
    """
    (integ, deriv, e_prev, have_prev, ratio, g_num, g_den, last_u, limited, dist, pos_lp,
     d_slope) = cs
    dt = p[P_DT]
    t = k * dt
    u_hold = p[P_U_HOLD]
    if not (math.isfinite(y) and math.isfinite(v)):
        u = u_hold  # no encoder: hold the load, leave the loop's state alone
        limited = 1.0
    else:
        ref = int(p[P_REF])
        if ref == REF_MEASURED:
            r_pos = zk
            r_vel = v_est
        elif ref == REF_AR or ref == REF_KALMAN:
            r_pos, r_vel = fc_ref
        else:
            r_pos = pz
            r_vel = pv
        w = smooth((t - p[P_T_ON]) / p[P_RAMP])
        if k >= p[P_K_OFF]:  # fading out from the weight reached at k_off
            w = p[P_W_OFF] * (1.0 - smooth((t - p[P_K_OFF] * dt) / p[P_RAMP]))
        if p[P_ADAPT] != 0.0:  # EWLS gain ratio: hook speed on the delayed model's speed
            phi = sm[SM_CVEL] * xs[3]
            if abs(phi) > p[P_G_GATE]:
                g_num = p[P_G_LAM] * g_num + phi * v
                g_den = p[P_G_LAM] * g_den + phi * phi
            ratio = min(max((g_num + p[P_G_PRIOR]) / (g_den + p[P_G_PRIOR]), p[P_G_LO]),
                        p[P_G_HI])
        # the real drive's excess speed over its (gain-scaled) delayed model
        dist, d_slope = disturbance_update(dist, d_slope, v, ratio * (sm[SM_CVEL] * xs[3]),
                                           p[P_D_ALPHA], p[P_D_ALPHA], p[P_INV_DT])
        # a command acts one dead time later: limit it for the disturbance then
        u_min, u_max = speed_limits(u_hold, p[P_VLIM], dist + p[P_HORIZON] * d_slope,
                                    p[P_SPC] * ratio, p[P_U_MIN], p[P_U_MAX])
        if p[P_SPEED] != 0.0:
            pos_lp, v_pos = position_hold(pos_lp, zk - (y - op_y), p[P_POS_ALPHA],
                                          p[P_INV_POS_T])
            r = w * r_vel + v_pos + op_v
            f = v
        else:
            r = w * r_pos + op_y
            f = y
        corr_pos = ratio * (sm[SM_CPOS] * (xf[2] - xs[2]))
        if p[P_SMITH] != 0.0:  # eq. (11)-(14)
            if p[P_SPEED] != 0.0:
                f += ratio * (sm[SM_CVEL] * (xf[3] - xs[3]))
            else:
                f += corr_pos
        u_ff = w * r_vel / (p[P_VGAIN] * ratio) if p[P_FF] != 0.0 else 0.0
        # PID, eq. (9)-(10): filtered derivative, conditional-integration anti-windup
        e = r - f
        kp = p[P_KP]
        td = p[P_TD]
        if td > 0.0 and have_prev != 0.0:
            tf = td / p[P_NF]
            deriv = (tf * deriv + td * (e - e_prev)) / (tf + dt)
        e_prev = e
        have_prev = 1.0
        integ_new = integ
        if p[P_TI] < 1e300:
            integ_new += kp * dt / p[P_TI] * e
        u = kp * (e + deriv) + integ_new + u_ff
        if (u > u_max and e > 0.0) or (u < u_min and e < 0.0):
            u = kp * (e + deriv) + integ + u_ff
        else:
            integ = integ_new
        u = min(max(u, u_min), u_max)
        # speed and stroke guard on the model-predicted displacement
        y_pred = y + corr_pos - op_y
        u, code = stroke_guard(u, y_pred, u_hold, u_min, u_max, p[P_STROKE], p[P_INV_MARGIN])
        limited = float(code)  # 1: the speed limit clipped it; 2: the stroke guard cut deeper
        if not math.isfinite(u):
            u = u_hold
    return u, (integ, deriv, e_prev, have_prev, ratio, g_num, g_den, u, limited, dist, pos_lp,
               d_slope)


@numba.njit(cache=True)
def delay_push(ring, im, u):
    """Push ``u`` into the Smith model's dead-time line: ``(u1, u2, im)``.

    ``ring`` holds u[k-m-1] .. u[k-1] with ``im`` at the oldest: u1 = u[k-m-1] acts
    for the dead time's fraction of the period, u2 = u[k-m] for the rest. (Not
    inlined: an array handed to an inlined function costs reference counting in
    every period of the loop around it.)
    """
    u1 = ring[im]
    ring[im] = u
    im += 1
    if im == ring.shape[0]:
        im = 0
    return u1, ring[im], im


@numba.njit(cache=True, inline="always", error_model="numpy")
def command_(p, m, cs, im, sm, xf, xs, ring, fc, kf_x, kf_rowp, kf_rowv, k, zk, v_est, y, v,
             op_y, op_v, pz, pv):
    """:func:`command` on unpacked arrays and the state tuples: the reference
    (:func:`forecast_`), the law (:func:`law_`), the delay line and the Smith model
    copies (:func:`smith_update`). Returns ``(u, cs, im, xf, xs)``."""
    fc_ref = forecast_(p, m, fc, kf_x, kf_rowp, kf_rowv, k)
    u, cs = law_(p, cs, sm, xf, xs, k, zk, v_est, y, v, op_y, op_v, fc_ref, pz, pv)
    u1, u2, im = delay_push(ring, im, u)
    xf, xs = smith_update(sm, xf, xs, u, u1, u2, p[P_M_SPLIT] != 0.0)
    return u, cs, im, xf, xs


@numba.njit(cache=True)
def command(c, k, zk, v_est, y, v, op_y, op_v, pz, pv):
    """One engaged period at sample ``k``: the spool command [-] (also in ``s[S_LAST_U]``).

    ``zk`` and ``v_est`` come from :func:`measure` of the same sample; ``y, v`` are
    the winch displacement [m] and speed [m/s]; ``op_y, op_v`` the operator's
    hoisting travel [m] and speed [m/s]; ``pz, pv`` the preview (z, dz/dt) at
    t + tau for the oracle/wiener references [m, m/s] (ignored otherwise).
    """
    m, cs, im = load_state(c.s)
    if not math.isfinite(zk):
        zk = m[0]
    xf, xs = load_smith(c.xf, c.xs)
    u, cs, im, xf, xs = command_(params_tuple(c.p), m, cs, im, c.smith, xf, xs, c.ring, c.fc,
                                 c.kf_x, c.kf_rowp, c.kf_rowv, k, zk, v_est, y, v, op_y, op_v,
                                 pz, pv)
    store_state(c.s, m, cs, im)
    store_smith(c.xf, c.xs, xf, xs)
    return u


@numba.njit(cache=True)
def step(c, k, zk, y, v, op_y, op_v):
    """:func:`measure` then :func:`command` for one period without preview."""
    p = params_tuple(c.p)
    m, cs, im = load_state(c.s)
    v_est, zk, m = measure_(p, m, c.a, c.P, c.hist, c.fc, c.kf_phi, c.kf_gain, c.kf_c, c.kf_x,
                            c.kf_tmp, k, zk)
    xf, xs = load_smith(c.xf, c.xs)
    u, cs, im, xf, xs = command_(p, m, cs, im, c.smith, xf, xs, c.ring, c.fc, c.kf_x,
                                 c.kf_rowp, c.kf_rowv, k, zk, v_est, y, v, op_y, op_v, 0.0, 0.0)
    store_state(c.s, m, cs, im)
    store_smith(c.xf, c.xs, xf, xs)
    return u


@numba.njit(cache=True)
def replay(c, z):
    """:func:`measure` for samples ``z`` at k = 0, 1, ... (the data before engaging)."""
    p, a, P, hist, fc = params_tuple(c.p), c.a, c.P, c.hist, c.fc
    kf_phi, kf_gain, kf_c, kf_x, kf_tmp = c.kf_phi, c.kf_gain, c.kf_c, c.kf_x, c.kf_tmp
    m, cs, im = load_state(c.s)
    for k in range(z.shape[0]):
        _, _, m = measure_(p, m, a, P, hist, fc, kf_phi, kf_gain, kf_c, kf_x, kf_tmp, k, z[k])
    store_state(c.s, m, cs, im)


@numba.njit(cache=True)
def block_means(z, d):
    """Means of consecutive blocks of ``d`` samples, summed in order from 0 as
    :meth:`heavecomp.control.reference.ARHeavePredictor.collect` does (same bits)."""
    n = z.shape[0] // d
    out = np.empty(n)
    for b in range(n):
        acc = 0.0
        for i in range(d):
            acc += z[b * d + i]
        out[b] = acc / d
    return out


def pack(
    ctrl: AHCController, k_on: int, t_on: float, u_now: float, k_blk0: int
) -> ControllerArrays:
    """Flatten an engaged :class:`AHCController` (trained predictors) into arrays.

    Parameters
    ----------
    ctrl : AHCController
        Engaged at sample ``k_on`` (time ``t_on``): AR trained, Kalman model fitted.
    k_on : int
        Sample index of engagement [-].
    t_on : float
        Time of engagement [s] (the fade-in starts there).
    u_now : float
        Spool command in the valve at engagement (PID and Smith delay line start there) [-].
    k_blk0 : int
        First sample index the compiled AR acquisition takes [-].
    """
    cfg, model, g = ctrl.config, ctrl.model, ctrl.pid.gains
    dt = model.dt
    a = np.zeros(0)
    P = np.zeros((0, 0))
    hist = np.zeros(0)
    lam, dec, t_last, acc = 1.0, 1, 0.0, 0.0
    fc = np.zeros(2)
    if ctrl.ar is not None:
        arp = ctrl.ar
        rar = arp.model
        a, P, hist = (np.array(v, dtype=float) for v in (rar.coefficients, rar.covariance,
                                                          rar.history))
        lam, dec, t_last = arp.forgetting, arp.decimation, arp.t_last
        acc = arp.block_sum if cfg.prefilter else 0.0
        fc = arp.forecasts.copy()
    one = np.zeros(1)
    kf = (np.zeros((1, 1)), one, one, one, one, one)
    if cfg.uses_kalman:
        kal = ctrl.kalman
        row_p, row_v = kal.predictor.preview_rows(ctrl.horizon)
        pr = kal.predictor
        kf = (pr.phi, pr.gain, pr.c, kal.state, row_p, row_v)
    kf = tuple(np.array(v, dtype=float, order="C") for v in kf)
    d = ctrl.differentiator
    params = np.zeros(N_PARAMS)
    params[[P_DT, P_SPEED, P_SMITH, P_REF, P_FF, P_T_ON]] = (
        dt, ctrl.speed, cfg.smith, REF_CODE[cfg.reference], cfg.feedforward, t_on)
    params[[P_U_HOLD, P_U_MIN, P_U_MAX, P_STROKE, P_MARGIN, P_VGAIN, P_RAMP]] = (
        ctrl.u_hold, ctrl.u_min, ctrl.u_max, ctrl.stroke, ctrl.stroke_margin,
        ctrl.velocity_gain, ctrl.ramp)
    params[[P_KP, P_TI, P_TD, P_NF]] = (
        g.kp, g.ti if math.isfinite(g.ti) else 1e301, g.td, g.n_filter)
    params[[P_DB0, P_DB1, P_DB2, P_DA1, P_DA2]] = (d.b[0], d.b[1], d.b[2], d.a[1], d.a[2])
    params[[P_LAM, P_DEC, P_HORIZON, P_USE_KF, P_PREFILTER]] = (
        lam, dec, ctrl.horizon, cfg.uses_kalman, cfg.prefilter)
    params[[P_ADAPT, P_G_LAM, P_G_PRIOR, P_G_GATE, P_G_LO, P_G_HI]] = (
        cfg.adapt_gain, math.exp(-dt / GAIN_MEMORY), GAIN_PRIOR, GAIN_GATE, *GAIN_BOUNDS)
    params[[P_K_ON, P_K_OFF, P_K_BLK0, P_M_MODEL, P_W_OFF]] = (
        k_on, NEVER, k_blk0, model.dead_time.whole, 0.0)
    params[[P_VLIM, P_SPC, P_D_ALPHA, P_POS_ALPHA, P_INV_POS_T, P_M_SPLIT, P_INV_DT,
            P_INV_MARGIN]] = (
        ctrl.v_limit, ctrl.speed_per_command, ctrl._alpha_d, ctrl._alpha_pos,
        1.0 / ctrl.position_time, model.dead_time.fraction > 0.0, 1.0 / dt,
        1.0 / ctrl.stroke_margin)
    state = np.zeros(N_STATE)
    state[S_INTEG] = u_now  # bumpless transfer: the PID starts from the command in the valve
    state[S_ACC] = acc
    state[S_T_LAST] = t_last
    state[S_RATIO] = 1.0
    state[S_LAST_U] = u_now
    return ControllerArrays(
        params, state, smith_tuple(model), model.x_hold.astype(float),
        model.x_hold.astype(float), np.full(model.dead_time.whole + 1, float(u_now)), a, P,
        hist, fc, *kf,
        np.zeros(kf[3].shape[0]),
    )


class CompiledController:
    """The AHC controller with a compiled ``step()`` for a real winch (fixed period).

    Same parameters as :class:`heavecomp.control.ahc.AHCController` (keywords such
    as ``ramp``, ``ar``, ``modal`` are passed on), which it uses
    to train its predictors at :meth:`engage`. The controller is a fixed-rate
    sampler: call :meth:`observe` (before engaging) or :meth:`step` once per
    period ``model.dt``; sample k is taken as time k * dt.

    Examples
    --------
    >>> from heavecomp.scenarios import AHC_BENCH, bench_scenario
    >>> from heavecomp.simulation.setup import prepare
    >>> sc = bench_scenario(AHC_BENCH.cases[3], "displacement", 0)
    >>> setup = prepare(sc, "recommended")
    >>> ctrl = setup.new_compiled_controller()
    >>> for z in setup.motion.z_meas[:setup.k_on]:
    ...     ctrl.observe(z)
    >>> ctrl.engage()
    >>> u = ctrl.step(sc.t_on, setup.motion.z_meas[setup.k_on], 0.0, 0.0)
    >>> ctrl.u_min <= u <= ctrl.u_max
    True
    """

    def __init__(
        self,
        config: ControllerConfig,
        model: DiscreteDrive,
        gains: PIDGains,
        speed: bool,
        *,
        simulation: bool = False,
        **kwargs,
    ) -> None:
        if config.reference in ("oracle", "wiener") and not simulation:
            from heavecomp._validation import HeavecompInputError

            raise HeavecompInputError(
                f"controller {config.name!r} needs the true future (a simulation bound);"
                " it cannot run a winch: choose e.g. 'recommended'"
            )
        self._py = AHCController(config, model, gains, speed, **kwargs)
        self.config = self._py.config  # mode-dependent choices resolved
        self.model = model
        self.dt = model.dt
        self.u_hold = self._py.u_hold
        self.u_min, self.u_max = self._py.u_min, self._py.u_max
        self._samples: list[float] = []
        self.arrays: ControllerArrays | None = None
        self.k = 0
        self.engaged = False

    @classmethod
    def from_controller(cls, ctrl: AHCController, simulation: bool = False) -> CompiledController:
        """A compiled twin of a fresh (not yet engaged) :class:`AHCController`.

        ``simulation=True`` admits the references that need the true future
        (oracle, wiener), which the simulation engine hands in as a preview.
        """
        return cls(ctrl.config, ctrl.model, ctrl.pid.gains, ctrl.speed, simulation=simulation,
                   ramp=ctrl.ramp, stroke_margin=ctrl.stroke_margin, ar=ctrl.ar,
                   modal=ctrl.modal, speed_margin=ctrl.speed_margin,
                   position_time=ctrl.position_time)

    @property
    def last_u(self) -> float:
        """The last command sent (the holding spool before engaging) [-]."""
        return self.u_hold if self.arrays is None else float(self.arrays.s[S_LAST_U])

    @property
    def limited(self) -> bool:
        """Whether the last command was clipped by the speed limit or the stroke guard."""
        return self.arrays is not None and bool(self.arrays.s[S_LIMITED])

    @property
    def limit_flags(self) -> int:
        """SPEED_LIMIT (8) | STROKE_GUARD (16) bits of the last command."""
        return 0 if self.arrays is None else int(self.arrays.s[S_LIMITED]) << 3

    @property
    def gain_ratio(self) -> float:
        """Online estimate of true / model drive gain (1 without adaptation) [-]."""
        return 1.0 if self.arrays is None else float(self.arrays.s[S_RATIO])

    def observe(self, z_meas: float) -> None:
        """Take one MRU sample [m] while compensation is off (training data)."""
        if self.engaged:
            raise RuntimeError("observe() is for the samples before engage(); use step()")
        self._samples.append(float(z_meas))
        self.k += 1

    def observe_many(self, z_meas: np.ndarray) -> None:
        """:meth:`observe` for each sample of ``z_meas`` [m]."""
        if self.engaged:
            raise RuntimeError("observe() is for the samples before engage(); use step()")
        self._samples.extend(np.asarray(z_meas, dtype=float).tolist())
        self.k += len(z_meas)

    def engage(self, t: float | None = None, u_now: float | None = None) -> None:
        """Train on the observed samples and switch compensation on (bumpless).

        Parameters
        ----------
        t : float or None
            Time of engagement [s] (default: the current sample, k dt).
        u_now : float or None
            Spool command the valve holds now [-] (default: the model's holding spool).
        """
        if self.engaged:
            return
        py, cfg = self._py, self.config
        k_on = self.k
        t_on = k_on * self.dt if t is None else float(t)
        u_now = self.u_hold if u_now is None else float(u_now)
        z = np.array(self._samples, dtype=float)
        good = np.isfinite(z)
        if not good.all():  # hold the last good sample over lost ones (0 before the first),
            idx = np.where(good, np.arange(z.size), 0)  # as measure() and AHCController do
            np.maximum.accumulate(idx, out=idx)
            z = np.where(good[idx], z[idx], 0.0)
        k_blk0 = k_on
        if cfg.uses_kalman:
            py.preload(z)
            py.engage(t_on, u_now)  # fits the Kalman model, warms it up, trains the AR
        elif py.ar is not None:
            d = py.ar.decimation
            k_blk0 = (k_on // d) * d
            if py.ar.block_mean:  # the AR data acquisition before engaging, compiled
                py.ar.add_training(block_means(z[:k_blk0], d),
                                   (k_blk0 - 1 - 0.5 * (d - 1)) * self.dt)
            else:
                for k in range(k_blk0):
                    py.ar.collect(k, float(z[k]))
            py.ar.train()
            py.engage(t_on, u_now)
        else:
            py.engage(t_on, u_now)
        self.arrays = pack(py, k_on, t_on, u_now, k_blk0)
        if z.size:
            self.arrays.s[S_Z_LAST] = z[-1]
            replay(self.arrays, z)  # differentiator (and the AR's partial block)
        self._samples = []
        self.engaged = True

    def disengage(self, t: float | None = None) -> None:
        """Start fading compensation out now (the winch follows the fade to rest)."""
        if self.arrays is not None:
            self.schedule_off(self.k)

    def schedule_off(self, k_off: int) -> None:
        """Fade compensation out from sample ``k_off`` on (now or later; after engage)."""
        p = self.arrays.p
        p[P_K_OFF] = k_off
        p[P_W_OFF] = smoothstep((k_off * self.dt - p[P_T_ON]) / p[P_RAMP])

    def step(
        self,
        t: float,
        z_meas: float,
        y: float,
        v: float,
        operator_y: float = 0.0,
        operator_v: float = 0.0,
        preview: tuple[float, float] | None = None,
    ) -> float:
        """One controller period while compensating: the spool command [-].

        Parameters
        ----------
        t : float
            Caller's time [s]; informative only (the controller counts periods).
        z_meas : float
            MRU crane-tip vertical displacement [m] (NaN: lost sample, the last one is held).
        y, v : float
            Winch compensation displacement [m] and speed [m/s] (NaN: no encoder,
            the holding spool is sent).
        operator_y, operator_v : float
            Operator's commanded hook travel [m] and speed [m/s].
        preview : tuple of float or None
            True (z, dz/dt) at t + tau, for the references that need the true future
            (simulation only) [m, m/s].
        """
        if not self.engaged:
            self.engage()
        if preview is None:
            u = step(self.arrays, self.k, z_meas, y, v, operator_y, operator_v)
        else:
            v_est = measure(self.arrays, self.k, z_meas)
            u = command(self.arrays, self.k, z_meas, v_est, y, v, operator_y, operator_v,
                        preview[0], preview[1])
        self.k += 1
        return u
