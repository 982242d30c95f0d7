"""The optimal linear predictor from noisy samples, for a known spectrum (Wiener-Kolmogorov).

For a zero-mean stationary process z with one-sided spectrum S(omega), measured
as y_k = z(t_k) + e_k with white noise of variance r, the best linear predictor
of z(t_k + tau) from the last L samples, z_hat = sum_j w_j y_{k-j}, solves the
normal (Wiener-Hopf) equations

    sum_i (R(|i - j| dt) + r delta_ij) w_i = R(tau + j dt),   j = 0 .. L-1,

with the autocovariance R(s) = int_0^inf S(omega) cos(omega s) domega. The
matrix is symmetric Toeplitz, solved by Levinson recursion
(:func:`scipy.linalg.solve_toeplitz`). The speed dz/dt(t + tau) uses the
right-hand side R'(tau + j dt). The minimum error variance is
R(0) - w . R(tau + j dt). Because it knows the true spectrum this is a bound
on what any causal linear predictor with the same memory can do, not a product.

Through an instrument (:meth:`WienerPredictor.from_measurement`): an MRU built like the
instrument measures y_k = (h * z)(t_k) + n_k, its heave filter and latency h (transfer
H(jw)) on the true motion plus a coloured error n of one-sided spectrum S_n, independent
of z. The same normal equations hold with the covariances of that y:

    E[y_i y_j] = R_y(|i - j| dt),  S_y = |H|^2 S + S_n,
    E[z(t + s) y(t)] = C(s) = int_0^inf S(w) Re(conj(H(jw)) exp(jws)) dw,

(z = Re sum c e^(jwt) and h * z = Re sum c H e^(jwt) give E = sum |c|^2/2 Re(conj(H)
e^(jws))), so the right-hand sides are C(tau + j dt) and C'(tau + j dt); the error variance
R(0) - w . C(tau + j dt). H = 1, S_n = 0 and a white r is the case above.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from heavecomp._validation import require_nonnegative, require_positive

__all__ = ["WienerPredictor", "autocovariance"]


def autocovariance(
    omega: np.ndarray, s: np.ndarray, lags: np.ndarray, derivative: int = 0
) -> np.ndarray:
    """R(lag) (derivative 0) or dR/dlag (derivative 1) of a one-sided spectrum.

    R(s) = sum_j w_j S(omega_j) cos(omega_j s), with the weights w = gradient(omega)
    (trapezoid-like, on any grid). When both ``omega`` and ``lags`` are uniform grids
    (the usual case: thousands of lags on thousands of frequencies) the sum over j is
    a chirp-z transform, O((n + m) log(n + m)) instead of n m cosines
    (:class:`scipy.signal.CZT`; the same sum to ~1e-10 relative, tested against the
    direct one).

    Parameters
    ----------
    omega : np.ndarray
        Frequency grid [rad/s] (uniform or not; trapezoid weights).
    s : np.ndarray
        One-sided spectral density on ``omega`` [m^2 s/rad]; complex: a cross-spectrum
        S conj(H), and the sum is Re sum_j w_j s_j exp(i omega_j lag) (its derivative
        for 1), the cross-covariance C(lag) of the module docstring.
    lags : np.ndarray
        Time lags [s].
    derivative : int
        0 for R, 1 for R'.
    """
    omega = np.asarray(omega, dtype=float)
    lags = np.asarray(lags, dtype=float)
    s = np.asarray(s)
    ws = (s if np.iscomplexobj(s) else s.astype(float)) * np.gradient(omega)
    if len(lags) >= 64 and len(omega) >= 64 and _uniform(omega) and _uniform(lags):
        return _autocovariance_czt(omega, ws, lags, derivative)
    return _autocovariance_direct(omega, ws, lags, derivative)


def _uniform(x: np.ndarray) -> bool:
    """Whether ``x`` is an increasing uniform grid (to 1e-9 of its step)."""
    d = np.diff(x)
    return bool(d[0] > 0.0 and np.all(np.abs(d - d[0]) <= 1e-9 * d[0]))


def _autocovariance_direct(omega: np.ndarray, ws: np.ndarray, lags: np.ndarray,
                           derivative: int) -> np.ndarray:
    """The sum over frequencies for each lag, in blocks of lags."""
    out = np.empty(len(lags))
    if np.iscomplexobj(ws):  # Re sum c exp(i omega lag), c = ws (i omega)^derivative
        c = ws * (1j * omega) ** derivative
        for i0 in range(0, len(lags), 512):
            out[i0 : i0 + 512] = (np.exp(1j * omega[None, :] * lags[i0 : i0 + 512, None])
                                  @ c).real
        return out
    for i0 in range(0, len(lags), 512):  # blocks keep the lag x frequency product small
        lag = lags[i0 : i0 + 512, None]
        if derivative == 0:
            out[i0 : i0 + 512] = np.cos(omega[None, :] * lag) @ ws
        else:
            out[i0 : i0 + 512] = -(np.sin(omega[None, :] * lag) * omega[None, :]) @ ws
    return out


def _autocovariance_czt(omega: np.ndarray, ws: np.ndarray, lags: np.ndarray,
                        derivative: int) -> np.ndarray:
    """The same sum on uniform grids omega_j = omega_0 + j d_omega, s_k = s_0 + k d_s.

    R(s_k) = Re sum_j c_j exp(i omega_j s_k) with c_j = w_j S_j (times i omega_j for R'),
    and exp(i omega_j s_k) = exp(i omega_0 s_k) exp(i j d_omega s_0) W^(j k),
    W = exp(i d_omega d_s): a chirp-z transform of c_j exp(i j d_omega s_0).
    """
    from scipy.signal import CZT

    d_w = (omega[-1] - omega[0]) / (len(omega) - 1)
    d_s = (lags[-1] - lags[0]) / (len(lags) - 1)
    c = ws.astype(complex) if derivative == 0 else ws * (1j * omega)  # (ws may be complex)
    c = c * np.exp(1j * d_w * lags[0] * np.arange(len(omega)))
    out = CZT(len(omega), len(lags), w=np.exp(1j * d_w * d_s), a=1.0)(c)
    return (out * np.exp(1j * omega[0] * lags)).real


def _lags(dt: float, noise_std: float, horizon: float, memory: float) -> np.ndarray:
    """The predictor's lags 0, dt, ... over ``memory`` [s], the arguments checked."""
    require_positive("dt [s]", dt)
    require_nonnegative("noise_std [m]", noise_std)
    require_nonnegative("horizon [s]", horizon)
    n = int(round(require_positive("memory [s]", memory) / dt))
    return np.arange(n) * dt


@dataclass(frozen=True)
class WienerPredictor:
    """FIR weights of the optimal tau-ahead predictor of z and dz/dt.

    Attributes
    ----------
    dt : float
        Sample period [s].
    horizon : float
        tau [s].
    w_pos, w_vel : np.ndarray
        Weights on y_k, y_{k-1}, ... for z(t+tau) [-] and dz/dt(t+tau) [1/s].
    error_variance : float
        Minimum mean-square error of the z forecast [m^2].
    variance : float
        R(0), the variance of z [m^2].
    """

    dt: float
    horizon: float
    w_pos: np.ndarray
    w_vel: np.ndarray
    error_variance: float
    variance: float

    @classmethod
    def from_spectrum(
        cls,
        omega: np.ndarray,
        s: np.ndarray,
        dt: float,
        noise_std: float,
        horizon: float,
        memory: float = 40.0,
    ) -> WienerPredictor:
        """Solve the Wiener-Hopf equations for the spectrum ``s`` on ``omega``.

        Parameters
        ----------
        omega, s : np.ndarray
            One-sided spectrum [rad/s], [m^2 s/rad].
        dt : float
            Sample period [s].
        noise_std : float
            Standard deviation of the white measurement noise [m].
        horizon : float
            Forecast horizon tau [s].
        memory : float
            Length of the past used [s].
        """
        lags = _lags(dt, noise_std, horizon, memory)
        col = autocovariance(omega, s, lags)
        r0 = float(col[0])
        col = col.copy()
        col[0] += max(noise_std**2, 1e-12 * r0)  # a tiny floor keeps noise-free cases regular
        b_pos = autocovariance(omega, s, horizon + lags)
        b_vel = autocovariance(omega, s, horizon + lags, derivative=1)
        return cls._solved(dt, horizon, col, b_pos, b_vel, r0)

    @classmethod
    def from_measurement(
        cls,
        omega: np.ndarray,
        s: np.ndarray,
        dt: float,
        horizon: float,
        transfer: np.ndarray,
        noise_omega: np.ndarray,
        noise_psd: np.ndarray,
        noise_std: float = 0.0,
        memory: float = 40.0,
    ) -> WienerPredictor:
        """The optimal predictor from an instrument's samples y = h * z + n (module docstring).

        Parameters
        ----------
        omega, s : np.ndarray
            The true motion's one-sided spectrum [rad/s], [m^2 s/rad].
        dt : float
            Sample period [s].
        horizon : float
            Forecast horizon tau [s], from the time stamp of the latest sample (the
            instrument's latency is part of ``transfer``).
        transfer : np.ndarray
            The instrument's transfer H(j omega) from true to measured motion on
            ``omega``, complex [-].
        noise_omega, noise_psd : np.ndarray
            The measurement error's one-sided spectrum [rad/s], [m^2 s/rad], independent
            of z, on its own grid (an inertial MRU's lies near its filter corner, far
            below the waves).
        noise_std : float
            White noise on each sample on top of it [m].
        memory : float
            Length of the past used [s].
        """
        lags = _lags(dt, noise_std, horizon, memory)
        h = np.asarray(transfer, dtype=complex)
        s = np.asarray(s, dtype=float)
        r0 = float(autocovariance(omega, s, lags[:1])[0])
        col = autocovariance(omega, np.abs(h) ** 2 * s, lags) \
            + autocovariance(noise_omega, noise_psd, lags)
        col[0] += max(noise_std**2, 1e-12 * float(col[0]))
        cross = s * np.conj(h)
        b_pos = autocovariance(omega, cross, horizon + lags)
        b_vel = autocovariance(omega, cross, horizon + lags, derivative=1)
        return cls._solved(dt, horizon, col, b_pos, b_vel, r0)

    @classmethod
    def _solved(cls, dt: float, horizon: float, col: np.ndarray, b_pos: np.ndarray,
                b_vel: np.ndarray, r0: float) -> WienerPredictor:
        """The predictor from the normal equations: the measurement's autocovariance
        ``col`` (a Toeplitz column) against its cross-covariances ``b_pos``, ``b_vel`` with
        the motion and its speed tau ahead; ``r0`` the motion's variance [m^2]."""
        from scipy.linalg import solve_toeplitz

        w_pos = solve_toeplitz(col, b_pos)
        w_vel = solve_toeplitz(col, b_vel)
        err = r0 - float(w_pos @ b_pos)
        return cls(dt, horizon, w_pos, w_vel, err, r0)

    def apply(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Causal forecasts (z(t_k + tau), dz/dt(t_k + tau)) from samples y_0..y_k, for every k."""
        from scipy.signal import fftconvolve

        y = np.asarray(y, dtype=float)
        n = len(y)
        return fftconvolve(y, self.w_pos)[:n], fftconvolve(y, self.w_vel)[:n]
