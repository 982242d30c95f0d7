"""Spectral screening: the linearised closed loop applied to a sea state's spectrum.

For one controller on one rig the loop is linear once its limits are left out: the
drive about its holding equilibrium (:class:`heavecomp.plant.DiscreteDrive`, with the
loop dead time), the PID of eq. (9)-(10), the Smith predictor of eq. (11)-(14), the
feedforward and the reference source. In the z-domain, with z = exp(i w dt),

    U = (C R + F R_v) / (1 + C (G0 - Gd + Gp))        (displacement: R, R_v of z)
    U = ((C + F) R_v + C L (Z + N)) / (1 + C (G0v - Gdv + Gpv) + C L Gp)   (speed)

with C the PID, G0 the delay-free model, Gd the delayed model, Gp the true drive (Gd
= Gp: the perfect model), F the feedforward gain 1 / velocity_gain and, in speed mode,
L the slow position hold (:func:`heavecomp.control.kernels.position_hold`: a low-pass
of the measured residual over ``position_time`` x 2/3, paid back over
``position_time``). The reference is
the crane-tip motion Z and the MRU noise N through the reference source:

- measured: R = Z + N, R_v = H_d (Z + N) (the filtered differentiator);
- a predictor (AR, Kalman): R = P (Z + N'), R_v = P_v (Z + N'), with P, P_v the
  frequency responses of the Wiener predictor for the cell's own crane-tip spectrum
  (:class:`heavecomp.predict.wiener.WienerPredictor`) on the AR's block means
  (period d dt, noise variance sigma^2 / d, horizon tau + latency + the block
  lag (d - 1) dt, as many taps as the AR's largest order): the optimal linear
  forecast with the AR's sampling and memory, which an AR
  model fitted on the training data approaches but does not reach (the first reason
  why the time domain disagrees);
- oracle: R = exp(i w tau) Z, R_v = i w exp(i w tau) Z (the true future, no noise).

The residual hook motion Z - Y, the winch stroke Y, its speed V and the load pressure
p_L are then Gaussian with spectra |H|^2 S_Z + |H_n|^2 S_N, which give per cell: the
significant residual (4 sqrt m0), the expected largest |residual| over the metric
window (Cartwright and Longuet-Higgins: sqrt(2 m0 ln N) + 0.577 sqrt(m0 / (2 ln N)),
N the number of extremes of either sign), the stroke and speed likewise, the fraction
of time with |p_L| above the relief pressure or |Y| beyond the stroke (Gaussian
tails; an expected count below half a controller period over the window is reported
as none, as a run counts periods), and the accuracy 1 - sigma_res / sigma_tip (eq.
29/30 for a Gaussian process: E|X| = sigma sqrt(2 / pi)). What it leaves out, and the
time domain does not: the relief valves, the end stop, the spool, speed and stroke limits acting (a
cell near a limit is nonlinear), the orifice's pressure-dependent gain, the AR's
finite order and training data, the gain adaptation.

A whole scatter diagram (every cell and heading, both controllers) takes a few
hundred milliseconds: the cell-independent responses are computed once per
controller, the Wiener designs are batched matrix products and one Levinson solve
per cell.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numba
import numpy as np

__all__ = ["SpectralLoop", "spectral_loop", "screen", "ROW_KEYS", "expected_max"]

#: the figures of a screened cell (as :func:`heavecomp.operability.criteria.row_from_metrics`)
ROW_KEYS = ("residual_hs_m", "peak_residual_m", "end_stop_fraction", "relief_fraction",
            "max_speed_fraction", "max_stroke_m", "accuracy")

_W_SIGNAL = np.linspace(0.02, 6.0, 600)  # [rad/s] the wave band (tip spectra, Wiener design)
_MEMORY = 20.0  # [s] the Wiener predictor's past


@dataclass(frozen=True, eq=False)
class SpectralLoop:
    """One controller's linearised loop on one rig, at every frequency it needs.

    Attributes
    ----------
    name, mode : str
        Controller and compensation mode.
    source : str
        Reference source kind (one of :data:`heavecomp.controllers.REFERENCES`).
    dt, tau, horizon : float
        Controller period, loop dead time, the predictor's forecast horizon [s].
    step : float
        The predictor's sample period (AR: its decimation x dt) [s].
    lag : float
        The mean age of the predictor's newest sample [s].
    taps : int
        The predictor's memory in samples (an AR's largest order) [-].
    noise_std : float
        MRU noise on each sample [m].
    omega : numpy.ndarray
        The wave band's grid [rad/s]; ``omega_n`` the noise's, up to pi / step.
    k_u, k_v, k_m : numpy.ndarray
        U per unit position reference, speed reference and measured tip motion (the
        speed mode's position hold) on ``omega`` (``k_un``, ``k_vn``, ``k_mn``: on
        ``omega_n``) [1/m, s/m, 1/m].
    g_y, g_v, g_p : numpy.ndarray
        The true drive's stroke [m], speed [m/s] and load pressure [Pa] per unit
        command, on ``omega`` (``*_n`` on ``omega_n``).
    h_d, h_dn : numpy.ndarray
        The filtered differentiator's response [1/s] (measured speed reference).
    stroke, relief, p_hold, max_speed : float
        The drive's stroke [m], relief pressure [Pa], holding pressure [Pa] and top
        hook speed [m/s].
    """

    name: str
    mode: str
    source: str
    dt: float
    tau: float
    horizon: float
    step: float
    lag: float
    taps: int
    noise_std: float
    omega: np.ndarray
    omega_n: np.ndarray
    k_u: np.ndarray
    k_v: np.ndarray
    k_un: np.ndarray
    k_vn: np.ndarray
    k_m: np.ndarray
    k_mn: np.ndarray
    g_y: np.ndarray
    g_v: np.ndarray
    g_p: np.ndarray
    g_yn: np.ndarray
    g_vn: np.ndarray
    g_pn: np.ndarray
    h_d: np.ndarray
    h_dn: np.ndarray
    stroke: float
    relief: float
    p_hold: float
    max_speed: float

    @property
    def speed(self) -> bool:
        """Speed compensation (else displacement)."""
        return self.mode == "speed"


def _responses(drive, omega: np.ndarray):
    """Per unit command: rows (stroke, speed, pressure) of the delayed drive, and the
    delay-free drive's (stroke, speed), at z = exp(i w dt)."""
    dt = drive.dead_time.dt
    phi = drive.phi_b @ drive.phi_a
    g1 = drive.phi_b @ drive.gam_a[:, 0]
    g2 = drive.gam_b[:, 0]
    m = drive.dead_time.whole
    z = np.exp(1j * omega * dt)
    n = phi.shape[0]
    # (z I - phi)^-1 b for every z: one batched solve
    a = z[:, None, None] * np.eye(n)[None] - phi[None]
    x_split = np.linalg.solve(a, np.broadcast_to(np.stack([g1, g2], axis=1),
                                                 (z.size, n, 2)))
    zc = z[:, None]
    delayed = x_split[:, :, 0] * zc ** (-(m + 1)) + x_split[:, :, 1] * zc ** (-m)
    free = x_split[:, :, 0] + x_split[:, :, 1]
    rows = np.stack([drive.c_pos, drive.c_vel, np.array([0.0, 1.0, 0.0, 0.0])])
    return delayed @ rows.T, free @ rows[:2].T, z


def _pid(gains, dt: float, z: np.ndarray) -> np.ndarray:
    """C(z) of eq. (9)-(10), filtered derivative (:func:`heavecomp.control.pid.pid_step`)."""
    zi = 1.0 / z
    c = gains.kp * np.ones_like(z)
    if gains.td > 0.0:
        tf = gains.td / gains.n_filter
        a_d, b_d = tf / (tf + dt), gains.td / (tf + dt)
        c = c + gains.kp * b_d * (1.0 - zi) / (1.0 - a_d * zi)
    if math.isfinite(gains.ti):
        c = c + gains.kp * dt / gains.ti / (1.0 - zi)
    return c


def spectral_loop(system, controller, mode: str) -> SpectralLoop:
    """The linearised loop of ``controller`` (a name or spec) on ``system`` in ``mode``
    (drive, dead time, period, MRU: :class:`heavecomp.system.System`)."""
    from heavecomp.control.build import build_controller
    from heavecomp.controllers import ARReference, KalmanReference, controller_config

    spec = controller_config(controller)
    ctrl = build_controller(system, spec, mode)
    drive = system.drive()
    speed = mode == "speed"
    dt = system.dt
    src = spec.reference
    step, lag, taps = dt, 0.0, int(round(_MEMORY / dt))
    if isinstance(src, ARReference):
        d = src.decimation
        step, lag, taps = d * dt, (d - 1) * dt, src.max_order
    elif isinstance(src, KalmanReference):
        step = 5 * dt  # the Kalman filter's forecast, as a Wiener forecast at 20 Hz
        taps = int(round(_MEMORY / step))
    omega_n = np.geomspace(0.02, math.pi / step, 200)
    out = {}
    for tag, om in (("", _W_SIGNAL), ("n", omega_n)):
        plant, free, z = _responses(drive, om)
        model, model_free, _ = _responses(ctrl.model, om)
        c = _pid(ctrl.gains, dt, z)
        k = 1 if speed else 0
        smith = (model_free[:, k] - model[:, k]) if spec.smith else 0.0
        den = 1.0 + c * (smith + plant[:, k])
        ff = (1.0 / ctrl.velocity_gain) if spec.feedforward else 0.0
        k_m = np.zeros_like(z)
        if speed:  # the position hold: v_pos = L (z_meas - y), L = low-pass / T
            alpha = ctrl._alpha_pos
            hold = alpha / (1.0 - (1.0 - alpha) / z) / ctrl.position_time
            den = den + c * hold * plant[:, 0]
            k_u, k_v, k_m = np.zeros_like(z), (c + ff) / den, c * hold / den
        else:
            k_u, k_v = c / den, ff / den
        b, a = ctrl.differentiator.b, ctrl.differentiator.a  # the controller's own filter
        zi = 1.0 / z
        h_d = (b[0] + b[1] * zi + b[2] * zi**2) / (a[0] + a[1] * zi + a[2] * zi**2)
        out.update({f"k_u{tag}": k_u, f"k_v{tag}": k_v, f"k_m{tag}": k_m,
                    f"g_y{tag}": plant[:, 0],
                    f"g_v{tag}": plant[:, 1], f"g_p{tag}": plant[:, 2], f"h_d{tag}": h_d})
    w = drive.winch
    return SpectralLoop(
        name=spec.name, mode=mode, source=src.kind, dt=dt, tau=system.delay,
        horizon=ctrl.forecast_horizon, step=step, lag=lag, taps=taps,
        noise_std=system.mru.noise_std,
        omega=_W_SIGNAL, omega_n=omega_n, k_u=out["k_u"], k_v=out["k_v"], k_un=out["k_un"],
        k_vn=out["k_vn"], k_m=out["k_m"], k_mn=out["k_mn"], g_y=out["g_y"], g_v=out["g_v"],
        g_p=out["g_p"], g_yn=out["g_yn"],
        g_vn=out["g_vn"], g_pn=out["g_pn"], h_d=out["h_d"], h_dn=out["h_dn"],
        stroke=w.spec.stroke, relief=w.relief_pressure, p_hold=abs(w.holding_pressure),
        max_speed=w.spec.max_speed)


def expected_max(m0: np.ndarray, m2: np.ndarray, duration: float) -> np.ndarray:
    """Expected largest |x| of a zero-mean Gaussian process over ``duration`` [s].

    N = 2 duration / Tz extremes of either sign (Tz = 2 pi sqrt(m0 / m2)); the
    Gumbel mean sqrt(2 m0 ln N) + 0.5772 sqrt(m0 / (2 ln N)) (N >= 3).
    """
    m0 = np.asarray(m0, float)
    tz = 2.0 * np.pi * np.sqrt(m0 / np.maximum(m2, 1e-300))
    n = np.maximum(2.0 * duration / np.maximum(tz, 1e-9), 3.0)
    ln = np.log(n)
    return np.sqrt(2.0 * m0 * ln) + 0.5772 * np.sqrt(m0 / (2.0 * ln))


def _tail(x: np.ndarray) -> np.ndarray:
    """P(X > x) of a standard normal."""
    from scipy.special import ndtr

    return ndtr(-x)


@numba.njit(cache=True)
def _levinson(col, b1, b2):  # pragma: no cover - compiled
    """Solve T x = b1 and T x = b2 for the symmetric Toeplitz T of each row of ``col``.

    Levinson's recursion (Golub and Van Loan, Algorithm 4.7.3), the one
    :func:`scipy.linalg.solve_toeplitz` runs, for many small systems at once (the
    tests compare the two).
    """
    m, n = col.shape
    x1 = np.empty((m, n))
    x2 = np.empty((m, n))
    y = np.empty(n)
    z = np.empty(n)
    for c in range(m):
        r0 = col[c, 0]
        y[0] = -col[c, 1] / r0 if n > 1 else 0.0
        x1[c, 0] = b1[c, 0] / r0
        x2[c, 0] = b2[c, 0] / r0
        beta, alpha = 1.0, y[0]
        for k in range(1, n):
            beta = (1.0 - alpha * alpha) * beta
            s1 = b1[c, k]
            s2 = b2[c, k]
            for i in range(k):
                s1 -= col[c, k - i] * x1[c, i]
                s2 -= col[c, k - i] * x2[c, i]
            mu1 = s1 / (r0 * beta)
            mu2 = s2 / (r0 * beta)
            for i in range(k):
                x1[c, i] += mu1 * y[k - 1 - i]
                x2[c, i] += mu2 * y[k - 1 - i]
            x1[c, k] = mu1
            x2[c, k] = mu2
            if k < n - 1:
                acc = col[c, k + 1]
                for i in range(k):
                    acc += col[c, k - i] * y[i]
                alpha = -acc / (r0 * beta)
                for i in range(k):
                    z[i] = y[i] + alpha * y[k - 1 - i]
                for i in range(k):
                    y[i] = z[i]
                y[k] = alpha
    return x1, x2


def _wiener_responses(loop: SpectralLoop, s_tip: np.ndarray):
    """The Wiener predictor of each cell's spectrum (rows of ``s_tip`` on loop.omega):
    its responses (P, P_v) on ``omega`` and ``omega_n``, and the noise variance it sees."""
    step, om = loop.step, loop.omega
    lags = np.arange(loop.taps) * step
    h = loop.horizon + loop.lag
    dw = np.gradient(om)
    ws = s_tip * dw  # cells x omega
    cos0 = np.cos(np.outer(om, lags))
    col = ws @ cos0  # autocovariances at the lags
    b_pos = ws @ np.cos(np.outer(om, h + lags))
    b_vel = -(ws * om) @ np.sin(np.outer(om, h + lags))
    d = max(1, int(round(step / loop.dt)))
    var_n = loop.noise_std**2 / d  # the block means' noise
    col[:, 0] += np.maximum(var_n, 1e-12 * col[:, 0])  # a floor keeps noise-free cells regular
    w_pos, w_vel = _levinson(col, b_pos, b_vel)
    out = []
    for grid in (om, loop.omega_n):
        e = np.exp(-1j * np.outer(lags + loop.lag, grid))  # taps x omega
        out.append((w_pos @ e, w_vel @ e))
    return out, var_n


def screen(loop: SpectralLoop, seas: Sequence, vessel=None, duration: float = 580.0
           ) -> dict[str, np.ndarray]:
    """The figures of ``loop`` in each sea of ``seas`` (:class:`heavecomp.sea.SeaState`).

    Parameters
    ----------
    loop : SpectralLoop
        From :func:`spectral_loop`.
    seas : sequence of SeaState
        The cells (each with its heading and spreading).
    vessel : CraneVessel or None
        The crane vessel (None: the default).
    duration : float
        The window the expected maxima are taken over [s] (AHC-Bench's metric window:
        580 s).

    Returns
    -------
    dict
        :data:`ROW_KEYS` and ``residual_m0``, ``tip_m0`` as arrays over the cells (SI).
    """
    from heavecomp.motion import sea_transfer
    from heavecomp.sea import densities
    from heavecomp.vessel import CraneVessel

    vessel = CraneVessel.default() if vessel is None else vessel
    om, omn = loop.omega, loop.omega_n
    seas = list(seas)
    transfer: dict[tuple, np.ndarray] = {}
    rows = np.empty((len(seas), om.size))
    waves: dict[tuple, int] = {}  # a cell's wave spectrum is the same at every heading
    which = np.empty(len(seas), dtype=int)
    for i, sea in enumerate(seas):
        key = (sea.heading, sea.spreading)
        if key not in transfer:
            transfer[key] = np.abs(sea_transfer(vessel, om, sea)) ** 2
        rows[i] = transfer[key]
        which[i] = waves.setdefault((sea.hs, sea.tp, sea.spectrum, sea.gamma, sea.sigma_a,
                                     sea.sigma_b), len(waves))
    unique = [None] * len(waves)
    for i, k in enumerate(which):
        unique[k] = seas[i]
    s_tip = rows * densities(unique, om)[which]
    iw = 1j * om
    if loop.source == "oracle":
        pre = np.exp(1j * om * loop.tau)
        p, pv = pre[None], (iw * pre)[None]
        pn = pvn = np.zeros((1, omn.size))
        var_n = 0.0
    elif loop.source == "measured":
        p, pv = np.ones((1, om.size)), loop.h_d[None]
        pn, pvn = np.ones((1, omn.size)), loop.h_dn[None]
        var_n = loop.noise_std**2
    else:  # a predictor: the cell's Wiener forecast with the predictor's sampling
        ((p, pv), (pn, pvn)), var_n = _wiener_responses(loop, s_tip)
    # commands per unit tip motion / noise, then the drive's outputs
    u = loop.k_u * p + loop.k_v * pv + loop.k_m
    un = loop.k_un * pn + loop.k_vn * pvn
    s_noise = var_n * loop.step / np.pi  # white, one-sided, on [0, pi / step]
    s_hold = loop.noise_std**2 * loop.dt / np.pi  # the position hold's MRU noise (100 Hz)
    dw, dwn = np.gradient(om), np.gradient(omn)

    un2 = np.abs(un) ** 2 * s_noise if var_n else 0.0
    hold2 = np.abs(loop.k_mn) ** 2 * s_hold

    def moments(g_sig, g_noise, one=0.0):
        """(m0, m2) of (one - g u) Z + g (noise terms): signal, predictor and hold noise."""
        sig = np.abs(one - g_sig * u) ** 2 * s_tip
        noise = np.abs(g_noise) ** 2 * (un2 + hold2)
        w0, w2 = dw, dw * om**2
        n0, n2 = dwn, dwn * omn**2
        return sig @ w0 + noise @ n0, sig @ w2 + noise @ n2

    m0_r, m2_r = moments(loop.g_y, loop.g_yn, 1.0)
    m0_y, m2_y = moments(loop.g_y, loop.g_yn)
    m0_v, m2_v = moments(loop.g_v, loop.g_vn)
    m0_p, _ = moments(loop.g_p, loop.g_pn)
    m0_z = s_tip @ dw
    if loop.speed:  # Hc: the residual speed against the tip's speed
        acc = 1.0 - np.sqrt(m2_r / np.maximum(s_tip * om**2 @ dw, 1e-300))
    else:
        acc = 1.0 - np.sqrt(m0_r / np.maximum(m0_z, 1e-300))
    sd_p, sd_y = np.sqrt(m0_p), np.sqrt(m0_y)
    relief = (_tail((loop.relief - loop.p_hold) / np.maximum(sd_p, 1e-300))
              + _tail((loop.relief + loop.p_hold) / np.maximum(sd_p, 1e-300)))
    end_stop = 2.0 * _tail(loop.stroke / np.maximum(sd_y, 1e-300))
    # a run counts controller periods: an expected count under half a period is none
    periods = duration / loop.dt
    relief = np.where(relief * periods < 0.5, 0.0, relief)
    end_stop = np.where(end_stop * periods < 0.5, 0.0, end_stop)
    return {
        "residual_hs_m": 4.0 * np.sqrt(m0_r),
        "peak_residual_m": expected_max(m0_r, m2_r, duration),
        "end_stop_fraction": end_stop,
        "relief_fraction": relief,
        "max_speed_fraction": expected_max(m0_v, m2_v, duration) / loop.max_speed,
        "max_stroke_m": expected_max(m0_y, m2_y, duration),
        "accuracy": acc,
        "residual_m0": m0_r,
        "tip_m0": m0_z,
    }
