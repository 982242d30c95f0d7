"""Heave prediction by a sum of stochastic oscillators and a steady-state Kalman filter.

The crane-tip vertical motion ``z(t)`` is modelled as the sum of ``n`` independent
damped oscillators driven by white noise (the Wiener-Kolmogorov predictor in
Kalman form, after Neupert et al. 2008 and Kuechler et al. 2011). Mode ``i`` has
the state ``(x_i, v_i)``::

    dx_i = v_i dt,   dv_i = (-w_i^2 x_i - 2 zeta_i w_i v_i) dt + sqrt(q_i) dW_i,

``z = sum x_i`` and ``dz/dt = sum v_i``. The MRU gives ``y_k = z(t_k) + e_k``,
``e_k ~ N(0, r)``. The mode set is fitted to the spectrum of ``z``
(:func:`estimate_spectrum`, :func:`fit_modes`); the filter runs at the MRU rate
on every sample (:class:`ModalPredictor`, :class:`KalmanHeavePredictor`) and the
forecast ``tau`` ahead propagates the filtered state with ``expm(A tau)``.

scipy and numba are imported inside the functions that need them, so that
``import heavecomp.predict`` stays light.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from heavecomp._validation import (
    HeavecompInputError,
    require_finite,
    require_finite_array,
    require_nonnegative,
    require_positive,
)
from heavecomp.predict.ar import _require_int

if TYPE_CHECKING:
    from collections.abc import Callable

    from numpy.typing import ArrayLike, NDArray

__all__ = [
    "ModeSet",
    "fit_modes",
    "estimate_spectrum",
    "ModalPredictor",
    "KalmanHeavePredictor",
]

_BAND_LEVEL = 0.01  # the fitted band is where s >= 1 % of its peak
_OVERLAP = 1.5  # half-power bandwidth 2 zeta_i w_i = _OVERLAP * width of mode i's cell
_ZETA_MAX = 0.7  # cap on zeta: wider modes would only add low-frequency energy
_R_FLOOR = 1e-12  # r >= _R_FLOOR * Var(z): keeps the Riccati equation regular at noise_std = 0
_FLOOR_FREQ = 2.0  # [Hz] the white-noise floor is the median PSD above this frequency
_ROW_CACHE = 64  # distinct horizons whose preview rows a KalmanHeavePredictor keeps


def _array(name: str, values: ArrayLike) -> NDArray[np.float64]:
    """A finite, 1-D, read-only float64 copy of ``values``."""
    arr = np.array(require_finite_array(name, values), dtype=np.float64)
    if arr.ndim != 1 or arr.size < 1:
        raise HeavecompInputError(f"{name} must be 1-D and non-empty, got shape {arr.shape}")
    arr.flags.writeable = False
    return arr


@dataclass(frozen=True, eq=False)
class ModeSet:
    """A set of independent white-noise-driven damped oscillators.

    Parameters
    ----------
    omega : numpy.ndarray, shape (n,)
        Undamped natural frequencies ``w_i`` [rad/s], > 0.
    zeta : numpy.ndarray, shape (n,)
        Damping ratios ``zeta_i`` [-], > 0.
    q : numpy.ndarray, shape (n,)
        Intensities of the white acceleration noise ``q_i`` [m^2 s^-3], >= 0, not all 0:
        ``E[(sqrt(q_i) dW)^2] = q_i dt``.
    misfit : float
        Relative L2 misfit of the fit that produced the set [-]; NaN if not fitted.

    Notes
    -----
    One-sided spectral density of ``x_i`` per rad/s. The transfer function from the
    acceleration noise to ``x_i`` is ``H(jw) = 1 / (w_i^2 - w^2 + 2j zeta_i w_i w)``;
    white noise of intensity ``q`` has the two-sided density ``q / (2 pi)`` per rad/s
    (its autocovariance is ``q delta(t) = int q/(2 pi) e^{jwt} dw``). So the
    two-sided density of ``x_i`` is ``q |H|^2 / (2 pi)`` and the one-sided one, twice
    that on ``w >= 0``, is ``S_i = q / (pi ((w_i^2 - w^2)^2 + (2 zeta_i w_i w)^2))``.
    With ``int_-inf^inf dw / |w_i^2 - w^2 + 2j zeta_i w_i w|^2 = pi / (2 zeta_i w_i^3)``
    (residues), ``int_0^inf S_i dw = q / (2 pi) * pi / (2 zeta_i w_i^3)
    = q / (4 zeta_i w_i^3) = Var(x_i)``, which is also the (1,1) entry of the stationary
    Lyapunov solution of the state-space form.
    """

    omega: np.ndarray
    zeta: np.ndarray
    q: np.ndarray
    misfit: float = math.nan

    def __post_init__(self) -> None:
        arrays = {name: _array(name, getattr(self, name)) for name in ("omega", "zeta", "q")}
        if len({a.size for a in arrays.values()}) != 1:
            sizes = {k: v.size for k, v in arrays.items()}
            raise HeavecompInputError(f"omega, zeta and q differ in length: {sizes}")
        if np.any(arrays["omega"] <= 0.0) or np.any(arrays["zeta"] <= 0.0):
            raise HeavecompInputError("omega and zeta must be > 0 for every mode")
        if np.any(arrays["q"] < 0.0) or not np.any(arrays["q"] > 0.0):
            raise HeavecompInputError("q must be >= 0 for every mode and > 0 for at least one")
        misfit = float(self.misfit)
        if not (math.isnan(misfit) or (math.isfinite(misfit) and misfit >= 0.0)):
            raise HeavecompInputError(f"misfit must be >= 0 or NaN, got {self.misfit!r}")
        for name, arr in arrays.items():
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "misfit", misfit)

    def __len__(self) -> int:
        return int(self.omega.size)

    def density(self, omega: ArrayLike) -> NDArray[np.float64]:
        """Model one-sided spectral density of ``z`` [m^2 s/rad] at ``omega`` [rad/s].

        ``S(w) = sum_i q_i / (pi ((w_i^2 - w^2)^2 + (2 zeta_i w_i w)^2))`` (see Notes
        of the class); ``omega`` of any shape, the result has the same shape.
        """
        w = require_finite_array("omega", omega)
        return np.tensordot(self._unit_density(w.ravel()), self.q, axes=1).reshape(w.shape)

    def _unit_density(self, w: NDArray[np.float64]) -> NDArray[np.float64]:
        """Densities of the modes with ``q = 1``, shape (len(w), n) [m^2 s/rad per m^2 s^-3]."""
        w0, z = self.omega, self.zeta
        den = (w0**2 - w[:, None] ** 2) ** 2 + (2.0 * z * w0 * w[:, None]) ** 2
        return 1.0 / (math.pi * den)

    def variance(self) -> float:
        """Model variance of ``z``, ``sum_i q_i / (4 zeta_i w_i^3)`` [m^2]."""
        return float(np.sum(self.q / (4.0 * self.zeta * self.omega**3)))

    def state_space(
        self,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Continuous-time model ``dX = A X dt + dB``, ``E[dB dB^T] = Gq dt``.

        Returns
        -------
        A : numpy.ndarray, shape (2n, 2n)
            Block diagonal, block ``i`` = ``[[0, 1], [-w_i^2, -2 zeta_i w_i]]`` [1/s, 1/s^2];
            the state is ordered ``[x_1, v_1, x_2, v_2, ...]`` [m, m/s].
        Gq : numpy.ndarray, shape (2n, 2n)
            Process-noise covariance rate, ``q_i`` at ``(2i+1, 2i+1)`` [m^2 s^-3], else 0.
        c_pos, c_vel : numpy.ndarray, shape (2n,)
            ``z = c_pos @ X`` ([1, 0, 1, 0, ...]) and ``dz/dt = c_vel @ X`` ([0, 1, 0, 1, ...]).
        """
        n = len(self)
        a = np.zeros((2 * n, 2 * n))
        gq = np.zeros((2 * n, 2 * n))
        i = np.arange(n)
        a[2 * i, 2 * i + 1] = 1.0
        a[2 * i + 1, 2 * i] = -self.omega**2
        a[2 * i + 1, 2 * i + 1] = -2.0 * self.zeta * self.omega
        gq[2 * i + 1, 2 * i + 1] = self.q
        c_pos = np.tile([1.0, 0.0], n)
        return a, gq, c_pos, np.tile([0.0, 1.0], n)


def _discretise(modes: ModeSet, h: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact ``phi = expm(A h)`` and ``Qd = int_0^h expm(A s) Gq expm(A s)^T ds``.

    Van Loan (1978): ``expm([[-A, Gq], [0, A^T]] h) = [[., F12], [0, F22]]`` gives
    ``phi = F22^T`` and ``Qd = phi @ F12``. The modes are independent, so it is done
    on each 2 x 2 block (a 4 x 4 exponential each) and the blocks are assembled.
    """
    from scipy.linalg import expm

    a, gq, _, _ = modes.state_space()
    n2 = a.shape[0]
    phi, qd = np.zeros((n2, n2)), np.zeros((n2, n2))
    for b in range(0, n2, 2):
        blk = slice(b, b + 2)
        m = np.zeros((4, 4))
        m[:2, :2], m[:2, 2:], m[2:, 2:] = -a[blk, blk], gq[blk, blk], a[blk, blk].T
        f = expm(m * h)
        phi[blk, blk] = f[2:, 2:].T
        qd[blk, blk] = phi[blk, blk] @ f[:2, 2:]
    return phi, 0.5 * (qd + qd.T)


def _filter_loop(phi, gain, c, y, x0, out):  # pragma: no cover - compiled by numba
    """Steady-state Kalman filter, in place into ``out``; returns the count of skipped samples."""
    n = x0.shape[0]
    x = x0.copy()
    xp = np.empty(n)
    skipped = 0
    for k in range(y.shape[0]):
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += phi[i, j] * x[j]
            xp[i] = acc
        innov = y[k]
        if np.isfinite(innov):
            for i in range(n):
                innov -= c[i] * xp[i]
            for i in range(n):
                x[i] = xp[i] + gain[i] * innov
        else:
            skipped += 1
            for i in range(n):
                x[i] = xp[i]
        for i in range(n):
            out[k, i] = x[i]
    return skipped


_compiled: list[Callable[..., int]] = []


def _filter_kernel() -> Callable[..., int]:
    """:func:`_filter_loop` compiled by ``numba.njit(cache=True)`` on first use."""
    if not _compiled:
        import numba

        _compiled.append(numba.njit(cache=True)(_filter_loop))
    return _compiled[0]


def fit_modes(
    omega: ArrayLike,
    s: ArrayLike,
    n_modes: int = 10,
    band: tuple[float, float] | None = None,
) -> ModeSet:
    """Fit a :class:`ModeSet` to a one-sided spectrum by non-negative least squares.

    Parameters
    ----------
    omega : array_like, shape (m,)
        Increasing frequency grid [rad/s], >= 0, m >= 2.
    s : array_like, shape (m,)
        Target one-sided density [m^2 s/rad], >= 0 with a positive peak.
    n_modes : int
        Number of modes [-], >= 1.
    band : (float, float) or None
        Frequency band ``(lo, hi)`` [rad/s] the modes are placed in; default: from the
        first to the last grid point where ``s >= 1 %`` of its peak.

    Returns
    -------
    ModeSet
        Modes whose fitted intensity is 0 are dropped, so it may hold fewer than
        ``n_modes``. ``misfit = ||S_model - s||_2 / ||s||_2`` over the whole grid.

    Notes
    -----
    The band is cut into ``n_modes`` cells of equal energy (equal shares of the
    integral of ``s`` over the band; evenly spaced frequencies would leave a peaked
    JONSWAP spectrum with two or three modes across its peak: misfit about 40 % for
    ten modes against 8 % here). Mode ``i`` sits at the centre of cell ``i``, width
    ``d_i`` (at least the grid spacing), with ``zeta_i = 1.5 d_i / (2 w_i)`` (at most
    0.7): its half-power band ``2 zeta_i w_i`` is 1.5 cells wide, so neighbours
    overlap and the sum has no ripple. The intensities solve ``min ||B q - s||_2``,
    ``q >= 0`` (:func:`scipy.optimize.nnls`, columns scaled to unit norm), linear in
    ``s``: the energetic band, which the forecast needs, dominates the fit.
    """
    from scipy.optimize import nnls

    w, sv = require_finite_array("omega", omega), require_finite_array("s", s)
    if w.ndim != 1 or w.shape != sv.shape or w.size < 2:
        raise HeavecompInputError(
            f"omega and s must be 1-D of equal length >= 2, got shapes {w.shape} and {sv.shape}"
        )
    if np.any(w < 0.0) or np.any(np.diff(w) <= 0.0):
        raise HeavecompInputError("omega must be >= 0 and increasing")
    if np.any(sv < 0.0) or not sv.max() > 0.0:
        raise HeavecompInputError("s must be >= 0 with a positive peak")
    n = _require_int("n_modes", n_modes, 1)
    if band is None:
        idx = np.flatnonzero(sv >= _BAND_LEVEL * sv.max())
        lo, hi = float(w[idx[0]]), float(w[idx[-1]])
    else:
        lo, hi = (require_positive(f"band[{i}]", v) for i, v in enumerate(band))
        if hi <= lo:
            raise HeavecompInputError(f"band must be (lo, hi) with hi > lo, got {band!r}")
    step = float(np.median(np.diff(w)))
    lo, hi = max(lo, step), max(hi, lo + step)  # a non-empty band of positive frequencies
    # equal-energy cells: the edges are quantiles of the cumulative integral of s
    grid = np.unique(np.concatenate([[lo, hi], w[(w > lo) & (w < hi)]]))
    g = np.interp(grid, w, sv) + 1e-12 * sv.max()  # the tiny floor keeps cum increasing
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (g[1:] + g[:-1]) * np.diff(grid))])
    edges = np.interp(np.linspace(0.0, 1.0, n + 1), cum / cum[-1], grid)
    centre = 0.5 * (edges[1:] + edges[:-1])
    zeta = np.minimum(_OVERLAP * np.maximum(np.diff(edges), step) / (2.0 * centre), _ZETA_MAX)
    basis = ModeSet(centre, zeta, np.ones(n))._unit_density(w)
    norm = np.linalg.norm(basis, axis=0)
    q = nnls(basis / norm, sv)[0] / norm
    keep = q > 0.0
    if not np.any(keep):  # pragma: no cover - s has a positive peak inside the band
        raise HeavecompInputError("fit_modes found no mode with positive intensity")
    misfit = float(np.linalg.norm(basis @ q - sv) / np.linalg.norm(sv))
    return ModeSet(centre[keep], zeta[keep], q[keep], misfit)


def _welch(
    x: ArrayLike, dt: float, segment: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """Welch PSD per rad/s (one-sided) and the median level above 2 Hz [m^2 s/rad]."""
    from scipy.signal import welch

    arr = require_finite_array("x", x)
    dt, segment = require_positive("dt", dt), require_positive("segment", segment)
    if arr.ndim != 1 or arr.size < 8:
        raise HeavecompInputError(f"x must be 1-D with >= 8 samples, got shape {arr.shape}")
    nper = int(min(arr.size, max(8, round(segment / dt))))
    f, pxx = welch(arr, fs=1.0 / dt, window="hann", nperseg=nper, noverlap=nper // 2)
    omega, s = 2.0 * math.pi * f, pxx / (2.0 * math.pi)  # [m^2/Hz] -> [m^2 s/rad]
    high = f > _FLOOR_FREQ
    if np.count_nonzero(high) < 4:  # Nyquist at or below 2 Hz: use the top quarter
        high = f >= f[-1] * 0.75
    return omega, s, float(np.median(s[high]))


def estimate_spectrum(
    x: ArrayLike, dt: float, noise_std: float | None = None, segment: float = 32.0
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """One-sided spectrum of a measured motion, with the white-noise floor removed.

    Parameters
    ----------
    x : array_like, shape (N,)
        Measured series [m], finite, N >= 8.
    dt : float
        Sample period [s], > 0.
    noise_std : float or None
        Standard deviation of the white measurement noise [m]. Its one-sided PSD is
        ``2 noise_std^2 dt`` per Hz (variance spread evenly over ``[0, 1/(2 dt)]``),
        i.e. ``2 noise_std^2 dt / (2 pi)`` per rad/s, which is subtracted. None: the
        floor is estimated as the median PSD above 2 Hz (the top quarter of the band
        if the Nyquist frequency is lower); the median of a chi-square average is
        below its mean, by about 5 % with 3 segments, so a few % of the floor remain.
    segment : float
        Welch segment length [s] (capped at the series). The default 32 s gives
        5 half-overlapping Hann segments in 100 s and a resolution of 0.2 rad/s:
        a compromise between resolving a JONSWAP peak and the variance of the estimate.

    Returns
    -------
    omega : numpy.ndarray
        Frequencies [rad/s], from 0 to the Nyquist frequency ``pi / dt``.
    s : numpy.ndarray
        Density [m^2 s/rad], clipped at 0 (``scipy.signal.welch``, Hann, 50 % overlap,
        segment means removed, divided by 2 pi).
    """
    omega, s, floor = _welch(x, dt, segment)
    if noise_std is not None:
        floor = 2.0 * require_nonnegative("noise_std", noise_std) ** 2 * dt / (2.0 * math.pi)
    return omega, np.clip(s - floor, 0.0, None)


@dataclass(frozen=True, eq=False)
class ModalPredictor:
    """The steady-state Kalman filter and forecaster of a :class:`ModeSet` at period ``dt``.

    Build it with :meth:`from_modes` or :meth:`from_series`. Filter form per sample:
    ``x- = phi x``, ``x = x- + gain (y - c x-)``, ``gain = P- c^T / (c P- c^T + r)``.

    Attributes
    ----------
    modes : ModeSet
    dt : float
        MRU sample period [s].
    r : float
        Measurement-noise variance [m^2] (with a floor of 1e-12 Var(z), see
        :meth:`from_modes`).
    phi, qd : numpy.ndarray, shape (2n, 2n)
        Exact transition ``expm(A dt)`` and process-noise covariance over ``dt``
        (Van Loan) [SI units of the state, m and m/s].
    c : numpy.ndarray, shape (2n,)
        Measurement row, ``c_pos`` of :meth:`ModeSet.state_space`.
    gain : numpy.ndarray, shape (2n,)
        Steady-state Kalman gain [1, 1/s].
    p_post : numpy.ndarray, shape (2n, 2n)
        Steady-state a-posteriori error covariance.
    """

    modes: ModeSet
    dt: float
    r: float
    phi: np.ndarray
    qd: np.ndarray
    c: np.ndarray
    gain: np.ndarray
    p_post: np.ndarray

    def __post_init__(self) -> None:
        if not isinstance(self.modes, ModeSet):
            raise HeavecompInputError(f"modes must be a ModeSet, got {type(self.modes).__name__}")
        object.__setattr__(self, "dt", require_positive("dt", self.dt))
        object.__setattr__(self, "r", require_positive("r", self.r))
        n2 = 2 * len(self.modes)
        for name, shape in (("phi", (n2, n2)), ("qd", (n2, n2)), ("c", (n2,)),
                            ("gain", (n2,)), ("p_post", (n2, n2))):  # fmt: skip
            arr = np.array(require_finite_array(name, getattr(self, name)), dtype=np.float64)
            if arr.shape != shape:
                raise HeavecompInputError(f"{name} must have shape {shape}, got {arr.shape}")
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)

    @classmethod
    def from_modes(cls, modes: ModeSet, dt: float, noise_std: float) -> ModalPredictor:
        """Discretise the modes exactly at ``dt`` and solve the discrete Riccati equation.

        Parameters
        ----------
        modes : ModeSet
        dt : float
            MRU sample period [s], > 0.
        noise_std : float
            Measurement noise standard deviation [m], >= 0. ``r = noise_std^2``, but at
            least ``1e-12 Var(z)`` (a relative noise of 1e-6), so that 0 is allowed and
            the Riccati equation stays regular.
        """
        from scipy.linalg import solve_discrete_are

        if not isinstance(modes, ModeSet):
            raise HeavecompInputError(f"modes must be a ModeSet, got {type(modes).__name__}")
        dt = require_positive("dt", dt)
        r = max(require_nonnegative("noise_std", noise_std) ** 2, _R_FLOOR * modes.variance())
        phi, qd = _discretise(modes, dt)
        c = modes.state_space()[2]
        # filter Riccati equation = control DARE of the dual system (phi^T, c^T)
        p_prior = solve_discrete_are(phi.T, c[:, None], qd, np.array([[r]]))
        p_prior = 0.5 * (p_prior + p_prior.T)
        pc = p_prior @ c
        gain = pc / (c @ pc + r)
        ikc = np.eye(c.size) - np.outer(gain, c)
        p_post = ikc @ p_prior @ ikc.T + r * np.outer(gain, gain)  # Joseph form
        return cls(modes, dt, r, phi, qd, c, gain, 0.5 * (p_post + p_post.T))

    @classmethod
    def from_series(
        cls, x: ArrayLike, dt: float, noise_std: float | None = None, n_modes: int = 10
    ) -> ModalPredictor:
        """Fit the modes to measured data and build the predictor.

        Parameters
        ----------
        x : array_like, shape (N,)
            Measured motion (e.g. 100 s of MRU data) [m], finite.
        dt : float
            Sample period [s], > 0.
        noise_std : float or None
            Measurement noise standard deviation [m]; None: estimated from the PSD floor
            (see :func:`estimate_spectrum`; a one-sided floor ``F`` per rad/s means
            ``noise_std^2 = pi F / dt``).
        n_modes : int
            Number of modes to fit, >= 1.
        """
        omega, s, floor = _welch(x, dt, 32.0)
        if noise_std is None:
            noise_std = math.sqrt(math.pi * floor / dt)
        noise_std = require_nonnegative("noise_std", noise_std)
        s = np.clip(s - 2.0 * noise_std**2 * dt / (2.0 * math.pi), 0.0, None)
        if not s.max() > 0.0:
            raise HeavecompInputError("x has no energy above its noise floor")
        return cls.from_modes(fit_modes(omega, s, n_modes), dt, noise_std)

    def preview_rows(self, horizon: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Rows mapping the filtered state to the forecast ``horizon`` ahead.

        Parameters
        ----------
        horizon : float
            Forecast horizon ``tau`` [s], >= 0 (0 gives the filtered estimate).

        Returns
        -------
        row_pos, row_vel : numpy.ndarray, shape (2n,)
            ``z_hat(t + tau) = row_pos @ x_hat(t)`` [m] and
            ``dz/dt_hat(t + tau) = row_vel @ x_hat(t)`` [m/s]:
            ``c_pos @ expm(A tau)`` and ``c_vel @ expm(A tau)``.
        """
        phi = _discretise(self.modes, require_nonnegative("horizon", horizon))[0]
        _, _, c_pos, c_vel = self.modes.state_space()
        return c_pos @ phi, c_vel @ phi

    def prediction_error_variance(self, horizon: float) -> float:
        """Model steady-state variance of ``z(t + tau) - z_hat(t + tau)`` [m^2].

        ``row_pos P_post row_pos^T + c Q(tau) c^T``: the filtering error propagated
        ``tau`` ahead plus the process noise over ``tau`` (exact, Van Loan).
        """
        phi, q_tau = _discretise(self.modes, require_nonnegative("horizon", horizon))
        row = self.c @ phi
        return float(row @ self.p_post @ row + self.c @ q_tau @ self.c)

    def filter(self, y: ArrayLike, x0: ArrayLike | None = None) -> NDArray[np.float64]:
        """Filtered states ``x_hat(t_k)`` for the measurements ``y_k`` [m].

        Parameters
        ----------
        y : array_like, shape (N,)
            Measurements [m]; NaN or infinite samples are skipped (prediction only).
        x0 : array_like, shape (2n,), optional
            A-posteriori state one sample before ``y[0]`` (default 0, the mean).

        Returns
        -------
        numpy.ndarray, shape (N, 2n)
            Row ``k`` is the state after the update with ``y[k]`` ([m, m/s] per mode).
        """
        arr = np.ascontiguousarray(y, dtype=np.float64)
        if arr.ndim != 1:
            raise HeavecompInputError(f"y must be 1-D, got shape {arr.shape}")
        x = _state(x0, self.c.size)
        out = np.empty((arr.size, x.size))
        _filter_kernel()(self.phi, self.gain, self.c, arr, x, out)
        return out


def _state(x0: ArrayLike | None, n2: int) -> NDArray[np.float64]:
    """A finite float64 state vector of length ``n2`` (zeros if ``x0`` is None)."""
    if x0 is None:
        return np.zeros(n2)
    x = np.array(require_finite_array("x0", x0), dtype=np.float64)
    if x.shape != (n2,):
        raise HeavecompInputError(f"x0 must have shape ({n2},), got {x.shape}")
    return x


class KalmanHeavePredictor:
    """Stateful steady-state Kalman heave predictor, one MRU sample at a time.

    Parameters
    ----------
    predictor : ModalPredictor

    Attributes
    ----------
    predictor : ModalPredictor
    skipped : int
        Number of NaN/inf samples not used (the state was only propagated).
    """

    __slots__ = ("predictor", "skipped", "_x", "_rows")

    def __init__(self, predictor: ModalPredictor) -> None:
        if not isinstance(predictor, ModalPredictor):
            raise HeavecompInputError(
                f"predictor must be a ModalPredictor, got {type(predictor).__name__}"
            )
        self.predictor = predictor
        self._rows: dict[float, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
        self.reset()

    def reset(self, x0: ArrayLike | None = None) -> None:
        """Set the state to ``x0`` (default 0) and the skipped count to 0."""
        self._x = _state(x0, self.predictor.c.size)
        self.skipped = 0

    def step(self, y: float) -> None:
        """Absorb one MRU sample ``y`` [m]; a NaN or infinite sample only propagates."""
        try:
            value = float(y)
        except (TypeError, ValueError):
            raise HeavecompInputError(f"y must be a number, got {y!r}") from None
        p = self.predictor
        x = p.phi @ self._x
        if math.isfinite(value):
            x += p.gain * (value - p.c @ x)
        else:
            self.skipped += 1
        self._x = x

    def predict(self, horizon: float) -> tuple[float, float]:
        """Forecast ``(z, dz/dt)`` at ``t + horizon`` [m, m/s] from the current state.

        ``horizon`` [s] >= 0; the preview rows are computed once per distinct horizon.
        """
        h = require_finite("horizon", horizon)
        rows = self._rows.get(h)
        if rows is None:
            rows = self.predictor.preview_rows(h)
            if len(self._rows) >= _ROW_CACHE:
                self._rows.clear()
            self._rows[h] = rows
        return float(rows[0] @ self._x), float(rows[1] @ self._x)

    @property
    def state(self) -> NDArray[np.float64]:
        """Copy of the filtered state ``[x_1, v_1, ...]`` [m, m/s]."""
        return self._x.copy()
