"""The controller's period, written once: every controller of heavecomp runs :func:`period`.

One period of the AHC controller, from an MRU sample and the winch's encoders to a
spool command, in this order:

1. measurement (:func:`measurement`): the MRU plausibility gate
   (:func:`heavecomp.control.gate.gate`) then the filtered differentiator
   (:func:`heavecomp.control.reference.differentiate`) (:func:`measure`), then the
   predictors' data acquisition (:func:`acquire`): the steady-state Kalman filter
   (:func:`heavecomp.predict._kernels.kalman_step`) and the AR's block means with
   their recursive least-squares update (eq. 24-25) and forecast (eq. 28);
2. the reference: the predictor's forecast tau ahead (:func:`forecast`), the MRU
   sample or the preview (:func:`heavecomp.control.law.select_reference`);
3. the self-check and the law (:func:`heavecomp.control.law.law`: gain estimate,
   Smith correction, PID, feedforward, speed limit and stroke guard; a fault's
   fail-safe and its re-engagement);
4. the re-engagement after a fault: the Smith model restarted (:func:`reengage`), the
   predictors after a state fault (:func:`reset_predictors`);
5. the command into the Smith model's dead-time line (:func:`delay_push`) and the
   model's two copies one period on (:func:`heavecomp.control.smith.smith_update`).

A change of the period's behaviour (the self-check's envelope, the order of the gate
and the differentiator, what the AR is fed in a gap) is an edit of this file and of
the component kernels it names, nowhere else: the three callers only keep the state.

Who calls it
------------
* :func:`heavecomp.control.compiled.step` (the real-time ``step()`` of
  :class:`~heavecomp.control.compiled.CompiledController`): one compiled call per
  period on the state kept in float arrays;
* the simulation engine's loop (:mod:`heavecomp.simulation.kernel`), compiled, with the
  predictors' part switched off at compile time for controllers without one;
* the readable :class:`heavecomp.control.ahc.AHCController`, which calls the kernel's
  pure-Python form (``period.py_func``) on its own state held as the bundles below.
  It runs the same source line by line (its components compiled), so that the
  readable and the compiled controller cannot drift apart; the readable controller
  keeps its predictor classes for the training only. The twin checks of the tests
  (readable against compiled, engine against the real-time object, sample by sample)
  therefore check the state keeping and numba against CPython, not the maths: the
  references that share no code are the tests of the component kernels.

Its inputs are bundles named for what they are (typed NamedTuples; their field order
is the layout :mod:`heavecomp.control.compiled` stores them in):
:class:`~heavecomp.control.law.LawParams` and :class:`MeasureParams` (parameters),
:class:`SmithModel` (the Smith predictor's internal model), :class:`PeriodState` (the
scalar state: :class:`MeasureState`, :class:`~heavecomp.control.law.LawState`, the Smith
model's states and delay-line position), the Smith model's delay line (an array),
:class:`PredictorArrays` (the predictors' arrays, updated in place) and :class:`Inputs`
(the period's sample and encoder readings).

Rule for the compiled loops: an array handed to an inlined numba function costs two
atomic reference-count operations in every period (a tuple of them, two per array),
so the parts that need arrays are small functions that are not inlined
(:func:`delay_push`, :func:`reengage`, :func:`heavecomp.predict._kernels.kalman_step`,
``rls_update``, ``ar_forecast``), and the predictors' part runs only where
``predictors`` is True: the engine's loop for a controller without a predictor is
compiled with ``predictors=False`` and ``pa=None``, so that no predictor array enters
its loop at all.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from heavecomp.control.gate import GateParams, GateState, gate, stale_time
from heavecomp.control.law import LawState, clear_reset, law, select_reference
from heavecomp.control.reference import ar_reference, block_mean_step, differentiate
from heavecomp.control.smith import smith_outputs, smith_update
from heavecomp.controllers import REF_AR, REF_KALMAN
from heavecomp.predict._kernels import ar_forecast, kalman_step, rls_update

__all__ = ["MeasureParams", "MeasureState", "SmithModel", "PeriodState", "PredictorArrays",
           "Inputs",
           "period", "measurement", "measure", "acquire", "forecast", "reengage",
           "delay_push", "reset_predictors", "block_means", "ar_views", "kf_views"]


class MeasureParams(NamedTuple):
    """What the measurement reads: the differentiator, the predictors' data acquisition.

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
        First sample the period's AR acquisition takes [-] (the earlier ones are the
        training's).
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
    """What the measurement remembers: the MRU gate's state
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

    @classmethod
    def fresh(cls) -> MeasureState:
        """The state before the first sample: a fresh gate, nothing counted, the
        differentiator at rest at 0, no AR block begun."""
        return cls(*GateState.fresh(), *(0.0,) * (len(cls._fields) - len(GateState._fields)))


class SmithModel(NamedTuple):
    """The Smith predictor's internal model as the period reads it.

    Attributes
    ----------
    m : tuple of float
        The model's period steps and output rows (:func:`heavecomp.control.smith.smith_tuple`).
    hold : tuple of float
        Its holding equilibrium (x_v, p_L, theta, omega): a re-engagement starts there.
    split : bool
        The dead time is not a whole number of periods (the delayed copy's period is
        split at its fraction).
    """

    m: tuple
    hold: tuple
    split: bool


class PeriodState(NamedTuple):
    """What a period remembers in scalars (kept in registers by the compiled loops).

    Attributes
    ----------
    meas : MeasureState
        The measurement's.
    law : LawState
        The law's.
    pos : int
        Index of the oldest command in the Smith model's delay line (:func:`delay_push`).
    xf, xs : tuple of float
        The Smith model's delay-free and delayed copies' states (4-tuples).
    """

    meas: MeasureState
    law: LawState
    pos: int
    xf: tuple
    xs: tuple


class PredictorArrays(NamedTuple):
    """The predictors' arrays, updated in place by the period: three arrays, rows of a
    documented layout (each array that enters the compiled loop costs reference
    counting in every period: 13 separate ones cost 60 ns a period).

    Attributes
    ----------
    ar : np.ndarray, shape (2 p + 3, p)
        The AR model of order p (p = 0: none): rows ``[:p]`` its covariance P
        [1/m^2], ``[p:2p]`` P as trained, ``[2p]`` the coefficients a [-], ``[2p+1]``
        the regressors, most recent first [m], ``[2p+2]`` a as trained (the trained
        model is restored after a state fault). See :func:`ar_views`.
    fc : np.ndarray
        The AR's last sample and forecasts: ``fc[0]`` the last AR sample, ``fc[j]`` the
        forecast j AR periods ahead (eq. 28) [m].
    kf : np.ndarray, shape (n + 6, n)
        The steady-state Kalman filter of n states (n = 1, unused, without one): rows
        ``[:n]`` its transition, then its gain, output row, state [m, m/s], the
        preview's position and speed rows at the forecast horizon, and scratch. See
        :func:`kf_views`.
    """

    ar: np.ndarray
    fc: np.ndarray
    kf: np.ndarray

    @classmethod
    def build(cls, a: np.ndarray, P: np.ndarray, hist: np.ndarray, fc: np.ndarray,
              kf_phi: np.ndarray, kf_gain: np.ndarray, kf_c: np.ndarray, kf_x: np.ndarray,
              kf_rowp: np.ndarray, kf_rowv: np.ndarray) -> PredictorArrays:
        """The layout of an AR model (``a``, ``P``, ``hist``: size 0 without one; also
        kept as trained), its forecasts ``fc`` and a Kalman filter (copies)."""
        p = a.shape[0]
        ar = np.concatenate([np.asarray(P, dtype=float).reshape(p, p),
                             np.asarray(P, dtype=float).reshape(p, p),
                             np.stack([a, hist, a]).astype(float).reshape(3, p)])
        kf = np.vstack([kf_phi, kf_gain, kf_c, kf_x, kf_rowp, kf_rowv,
                        np.zeros(kf_x.shape[0])]).astype(float)
        return cls(np.ascontiguousarray(ar), np.array(fc, dtype=float),
                   np.ascontiguousarray(kf))

    @property
    def order(self) -> int:
        """The AR order p (0: no AR) [-]."""
        return int(self.ar.shape[1])

    @property
    def a(self) -> np.ndarray:
        """The AR coefficients (a view) [-]."""
        return ar_views(self.ar)[0]

    @property
    def kf_x(self) -> np.ndarray:
        """The Kalman filter's state (a view) [m, m/s]."""
        return kf_views(self.kf)[3]


@numba.njit(cache=True, inline="always")
def ar_views(ar):
    """The AR model's rows of :attr:`PredictorArrays.ar` as views:
    ``(a, P, hist, a0, P0)``."""
    p = ar.shape[1]
    return ar[2 * p], ar[:p], ar[2 * p + 1], ar[2 * p + 2], ar[p:2 * p]


@numba.njit(cache=True, inline="always")
def kf_views(kf):
    """The Kalman filter's rows of :attr:`PredictorArrays.kf` as views:
    ``(phi, gain, c, x, rowp, rowv, tmp)``."""
    n = kf.shape[1]
    return kf[:n], kf[n], kf[n + 1], kf[n + 2], kf[n + 3], kf[n + 4], kf[n + 5]


class Inputs(NamedTuple):
    """What one period takes in.

    Attributes
    ----------
    k : int
        Sample index (time k dt) [-].
    z : float
        MRU crane-tip displacement [m] (not finite: lost).
    y, v : float
        Winch compensation displacement [m] and speed [m/s] (encoders).
    op_y, op_v : float
        Operator's commanded hook travel [m] and speed [m/s].
    pz, pv : float
        The true (z, dz/dt) at t + tau, for the references that need the true future
        (simulation only) [m, m/s]; ignored otherwise.
    """

    k: int
    z: float
    y: float
    v: float
    op_y: float
    op_v: float
    pz: float
    pv: float


@numba.njit(cache=True, inline="always", error_model="numpy")
def period(lp, mp, sm, st, line, pa, s, predictors):
    """One period of the controller: ``(u, state)``.

    Parameters
    ----------
    lp : LawParams
    mp : MeasureParams
    sm : SmithModel
    st : PeriodState
    line : np.ndarray
        The Smith model's dead-time line of commands [-], updated in place.
    pa : PredictorArrays or None
        Updated in place (None without ``predictors``).
    s : Inputs
    predictors : bool
        Run the predictors' part (:func:`acquire`, :func:`forecast`); False only for a
        controller without a predictor (the compiled loops are then compiled without it).

    Returns
    -------
    u : float
        Spool command, within the drive's nominal command range and finite [-].
    state : PeriodState
    """
    # 1. measurement: gate, differentiator, the predictors' data acquisition
    v_est, zk, m = measure(mp, st.meas, s.z)
    fc_ref = (0.0, 0.0)
    if predictors:
        m = acquire(mp, m, pa, s.k, zk)
        # 2. the reference: the predictor's forecast ...
        fc_ref = forecast(mp, m, pa, s.k)
    # ... or the sample, or the preview (the source ``mp.ref``)
    r_pos, r_vel = select_reference(mp.ref, zk, v_est, fc_ref, s.pz, s.pv)
    # 3. the self-check and the law (on the Smith model's outputs, the MRU's freshness)
    corr_pos, corr_vel, v_model = smith_outputs(sm.m, st.xf, st.xs)
    u, cs = law(lp, st.law, s.k * lp.dt, r_pos, r_vel, zk, s.y, s.v, s.op_y, s.op_v,
                corr_pos, corr_vel, v_model, stale_time(_gate_state(m), mp.dt))
    pos, xf, xs = st.pos, st.xf, st.xs
    # 4. re-engaging after a fault (rare: not in the common path)
    if cs.reset != 0.0:
        if predictors and cs.reset == 2.0:  # after a state fault
            reset_predictors(pa, zk)
        pos, xf, xs, cs = reengage(cs, sm.hold, line, u)
    # 5. the Smith model: the command into its dead-time line, both copies one period on
    u1, u2, pos = delay_push(line, pos, u)
    xf, xs = smith_update(sm.m, xf, xs, u, u1, u2, sm.split)
    return u, PeriodState(m, cs, pos, xf, xs)


@numba.njit(cache=True, inline="always", error_model="numpy")
def measurement(mp, m, pa, k, z):
    """The MRU sample ``z`` [m] number ``k`` through :func:`measure`, then
    :func:`acquire`, as :func:`period` takes it: ``(v_est, zk, m)``. The samples before
    engaging (:func:`heavecomp.control.compiled.replay`)."""
    v_est, zk, m = measure(mp, m, z)
    return v_est, zk, acquire(mp, m, pa, k, zk)


@numba.njit(cache=True, inline="always", error_model="numpy")
def measure(mp, m, z):
    """The MRU sample's part of a period without arrays: the gate, then the filtered
    differentiator on the sample the gate hands on.

    Returns ``(v_est, zk, m)``: the speed estimate [m/s], the sample used [m] (the last
    good one for a refused sample) and the new :class:`MeasureState`.
    """
    # a lost, out-of-range, jumping or frozen sample: hold the last good one (count it)
    g, code = gate(_gate_params(mp), _gate_state(m), z)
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
def acquire(mp, m, pa, k, zk):
    """The predictors' part of the measurement: the steady-state Kalman filter and the AR
    data acquisition (block means, RLS update eq. 24-25, forecast eq. 28); returns ``m``.

    The AR takes the sample used ``zk`` [m], the Kalman-filtered motion (``prefilter``)
    or, while no fresh sample comes after engaging, its own forecast of the sample (a
    gap is no data).
    """
    acc, t_last = m.acc, m.t_last
    kf = pa.kf
    n = kf.shape[1]
    if mp.use_kf and k >= mp.k_on:  # steady-state Kalman filter
        _kalman(kf, zk)
    if pa.ar.shape[1] > 0 and k >= mp.k_blk0:  # AR data acquisition: block means
        x = zk
        if mp.prefilter:  # the AR sees the Kalman-filtered motion: c x
            x = 0.0
            for i in range(n):
                x += kf[n + 1, i] * kf[n + 2, i]
        elif m.n_bad > 0.0 and k >= mp.k_on:  # no fresh sample: the AR's own forecast
            x = ar_reference(pa.fc, k * mp.dt, 0.0, t_last, mp.dt * mp.dec)[0]
        done, value, acc, t = block_mean_step(acc, k, mp.dec, mp.dt, x)
        if done:
            t_last = t
            _ar_sample(pa.ar, pa.fc, value, mp.lam)
    return MeasureState(m.z_last, m.have, m.n_jump, m.z_raw, m.n_same, m.n_bad, m.run_ok,
                        m.off, m.z_jump0, m.lvl, m.lvl2, m.lvl_s, m.n_lvl, m.seg_s, m.seg_n,
                        m.sus, m.biased, m.lost,
                        m.implausible, m.biased_n, m.x1, m.x2, m.y1, m.y2, acc, t_last)


@numba.njit(cache=True, error_model="numpy")
def _kalman(kf, zk):
    """The MRU sample ``zk`` [m] through the Kalman filter of :attr:`PredictorArrays.kf`.
    (Not inlined: it takes an array.)"""
    phi, gain, c, x, _, _, tmp = kf_views(kf)
    kalman_step(phi, gain, c, x, tmp, zk)


@numba.njit(cache=True, error_model="numpy")
def _ar_sample(ar, fc, value, lam):
    """A new AR sample ``value`` [m]: the RLS update (eq. 24-25) of the model of
    :attr:`PredictorArrays.ar` and the forecasts from it (eq. 28), ``fc[0]`` the sample
    itself. (Not inlined: it takes arrays.)"""
    a, P, hist, _, _ = ar_views(ar)
    rls_update(a, P, hist, value, lam)  # eq. (24)-(25)
    fc[0] = value
    ar_forecast(a, hist, fc.shape[0] - 1, fc[1:])  # eq. (28)


@numba.njit(cache=True, inline="always", error_model="numpy")
def forecast(mp, m, pa, k):
    """The predictor's reference (z, dz/dt) at t + tau: the AR forecast (eq. 28,
    interpolated between block means) or the Kalman preview; (0, 0) for the others."""
    if mp.ref == REF_AR:
        return ar_reference(pa.fc, k * mp.dt, mp.horizon, m.t_last, mp.dt * mp.dec)
    if mp.ref == REF_KALMAN:
        kf = pa.kf
        n = kf.shape[1]
        r_pos = 0.0
        r_vel = 0.0
        for i in range(n):  # the preview rows times the state
            r_pos += kf[n + 3, i] * kf[n + 2, i]
            r_vel += kf[n + 4, i] * kf[n + 2, i]
        return r_pos, r_vel
    return 0.0, 0.0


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


@numba.njit(cache=True, error_model="numpy")
def reengage(cs, hold, line, u):
    """The Smith model's part of a re-engagement (``cs.reset``): both copies at the
    holding equilibrium ``hold``, the command ``u`` [-] all along the delay ``line``.
    Returns ``(pos, xf, xs, cs)``, the re-engagement flag cleared. (Not inlined: it
    takes an array, and runs only in the period of a re-engagement.)"""
    line[:] = u
    return 0, hold, hold, clear_reset(cs)


@numba.njit(cache=True)
def reset_predictors(pa, zk):
    """After a state fault, a predictor whose state is not finite is restarted: the AR
    model at its trained coefficients and covariance with its regressors and
    forecasts at the last good sample ``zk``, the Kalman filter's state at zero. A
    finite predictor is left alone (it never saw a refused sample)."""
    a, P, hist, a0, P0 = ar_views(pa.ar)
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(P))
            and np.all(np.isfinite(hist)) and np.all(np.isfinite(pa.fc))):
        p = a.shape[0]
        for i in range(p):  # element by element: an array assignment compiles numba's
            a[i] = a0[i]    # shape-mismatch message (~12 s from a cold cache)
            for j in range(p):
                P[i, j] = P0[i, j]
        hist[:] = zk
        pa.fc[:] = zk
    x = kf_views(pa.kf)[3]
    if not np.all(np.isfinite(x)):
        x[:] = 0.0


@numba.njit(cache=True)
def block_means(z, d):
    """Means of consecutive blocks of ``d`` samples, summed in order from 0 as
    :meth:`heavecomp.control.reference.ARHeavePredictor.collect` does (same bits): the
    training's AR data acquisition in one call."""
    n = z.shape[0] // d
    out = np.empty(n)
    for j in range(n):
        acc = 0.0
        for i in range(d):
            acc += z[j * d + i]
        out[j] = acc / d
    return out
