"""The AHC controller compiled: one numba call per period, for simulation and real time.

:class:`CompiledController` is :class:`heavecomp.control.ahc.AHCController` with its
state kept in float arrays (:class:`ControllerArrays`) instead of Python objects, and
its period split into two compiled functions:

* :func:`measure` (every MRU sample, engaged or not): the speed estimate
  (:func:`heavecomp.control.reference.differentiate`), the steady-state Kalman
  filter (:func:`heavecomp.predict._kernels.kalman_step`), the AR data acquisition
  (:func:`~heavecomp.control.reference.block_mean_step`) with its recursive
  least-squares update (eq. 24-25) and forecast (eq. 28);
* :func:`command` (every period while engaged): the reference
  (:func:`~heavecomp.control.reference.ar_reference`, the Kalman preview or a
  handed-in preview), the law (:func:`heavecomp.control.law.law`: gain estimate,
  Smith correction, PID, feedforward, speed and stroke guard) and the Smith model's
  update (:func:`heavecomp.control.smith.smith_update`).

Every one of those is the kernel the readable classes call: the twins differ only in
where the state is kept. The parameters are typed NamedTuples
(:class:`~heavecomp.control.law.LawParams`, :class:`MeasureParams`) and the state's
array layout is that of :class:`MeasureState` and
:class:`~heavecomp.control.law.LawState`, read and written whole
(:func:`load_state`, :func:`store_state`): no slot is numbered by hand.

Rule for the compiled loops: an array handed to an inlined numba function costs two
atomic reference-count operations per period (40 % of the loop's time before the
split), so the kernels without arrays (``differentiate_``, ``law``,
``smith_update``) are inlined, and the ones that need arrays (``acquire_``,
``forecast_``) are called only by controllers with a predictor; ``delay_push`` and
``kalman_step`` are not inlined.

The simulation engine (:mod:`heavecomp.simulation.kernel`) calls the same functions
inside its compiled loop, so the controller that is simulated is the controller that
runs a winch; a test checks both against the readable :class:`AHCController` sample
by sample. Training (AIC order selection, the Kalman model fit) happens once, in
Python, at :meth:`CompiledController.engage`.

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
from numba.np.unsafe.ndarray import to_fixed_tuple

from heavecomp.control.ahc import AHCController, ControllerConfig
from heavecomp.control.gate import GateParams, GateState, gate, gate_series, stale_time
from heavecomp.control.kernels import fade_weight
from heavecomp.control.law import (
    LawParams,
    LawState,
    clear_reset,
    law,
    select_reference,
)
from heavecomp.control.pid import PIDGains
from heavecomp.control.reference import ar_reference, block_mean_step, differentiate
from heavecomp.control.smith import smith_outputs, smith_tuple, smith_update
from heavecomp.controllers import REF_AR, REF_KALMAN
from heavecomp.plant import DiscreteDrive
from heavecomp.predict._kernels import ar_forecast, kalman_step, rls_update

__all__ = [
    "ControllerArrays", "CompiledController", "MeasureParams", "MeasureState", "measure",
    "command", "differentiate_", "acquire_", "forecast_", "delay_push", "reengage_", "step",
    "STATE_FIELDS", "load_state", "store_state", "load_params",
]


class MeasureParams(NamedTuple):
    """What :func:`measure` reads: the differentiator, the predictors' data acquisition.

    Attributes
    ----------
    dt : float
        MRU sample period [s].
    b0, b1, b2, a1, a2 : float
        The differentiator's biquad (:func:`heavecomp.control.reference.differentiate`).
    use_kf : bool
        Run the steady-state Kalman filter (from sample ``k_on``).
    prefilter : bool
        The AR takes the Kalman-filtered motion instead of the MRU samples.
    k_on : int
        Sample of engagement [-].
    k_blk0 : int
        First sample the compiled AR acquisition takes [-].
    dec : int
        MRU samples per AR sample [-].
    lam : float
        RLS forgetting factor [-].
    horizon : float
        How far ahead of the latest MRU sample the reference is forecast: the model's
        dead time plus the MRU's latency [s].
    ref : int
        Reference source's code (``code`` of a :mod:`heavecomp.controllers` source).
    z_max, jump_max, jump_rate, resync, frozen_n, lvl_alpha, lvl_n, lvl_min, lvl_sign
        The MRU plausibility gate's :class:`heavecomp.control.gate.GateParams`, in its
        field order.
    """

    dt: float
    b0: float
    b1: float
    b2: float
    a1: float
    a2: float
    use_kf: bool
    prefilter: bool
    k_on: int
    k_blk0: int
    dec: int
    lam: float
    horizon: float
    ref: int
    z_max: float
    jump_max: float
    jump_rate: float
    resync: float
    frozen_n: float
    lvl_alpha: float
    lvl_n: float
    lvl_min: float
    lvl_sign: float


class MeasureState(NamedTuple):
    """What :func:`measure` remembers: the MRU gate's state
    (:class:`heavecomp.control.gate.GateState`, its fields first and in its order: the
    last good sample ``z_last`` ...), the gate's counts (samples lost, refused as
    implausible or frozen, taken while the MRU carries an offset), the differentiator's
    inputs and outputs, the AR block in progress and the last AR sample's time."""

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
    lost: float
    implausible: float
    biased_n: float
    x1: float
    x2: float
    y1: float
    y2: float
    acc: float
    t_last: float


#: the parameter arrays' layouts: the fields of LawParams and MeasureParams (stored as
#: float arrays, one pointer to unbox per call instead of 46 floats: step() 10 -> 6 us)
_NLP = len(LawParams._fields)
_NMP = len(MeasureParams._fields)
_LAW_INDEX = {name: i for i, name in enumerate(LawParams._fields)}

#: the state array's layout: MeasureState, LawState, then the Smith delay line's index
STATE_FIELDS = (*MeasureState._fields, *LawState._fields, "ring_index")
_NM = len(MeasureState._fields)
_NL = len(LawState._fields)
_NS = len(STATE_FIELDS)
_INDEX = {name: i for i, name in enumerate(STATE_FIELDS)}


class ControllerArrays(NamedTuple):
    """Everything :func:`measure` and :func:`command` read and write.

    ``law`` and ``meas`` are the parameters (:class:`~heavecomp.control.law.LawParams` and
    :class:`MeasureParams` as float arrays in their field order, read whole by
    :func:`load_params`), ``s`` the scalar state (layout
    :data:`STATE_FIELDS`), ``smith`` the Smith model as a tuple of floats
    (:func:`heavecomp.control.smith.smith_tuple`; ``split``: its dead time is not a
    whole number of periods), ``xh`` its holding equilibrium (a 4-tuple; a
    re-engagement after a fault starts there), ``xf``/``xs`` its two copies' states (the compiled
    functions carry them as tuples, in registers) and ``ring`` the model's dead-time
    delay line; ``a, P, hist, fc`` the AR model (size 0: none) and its forecasts,
    ``a0, P0`` its coefficients and covariance as trained (restored after a state
    fault);
    ``kf_*`` the steady-state Kalman filter (size 1, unused, when the controller has
    none).
    """

    law: np.ndarray
    meas: np.ndarray
    s: np.ndarray
    smith: tuple
    split: bool
    xh: tuple
    xf: np.ndarray
    xs: np.ndarray
    ring: np.ndarray
    a: np.ndarray
    P: np.ndarray
    hist: np.ndarray
    fc: np.ndarray
    a0: np.ndarray
    P0: np.ndarray
    kf_phi: np.ndarray
    kf_gain: np.ndarray
    kf_c: np.ndarray
    kf_x: np.ndarray
    kf_rowp: np.ndarray
    kf_rowv: np.ndarray
    kf_tmp: np.ndarray


@numba.njit(cache=True, inline="always")
def load_params(c):
    """The parameter arrays of ``c`` as ``(LawParams, MeasureParams)`` (of floats: a flag
    is 0.0/1.0, a count a whole number)."""
    return (LawParams(*to_fixed_tuple(c.law, _NLP)),
            MeasureParams(*to_fixed_tuple(c.meas, _NMP)))


@numba.njit(cache=True, inline="always")
def load_state(s):
    """The state array as locals: ``(MeasureState, LawState, ring index)``.

    The compiled loops carry the state in these tuples, i.e. in registers: a state
    kept in an array element must be re-read after every store to any array (they
    may alias), which made the loop about 1.7 times slower.
    """
    return (MeasureState(*to_fixed_tuple(s[:_NM], _NM)),
            LawState(*to_fixed_tuple(s[_NM:_NM + _NL], _NL)), int(s[_NS - 1]))


@numba.njit(cache=True, inline="always")
def store_state(s, m, c, im):
    """Write the locals of :func:`load_state` back into the state array ``s``."""
    for i in range(_NM):
        s[i] = m[i]
    for i in range(_NL):
        s[_NM + i] = c[i]
    s[_NS - 1] = float(im)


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
def differentiate_(mp, m, zk):
    """The MRU sample's part of a period without arrays: the filtered differentiator.

    Returns ``(v_est, zk, m)``: the speed estimate [m/s], the sample used [m] (the
    last good one if ``zk`` is not finite) and the new :class:`MeasureState`.
    """
    # a lost, out-of-range, jumping or frozen sample: hold the last good one (count it)
    g, code = gate(_gate_params(mp), _gate_state(m), zk)
    zk = g.z_last
    v_est, x1, x2, y1, y2 = differentiate(mp.b0, mp.b1, mp.b2, mp.a1, mp.a2, m.x1, m.x2,
                                          m.y1, m.y2, zk)
    return v_est, zk, MeasureState(
        g.z_last, g.have, g.n_jump, g.z_raw, g.n_same, g.n_bad, g.run_ok, g.off, g.z_jump0,
        g.lvl, g.lvl2, g.lvl_s, g.n_lvl, g.seg_s, g.seg_n, g.sus, g.biased, m.lost + (code == 1),
        m.implausible + (code == 2 or code == 3), m.biased_n + (code == 4), x1, x2, y1, y2,
        m.acc, m.t_last)


@numba.njit(cache=True, inline="always")
def _gate_params(mp):
    """The MRU gate's :class:`~heavecomp.control.gate.GateParams` of ``mp``."""
    return GateParams(mp.z_max, mp.jump_max, mp.jump_rate, mp.resync, mp.frozen_n,
                      mp.lvl_alpha, mp.lvl_n, mp.lvl_min, mp.lvl_sign)


@numba.njit(cache=True, inline="always")
def _gate_state(m):
    """The MRU gate's :class:`~heavecomp.control.gate.GateState` of ``m``."""
    return GateState(m.z_last, m.have, m.n_jump, m.z_raw, m.n_same, m.n_bad, m.run_ok,
                     m.off, m.z_jump0, m.lvl, m.lvl2, m.lvl_s, m.n_lvl, m.seg_s, m.seg_n,
                     m.sus, m.biased)


@numba.njit(cache=True, inline="always", error_model="numpy")
def acquire_(mp, m, a, P, hist, fc, kf_phi, kf_gain, kf_c, kf_x, kf_tmp, k, zk):
    """The predictors' part of a period: the steady-state Kalman filter and the AR data
    acquisition (block means, RLS update eq. 24-25, forecast eq. 28); returns ``m``."""
    acc, t_last = m.acc, m.t_last
    if mp.use_kf and k >= mp.k_on:  # steady-state Kalman filter
        kalman_step(kf_phi, kf_gain, kf_c, kf_x, kf_tmp, zk)
    if a.shape[0] > 0 and k >= mp.k_blk0:  # AR data acquisition: block means
        x = zk
        if mp.prefilter:  # the AR sees the Kalman-filtered motion
            x = 0.0
            for i in range(kf_x.shape[0]):
                x += kf_c[i] * kf_x[i]
        elif m.n_bad > 0.0 and k >= mp.k_on:  # no fresh sample: the AR's own forecast
            x = ar_reference(fc, k * mp.dt, 0.0, t_last, mp.dt * mp.dec)[0]
        done, value, acc, t = block_mean_step(acc, k, mp.dec, mp.dt, x)
        if done:
            t_last = t
            rls_update(a, P, hist, value, mp.lam)  # eq. (24)-(25)
            fc[0] = value
            ar_forecast(a, hist, fc.shape[0] - 1, fc[1:])  # eq. (28)
    return MeasureState(m.z_last, m.have, m.n_jump, m.z_raw, m.n_same, m.n_bad, m.run_ok,
                        m.off, m.z_jump0, m.lvl, m.lvl2, m.lvl_s, m.n_lvl, m.seg_s, m.seg_n,
                        m.sus, m.biased, m.lost,
                        m.implausible, m.biased_n, m.x1, m.x2, m.y1, m.y2, acc, t_last)


@numba.njit(cache=True, inline="always", error_model="numpy")
def measure_(mp, m, a, P, hist, fc, kf_phi, kf_gain, kf_c, kf_x, kf_tmp, k, zk):
    """:func:`differentiate_` then :func:`acquire_`: ``(v_est, zk, m)``. (The engine's
    loop calls the two parts itself, the second only for controllers with a predictor.)
    """
    v_est, zk, m = differentiate_(mp, m, zk)
    return v_est, zk, acquire_(mp, m, a, P, hist, fc, kf_phi, kf_gain, kf_c, kf_x, kf_tmp,
                               k, zk)


@numba.njit(cache=True)
def measure(c, k, zk):
    """Take MRU sample ``zk`` [m] at sample index ``k``; returns the speed estimate [m/s]."""
    m, cs, im = load_state(c.s)
    _, mp = load_params(c)
    v_est, _, m = measure_(mp, m, c.a, c.P, c.hist, c.fc, c.kf_phi, c.kf_gain, c.kf_c,
                           c.kf_x, c.kf_tmp, k, zk)
    store_state(c.s, m, cs, im)
    return v_est


@numba.njit(cache=True, inline="always", error_model="numpy")
def forecast_(mp, m, fc, kf_x, kf_rowp, kf_rowv, k):
    """The predictor's reference (z, dz/dt) at t + tau: the AR forecast (eq. 28,
    interpolated between block means) or the Kalman preview; (0, 0) for the others."""
    if mp.ref == REF_AR:
        return ar_reference(fc, k * mp.dt, mp.horizon, m.t_last, mp.dt * mp.dec)
    if mp.ref == REF_KALMAN:
        r_pos = 0.0
        r_vel = 0.0
        for i in range(kf_x.shape[0]):
            r_pos += kf_rowp[i] * kf_x[i]
            r_vel += kf_rowv[i] * kf_x[i]
        return r_pos, r_vel
    return 0.0, 0.0


@numba.njit(cache=True, inline="always", error_model="numpy")
def law_(lp, mp, m, cs, sm, xf, xs, k, zk, v_est, y, v, op_y, op_v, fc_ref, pz, pv):
    """:func:`heavecomp.control.law.law` at sample ``k`` with the reference of source
    ``mp.ref``, the Smith model's outputs and the MRU's freshness
    (:func:`heavecomp.control.gate.stale_time`): ``(u, cs)``, no arrays."""
    r_pos, r_vel = select_reference(mp.ref, zk, v_est, fc_ref, pz, pv)
    corr_pos, corr_vel, v_model = smith_outputs(sm, xf, xs)
    return law(lp, cs, k * lp.dt, r_pos, r_vel, zk, y, v, op_y, op_v, corr_pos, corr_vel,
               v_model, stale_time(_gate_state(m), mp.dt))


@numba.njit(cache=True)
def reset_line(ring, u):
    """Fill the Smith model's dead-time line with ``u`` (a re-engagement); returns the
    index 0. (Not inlined, as :func:`delay_push`.)"""
    ring[:] = u
    return 0


@numba.njit(cache=True)
def reset_predictors(a, P, hist, fc, a0, P0, kf_x, zk):
    """After a state fault, a predictor whose state is not finite is restarted: the AR
    model at its trained coefficients and covariance with its regressors and
    forecasts at the last good sample ``zk``, the Kalman filter's state at zero. A
    finite predictor is left alone (it never saw a refused sample). (Not inlined,
    as :func:`delay_push`.)"""
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(P)) and np.all(np.isfinite(hist))
            and np.all(np.isfinite(fc))):
        a[:] = a0
        P[:, :] = P0
        hist[:] = zk
        fc[:] = zk
    if not np.all(np.isfinite(kf_x)):
        kf_x[:] = 0.0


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
def command_(lp, mp, m, cs, im, sm, xh, xf, xs, ring, a, P, hist, fc, a0, P0, kf_x, kf_rowp,
             kf_rowv, k, zk, v_est, y, v, op_y, op_v, pz, pv, split):
    """:func:`command` on unpacked arrays and the state tuples: the reference
    (:func:`forecast_`), the law (:func:`law_`), the delay line and the Smith model
    copies (:func:`heavecomp.control.smith.smith_update`). Returns ``(u, cs, im, xf, xs)``."""
    fc_ref = forecast_(mp, m, fc, kf_x, kf_rowp, kf_rowv, k)
    u, cs = law_(lp, mp, m, cs, sm, xf, xs, k, zk, v_est, y, v, op_y, op_v, fc_ref, pz, pv)
    if cs.reset != 0.0:  # a re-engagement after a fault (rare: not in the common path)
        im, xf, xs, cs = reengage_(cs, xh, ring, a, P, hist, fc, a0, P0, kf_x, zk, u)
    u1, u2, im = delay_push(ring, im, u)
    xf, xs = smith_update(sm, xf, xs, u, u1, u2, split)
    return u, cs, im, xf, xs


@numba.njit(cache=True, error_model="numpy")
def reengage_(cs, xh, ring, a, P, hist, fc, a0, P0, kf_x, zk, u):
    """The arrays' part of a re-engagement (``cs.reset``): the Smith model at its
    holding equilibrium with command ``u`` in its line, and after a state fault
    (reset 2) :func:`reset_predictors`. Returns ``(im, xf, xs, cs)``. (Not inlined:
    it takes arrays, and runs only in the period of a re-engagement.)"""
    if cs.reset == 2.0:
        reset_predictors(a, P, hist, fc, a0, P0, kf_x, zk)
    return reset_line(ring, u), xh, xh, clear_reset(cs)


@numba.njit(cache=True)
def command(c, k, zk, v_est, y, v, op_y, op_v, pz, pv):
    """One engaged period at sample ``k``: the spool command [-] (also the state's last_u).

    ``zk`` and ``v_est`` come from :func:`measure` of the same sample; ``y, v`` are
    the winch displacement [m] and speed [m/s]; ``op_y, op_v`` the operator's
    hoisting travel [m] and speed [m/s]; ``pz, pv`` the preview (z, dz/dt) at
    t + tau for the oracle/wiener references [m, m/s] (ignored otherwise).
    """
    m, cs, im = load_state(c.s)
    zk = m.z_last  # the sample measure() took (or held) for this period
    xf, xs = load_smith(c.xf, c.xs)
    lp, mp = load_params(c)
    u, cs, im, xf, xs = command_(lp, mp, m, cs, im, c.smith, c.xh, xf, xs, c.ring, c.a,
                                 c.P, c.hist, c.fc, c.a0, c.P0, c.kf_x, c.kf_rowp, c.kf_rowv,
                                 k, zk, v_est, y, v, op_y, op_v, pz, pv, c.split)
    store_state(c.s, m, cs, im)
    store_smith(c.xf, c.xs, xf, xs)
    return u


@numba.njit(cache=True)
def step(c, k, zk, y, v, op_y, op_v):
    """:func:`measure` then :func:`command` for one period without preview."""
    lp, mp = load_params(c)
    m, cs, im = load_state(c.s)
    v_est, zk, m = measure_(mp, m, c.a, c.P, c.hist, c.fc, c.kf_phi, c.kf_gain, c.kf_c,
                            c.kf_x, c.kf_tmp, k, zk)
    xf, xs = load_smith(c.xf, c.xs)
    u, cs, im, xf, xs = command_(lp, mp, m, cs, im, c.smith, c.xh, xf, xs, c.ring, c.a,
                                 c.P, c.hist, c.fc, c.a0, c.P0, c.kf_x, c.kf_rowp, c.kf_rowv,
                                 k, zk, v_est, y, v, op_y, op_v, 0.0, 0.0, c.split)
    store_state(c.s, m, cs, im)
    store_smith(c.xf, c.xs, xf, xs)
    return u


@numba.njit(cache=True)
def replay(c, z):
    """:func:`measure` for samples ``z`` at k = 0, 1, ... (the data before engaging)."""
    _, mp = load_params(c)
    a, P, hist, fc = c.a, c.P, c.hist, c.fc
    kf_phi, kf_gain, kf_c, kf_x, kf_tmp = c.kf_phi, c.kf_gain, c.kf_c, c.kf_x, c.kf_tmp
    m, cs, im = load_state(c.s)
    for k in range(z.shape[0]):
        _, _, m = measure_(mp, m, a, P, hist, fc, kf_phi, kf_gain, kf_c, kf_x, kf_tmp, k, z[k])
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
    cfg, model = ctrl.config, ctrl.model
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
        acc = arp.block_sum  # the partial block before k_blk0 (0 unless collected in Python)
        fc = arp.forecasts.copy()
    one = np.zeros(1)
    kf = (np.zeros((1, 1)), one, one, one, one, one)
    if ctrl.uses_kalman:
        kal = ctrl.kalman
        row_p, row_v = kal.predictor.preview_rows(ctrl.forecast_horizon)
        pr = kal.predictor
        kf = (pr.phi, pr.gain, pr.c, kal.state, row_p, row_v)
    kf = tuple(np.array(v, dtype=float, order="C") for v in kf)
    b0, b1, b2, a1, a2 = ctrl.differentiator.coefficients
    meas = MeasureParams(
        dt=float(dt), b0=b0, b1=b1, b2=b2, a1=a1, a2=a2, use_kf=bool(ctrl.uses_kalman),
        prefilter=bool(ctrl.prefilter), k_on=int(k_on), k_blk0=int(k_blk0), dec=int(dec),
        lam=float(lam), horizon=float(ctrl.forecast_horizon), ref=cfg.reference.code,
        **ctrl.gate_params._asdict())
    state = np.zeros(_NS)
    state[_NM:_NM + _NL] = ctrl.state  # the law's state at engagement (bumpless)
    state[_INDEX["acc"]] = acc
    state[_INDEX["t_last"]] = t_last
    for name, value in GateState.fresh()._asdict().items():  # the MRU gate before a sample
        state[_INDEX[name]] = value
    return ControllerArrays(
        np.array([float(v) for v in ctrl.params]), np.array([float(v) for v in meas]), state,
        smith_tuple(model),
        model.dead_time.fraction > 0.0, tuple(float(v) for v in model.x_hold),
        model.x_hold.astype(float), model.x_hold.astype(float),
        np.full(model.dead_time.whole + 1, float(u_now)), a, P, hist, fc, a.copy(), P.copy(),
        *kf, np.zeros(kf[3].shape[0]),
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
    >>> from heavecomp.simulation import prepare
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
        if config.needs_future and not simulation:
            from heavecomp._validation import HeavecompInputError

            raise HeavecompInputError(
                f"controller {config.name!r} needs the true future (a simulation bound);"
                " it cannot run a winch: choose e.g. 'recommended'"
            )
        self._py = AHCController(config, model, gains, speed, **kwargs)
        self.config = self._py.config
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
        (``needs_future``: the oracle's and the Wiener forecast's), which the simulation
        engine hands in as a preview.
        """
        return cls(ctrl.config, ctrl.model, ctrl.gains, ctrl.speed, simulation=simulation,
                   ramp=ctrl.ramp, stroke_margin=ctrl.stroke_margin, ar=ctrl.ar,
                   modal=ctrl.modal, speed_margin=ctrl.speed_margin,
                   position_time=ctrl.position_time, mru_latency=ctrl.mru_latency,
                   mru_max_heave=ctrl.mru_max_heave, mru_max_jump=ctrl.mru_max_jump,
                   recovery=ctrl.recovery)

    @property
    def last_u(self) -> float:
        """The last command sent (the holding spool before engaging) [-]."""
        return self.u_hold if self.arrays is None else self._state("last_u")

    @property
    def limited(self) -> bool:
        """Whether the last command was clipped by the speed limit or the stroke guard."""
        return self.arrays is not None and bool(self._state("limited"))

    @property
    def limit_flags(self) -> int:
        """SPEED_LIMIT (8) | STROKE_GUARD (16) bits of the last command."""
        return 0 if self.arrays is None else int(self._state("limited")) << 3

    @property
    def gain_ratio(self) -> float:
        """Online estimate of true / model drive gain (1 without adaptation) [-]."""
        return 1.0 if self.arrays is None else self._state("ratio")

    @property
    def implausible(self) -> int:
        """MRU samples refused by the plausibility gate so far (engaged or training) [-]."""
        return self._py.implausible if self.arrays is None else int(self._state("implausible"))

    @property
    def lost(self) -> int:
        """MRU samples lost (not finite) so far [-]."""
        return self._py.lost if self.arrays is None else int(self._state("lost"))

    @property
    def fallback(self) -> str | None:
        """``"<from> -> <to>: <reason>"`` if a predictor could not be trained at
        :meth:`engage` and a simpler reference runs instead (None otherwise)."""
        return self._py.fallback

    @property
    def fault(self) -> int:
        """The fault being handled (:mod:`heavecomp.control.health` code, 0: none): while
        it is not 0 the controller runs its fail-safe, not compensation."""
        return 0 if self.arrays is None else int(self._state("fault"))

    @property
    def faults(self) -> int:
        """Faults declared so far [-]."""
        return 0 if self.arrays is None else int(self._state("faults"))

    def inject_fault(self) -> None:
        """Corrupt the controller's state (its PID integral becomes NaN), so that the
        next period's self-check declares a state fault: for drills and tests."""
        if self.arrays is None:
            raise RuntimeError("inject_fault() needs an engaged controller")
        self.arrays.s[_INDEX["integral"]] = math.nan

    def _state(self, name: str) -> float:
        """A field of the state array (:data:`STATE_FIELDS`)."""
        return float(self.arrays.s[_INDEX[name]])

    @property
    def observed(self) -> np.ndarray:
        """The MRU samples observed before engaging (the training window) [m]."""
        return np.array(self._samples, dtype=float)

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
        py = self._py
        k_on = self.k
        t_on = k_on * self.dt if t is None else float(t)
        u_now = self.u_hold if u_now is None else float(u_now)
        raw = np.array(self._samples, dtype=float)
        # the samples as the plausibility gate takes them (lost and implausible ones held,
        # 0 before the first good one), as measure() and AHCController do
        z = gate_series(raw, py.gate_params)[0]
        k_blk0 = k_on
        if py.uses_kalman:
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
            py.engage(t_on, u_now)  # trains the AR (or falls back, AHCController.engage)
        else:
            py.engage(t_on, u_now)
        self.arrays = pack(py, k_on, t_on, u_now, k_blk0)
        if raw.size:  # differentiator, gate state and counts (and the AR's partial block)
            replay(self.arrays, raw)
        self._samples = []
        self.engaged = True

    def disengage(self, t: float | None = None) -> None:
        """Start fading compensation out now (the winch follows the fade to rest)."""
        if self.arrays is not None:
            self.schedule_off(self.k)

    def schedule_off(self, k_off: int) -> None:
        """Fade compensation out from sample ``k_off`` on (now or later; after engage)."""
        lp = LawParams(*self.arrays.law.tolist())
        t_off = k_off * self.dt
        w_off = fade_weight(t_off, lp.t_on, lp.w_on, lp.t_off, lp.w_off, lp.ramp)
        self.arrays.law[_LAW_INDEX["t_off"]] = t_off
        self.arrays.law[_LAW_INDEX["w_off"]] = w_off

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
