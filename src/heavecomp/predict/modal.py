"""Heave prediction by a sum of stochastic oscillators and a steady-state Kalman filter.

The crane-tip vertical motion ``z(t)`` is modelled as the sum of ``n`` independent
white-noise-driven damped oscillators (the Wiener-Kolmogorov predictor in Kalman form,
after Neupert et al. 2008 and Kuechler et al. 2011). Mode ``i`` has the state
``(x_i, v_i)``::

    dx_i = v_i dt,   dv_i = (-w_i^2 x_i - 2 zeta_i w_i v_i) dt + sqrt(q_i) dW_i,

``z = sum x_i``, ``dz/dt = sum v_i``; the MRU gives ``y_k = z(t_k) + e_k``,
``e_k ~ N(0, r)``. The modes are fitted to the spectrum of ``z``
(:func:`estimate_spectrum`, :func:`fit_modes`), the filter runs on every MRU sample
(:class:`ModalPredictor`, :class:`KalmanHeavePredictor`) and the forecast ``tau``
ahead propagates the filtered state with ``expm(A tau)``. scipy and numba are
imported inside the functions that need them, so ``import heavecomp.predict`` stays light.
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

__all__ = ["ModeSet", "fit_modes", "estimate_spectrum", "ModalPredictor", "KalmanHeavePredictor",
           "ModelFitError"]


class ModelFitError(HeavecompInputError):
    """The data support no modal model (e.g. no motion above the MRU noise floor).

    Raised by :meth:`ModalPredictor.from_series`; a controller catches it at
    engagement and falls back to a simpler reference
    (:meth:`heavecomp.control.ahc.AHCController.engage`), other callers see the one-line
    input error it derives from.
    """

_BAND_LEVEL = 0.01  # the default band is where s >= 1 % of its peak
_OVERLAP = 1.5  # default half-power bandwidth of a mode, in cell widths
_ZETA_MAX = 0.7  # cap on zeta: wider modes would only add low-frequency energy
_R_FLOOR = 1e-12  # r >= _R_FLOOR * Var(z): keeps the Riccati equation regular at noise_std = 0
_FLOOR_FREQ = 2.0  # [Hz] the white-noise floor is the median PSD above this frequency
_SEGMENT = 32.0  # [s] default Welch segment of estimate_spectrum
_TRAIN_SEGMENT = 100.0  # [s] Welch segment of from_series (capped at the record)
_TRAIN_OVERLAP = 0.5  # overlap of from_series: narrow modes predict better
_ROW_CACHE = 64  # distinct horizons whose preview rows a KalmanHeavePredictor keeps


def _array(name: str, values: ArrayLike) -> NDArray[np.float64]:
    """A finite, 1-D, non-empty, read-only float64 copy of ``values``."""
    arr = np.array(require_finite_array(name, values), dtype=np.float64)
    if arr.ndim != 1 or arr.size < 1:
        raise HeavecompInputError(f"{name} must be 1-D and non-empty, got shape {arr.shape}")
    arr.flags.writeable = False
    return arr


@dataclass(frozen=True, eq=False)
class ModeSet:
    """Independent white-noise-driven damped oscillators (read-only arrays).

    Parameters
    ----------
    omega : numpy.ndarray, shape (n,)
        Undamped natural frequencies ``w_i`` [rad/s], > 0.
    zeta : numpy.ndarray, shape (n,)
        Damping ratios ``zeta_i`` [-], > 0.
    q : numpy.ndarray, shape (n,)
        Intensities of the white acceleration noise [m^2 s^-3], >= 0 and not all 0
        (``E[(sqrt(q_i) dW)^2] = q_i dt``).
    misfit : float
        Relative L2 misfit of the fit that produced the set [-]; NaN if not fitted.

    Notes
    -----
    From the noise to ``x_i`` the transfer function is
    ``H(jw) = 1 / (w_i^2 - w^2 + 2j zeta_i w_i w)``. White noise of intensity ``q``
    (autocovariance ``q delta(t) = int q / (2 pi) e^{jwt} dw``) has the two-sided
    density ``q / (2 pi)`` per rad/s, so ``x_i`` has ``q |H|^2 / (2 pi)`` two-sided and,
    folding ``w < 0`` onto ``w > 0``, the one-sided density per rad/s
    ``S_i = q / (pi ((w_i^2 - w^2)^2 + (2 zeta_i w_i w)^2))``. By residues
    ``int_-inf^inf |H|^2 dw = pi / (2 zeta_i w_i^3)``, so
    ``int_0^inf S_i dw = q / (2 pi) * pi / (2 zeta_i w_i^3) = q / (4 zeta_i w_i^3)``,
    the variance of ``x_i`` (also the stationary Lyapunov solution).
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

    def _unit_density(self, w: NDArray[np.float64]) -> NDArray[np.float64]:
        """Density of each mode with ``q = 1``, shape (len(w), n)."""
        w0, z = self.omega, self.zeta
        den = (w0**2 - w[:, None] ** 2) ** 2 + (2.0 * z * w0 * w[:, None]) ** 2
        return 1.0 / (math.pi * den)

    def density(self, omega: ArrayLike) -> NDArray[np.float64]:
        """Model one-sided density of ``z`` [m^2 s/rad] at ``omega`` [rad/s] (any shape)."""
        w = require_finite_array("omega", omega)
        return (self._unit_density(w.ravel()) @ self.q).reshape(w.shape)

    def variance(self) -> float:
        """Model variance of ``z``, ``sum_i q_i / (4 zeta_i w_i^3)`` [m^2]."""
        return float(np.sum(self.q / (4.0 * self.zeta * self.omega**3)))

    def state_space(
        self,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Continuous model ``dX = A X dt + dB``, ``E[dB dB^T] = Gq dt``.

        Returns
        -------
        A, Gq : numpy.ndarray, shape (2n, 2n)
            Block diagonal ``[[0, 1], [-w_i^2, -2 zeta_i w_i]]`` for the state
            ``[x_1, v_1, x_2, ...]`` [m, m/s]; ``q_i`` at ``(2i+1, 2i+1)`` [m^2 s^-3], else 0.
        c_pos, c_vel : numpy.ndarray, shape (2n,)
            ``z = c_pos @ X`` (``[1, 0, 1, 0, ...]``), ``dz/dt = c_vel @ X`` (``[0, 1, ...]``).
        """
        n, i = len(self), np.arange(len(self))
        a, gq = np.zeros((2 * n, 2 * n)), np.zeros((2 * n, 2 * n))
        a[2 * i, 2 * i + 1] = 1.0
        a[2 * i + 1, 2 * i] = -(self.omega**2)
        a[2 * i + 1, 2 * i + 1] = -2.0 * self.zeta * self.omega
        gq[2 * i + 1, 2 * i + 1] = self.q
        return a, gq, np.tile([1.0, 0.0], n), np.tile([0.0, 1.0], n)


def _discretise(modes: ModeSet, h: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact ``phi = expm(A h)`` and ``Qd = int_0^h expm(A s) Gq expm(A s)^T ds``.

    Van Loan (1978): ``expm([[-A, Gq], [0, A^T]] h) = [[., F12], [0, F22]]`` gives
    ``phi = F22^T``, ``Qd = phi F12``; done per 2 x 2 block, since the modes are independent.
    """
    from scipy.linalg import expm

    a, gq, _, _ = modes.state_space()
    phi, qd = np.zeros_like(a), np.zeros_like(a)
    for b in range(0, a.shape[0], 2):
        blk = slice(b, b + 2)
        m = np.zeros((4, 4))
        m[:2, :2], m[:2, 2:], m[2:, 2:] = -a[blk, blk], gq[blk, blk], a[blk, blk].T
        f = expm(m * h)
        phi[blk, blk] = f[2:, 2:].T
        qd[blk, blk] = phi[blk, blk] @ f[:2, 2:]
    return phi, 0.5 * (qd + qd.T)


def _filter_kernel() -> Callable[..., None]:
    """:func:`_filter_loop`, compiled, imported with numba on first use."""
    if not _compiled:
        import numba

        from heavecomp.predict._kernels import kalman_step

        @numba.njit(cache=True)
        def _filter_loop(phi, gain, c, y, x0, out):  # pragma: no cover - compiled
            """Steady-state Kalman filter into ``out``; non-finite ``y[k]`` only predicted."""
            x, xp = x0.copy(), np.empty(x0.shape[0])
            for k in range(y.shape[0]):
                kalman_step(phi, gain, c, x, xp, y[k])
                out[k] = x

        _compiled.append(_filter_loop)
        _compiled.append(kalman_step)
    return _compiled[0]


def _step_kernel() -> Callable[..., None]:
    """:func:`heavecomp.predict._kernels.kalman_step` (numba imported on first use)."""
    _filter_kernel()
    return _compiled[1]


_compiled: list[Callable[..., None]] = []


def fit_modes(
    omega: ArrayLike,
    s: ArrayLike,
    n_modes: int = 10,
    band: tuple[float, float] | None = None,
    *,
    overlap: float = _OVERLAP,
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
        Band ``(lo, hi)`` [rad/s] the modes are placed in; default: from the first to
        the last grid point where ``s >= 1 %`` of its peak.
    overlap : float
        Half-power bandwidth of a mode in widths of its cell [-], > 0 (keyword only).
        The default 1.5 gives a smooth sum (a faithful spectrum);
        :meth:`ModalPredictor.from_series` uses 0.5, narrower modes that predict better.

    Returns
    -------
    ModeSet
        Modes fitted with intensity 0 are dropped (it may hold fewer than ``n_modes``);
        ``misfit = ||S_model - s||_2 / ||s||_2`` on the grid.

    Notes
    -----
    The band is cut into ``n_modes`` cells of equal energy (equal shares of the integral
    of ``s``); evenly spaced frequencies leave a JONSWAP peak (gamma 3.3) with two or
    three modes and a misfit of about 40 % for ten modes, against 8 % here. Mode ``i``
    sits at the centre of its cell, width ``d_i`` (at least the grid step), with
    ``zeta_i = overlap d_i / (2 w_i)`` (at most 0.7): its half-power band ``2 zeta_i w_i``
    is ``overlap`` cells wide. The intensities solve ``min ||B q - s||_2``, ``q >= 0``
    (:func:`scipy.optimize.nnls`, columns scaled to unit norm), linear in ``s``, so the
    energetic band dominates (a relative weighting lets the empty tails dominate and
    predicted much worse).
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
    overlap = require_positive("overlap", overlap)
    if band is None:
        idx = np.flatnonzero(sv >= _BAND_LEVEL * sv.max())
        lo, hi = float(w[idx[0]]), float(w[idx[-1]])
    else:
        lo, hi = (require_positive(f"band[{i}]", v) for i, v in enumerate(band))
        if hi <= lo:
            raise HeavecompInputError(f"band must be (lo, hi) with hi > lo, got {band!r}")
    step = float(np.median(np.diff(w)))
    lo = max(lo, step)
    hi = max(hi, lo + step)
    grid = np.unique(np.concatenate([[lo, hi], w[(w > lo) & (w < hi)]]))
    g = np.interp(grid, w, sv) + 1e-12 * sv.max()  # the tiny floor keeps cum increasing
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (g[1:] + g[:-1]) * np.diff(grid))])
    edges = np.interp(np.linspace(0.0, 1.0, n + 1), cum / cum[-1], grid)
    centre = 0.5 * (edges[1:] + edges[:-1])
    zeta = np.minimum(overlap * np.maximum(np.diff(edges), step) / (2.0 * centre), _ZETA_MAX)
    basis = ModeSet(centre, zeta, np.ones(n))._unit_density(w)
    norm = np.linalg.norm(basis, axis=0)
    q = nnls(basis / norm, sv)[0] / norm
    if not np.any(q > 0.0):  # pragma: no cover - s has a positive peak inside the band
        raise HeavecompInputError("fit_modes found no mode with positive intensity")
    misfit = float(np.linalg.norm(basis @ q - sv) / np.linalg.norm(sv))
    keep = q > 0.0
    return ModeSet(centre[keep], zeta[keep], q[keep], misfit)


def _welch(
    x: ArrayLike, dt: float, segment: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], float, float]:
    """Welch PSD per rad/s (one-sided), its white-noise floor [m^2 s/rad] and dof ``nu``.

    The floor is the median PSD above 2 Hz over the median of ``chi2(nu) / nu``, the
    law of a Welch average of ``K`` half-overlapping Hann segments,
    ``nu = 2 K / (1 + 2 rho^2 (K - 1) / K)`` with the Hann overlap correlation
    ``rho = 1/6`` (Percival & Walden 1993, eq. 292b); the median of one periodogram
    (``nu = 2``) is only ``ln 2`` of its mean.
    """
    from scipy.signal import welch
    from scipy.stats import chi2

    arr = require_finite_array("x", x)
    dt, segment = require_positive("dt", dt), require_positive("segment", segment)
    if arr.ndim != 1 or arr.size < 8:
        raise HeavecompInputError(f"x must be 1-D with >= 8 samples, got shape {arr.shape}")
    nper = int(min(arr.size, max(8, round(segment / dt))))
    f, pxx = welch(arr, fs=1.0 / dt, window="hann", nperseg=nper, noverlap=nper // 2)
    k = 1 + (arr.size - nper) // (nper - nper // 2)
    nu = 2.0 * k / (1.0 + (k - 1) / (18.0 * k))
    high = f > _FLOOR_FREQ
    if np.count_nonzero(high) < 4:  # Nyquist at or below 2 Hz: use the top quarter
        high = f >= 0.75 * f[-1]
    s = pxx / (2.0 * math.pi)  # [m^2/Hz] -> [m^2 s/rad]
    return 2.0 * math.pi * f, s, float(np.median(s[high]) / (chi2.median(nu) / nu)), nu


def _remove_floor(
    omega: NDArray[np.float64], s: NDArray[np.float64], floor: float, nu: float
) -> NDArray[np.float64]:
    """``max(s - floor, 0)``, zero above the last frequency where the signal stands out.

    Without the cut, the positive half of the noise scatter leaves about ``0.37 floor``
    per bin of one periodogram up to the Nyquist frequency: as much energy as a small
    sea has. The test is ``s`` averaged over 1 rad/s (``m`` bins) against ``T floor``, with
    ``T`` the 1e-6 quantile of pure noise there (chi-square, ``nu m / 2`` dof, neighbours
    counted as half-correlated), at least 2: no false cut-off in ~1e4 bins.
    """
    from scipy.stats import chi2

    out = np.clip(s - floor, 0.0, None)
    width = max(1, math.ceil(1.0 / (omega[1] - omega[0])))
    dof = 0.5 * nu * width
    level = max(2.0, chi2.isf(1e-6, dof) / dof) * floor
    above = np.flatnonzero(np.convolve(s, np.ones(width) / width, "same") >= level)
    out[(above[-1] + 1 if above.size else 0) :] = 0.0
    return out


def estimate_spectrum(
    x: ArrayLike, dt: float, noise_std: float | None = None, segment: float = _SEGMENT
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """One-sided spectrum of a measured motion with the white-noise floor removed.

    Parameters
    ----------
    x : array_like, shape (N,)
        Measured series [m], finite, N >= 8.
    dt : float
        Sample period [s], > 0.
    noise_std : float or None
        Measurement-noise standard deviation [m]. Its one-sided PSD is
        ``2 noise_std^2 dt`` per Hz (the variance spread over ``[0, 1 / (2 dt)]``), i.e.
        ``2 noise_std^2 dt / (2 pi)`` per rad/s, which is subtracted. None: the floor is
        the median PSD above 2 Hz (the top quarter of the band if the Nyquist frequency
        is lower), corrected for the bias of the median of a chi-square average.
    segment : float
        Welch segment [s], capped at the record; 32 s gives 5 half-overlapping Hann
        segments in 100 s and a resolution of 0.2 rad/s.

    Returns
    -------
    omega, s : numpy.ndarray
        Frequencies [rad/s] from 0 to ``pi / dt``; ``scipy.signal.welch`` (Hann, 50 %
        overlap, segment means removed) / (2 pi) [m^2 s/rad] minus the floor, clipped at 0,
        and 0 above the last frequency where the PSD averaged over 1 rad/s clearly
        exceeds the floor (2 times, and its 1e-6 noise quantile).
    """
    omega, s, floor, nu = _welch(x, dt, segment)
    if noise_std is not None:
        floor = 2.0 * require_nonnegative("noise_std", noise_std) ** 2 * dt / (2.0 * math.pi)
    return omega, _remove_floor(omega, s, floor, nu)


@dataclass(frozen=True, eq=False)
class ModalPredictor:
    """Steady-state Kalman filter and forecaster of a :class:`ModeSet` at period ``dt``.

    Built by :meth:`from_modes` or :meth:`from_series`. Per sample:
    ``x- = phi x``, ``x = x- + gain (y - c x-)``, ``gain = P- c^T / (c P- c^T + r)``.

    Attributes
    ----------
    modes : ModeSet
    dt, r : float
        MRU sample period [s] and measurement-noise variance [m^2].
    phi, qd : numpy.ndarray, shape (2n, 2n)
        Exact transition ``expm(A dt)`` and process-noise covariance over ``dt`` (Van Loan).
    c, gain : numpy.ndarray, shape (2n,)
        Measurement row (``c_pos``) and steady-state Kalman gain [-, 1/s per mode].
    p_post : numpy.ndarray, shape (2n, 2n)
        Steady-state a-posteriori error covariance [m^2, m^2/s, m^2/s^2].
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
        for name in ("phi", "qd", "c", "gain", "p_post"):
            arr = np.array(require_finite_array(name, getattr(self, name)), dtype=np.float64)
            shape = (n2,) if name in ("c", "gain") else (n2, n2)
            if arr.shape != shape:
                raise HeavecompInputError(f"{name} must have shape {shape}, got {arr.shape}")
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)

    @classmethod
    def from_modes(cls, modes: ModeSet, dt: float, noise_std: float) -> ModalPredictor:
        """Discretise ``modes`` exactly at ``dt`` and solve the discrete Riccati equation.

        ``noise_std`` [m] >= 0 gives ``r = noise_std^2``, but at least ``1e-12 Var(z)``
        (a relative noise of 1e-6), so that 0 is allowed and the Riccati equation regular.
        """
        from scipy.linalg import solve_discrete_are

        if not isinstance(modes, ModeSet):
            raise HeavecompInputError(f"modes must be a ModeSet, got {type(modes).__name__}")
        dt = require_positive("dt", dt)
        r = max(require_nonnegative("noise_std", noise_std) ** 2, _R_FLOOR * modes.variance())
        phi, qd = _discretise(modes, dt)
        c = modes.state_space()[2]
        # the filter Riccati equation is the control DARE of the dual pair (phi^T, c^T)
        p_prior = solve_discrete_are(phi.T, c[:, None], qd, np.array([[r]]))
        pc = 0.5 * (p_prior + p_prior.T) @ c
        gain = pc / (c @ pc + r)
        ikc = np.eye(c.size) - np.outer(gain, c)
        p_post = ikc @ p_prior @ ikc.T + r * np.outer(gain, gain)  # Joseph form
        return cls(modes, dt, r, phi, qd, c, gain, 0.5 * (p_post + p_post.T))

    @classmethod
    def from_series(
        cls, x: ArrayLike, dt: float, noise_std: float | None = None, n_modes: int = 10
    ) -> ModalPredictor:
        """Fit the modes to measured data (e.g. 100 s of MRU samples) and build the predictor.

        Parameters
        ----------
        x : array_like, shape (N,)
            Measured motion [m], finite.
        dt : float
            Sample period [s], > 0.
        noise_std : float or None
            Measurement-noise standard deviation [m]; None: from the PSD floor ``F`` per
            rad/s of :func:`estimate_spectrum`, ``noise_std^2 = pi F / dt``.
        n_modes : int
            Number of modes, >= 1.

        Notes
        -----
        :func:`estimate_spectrum` then :func:`fit_modes`, with two choices made for the
        forecast rather than spectral fidelity: the Welch segment is the record up to
        100 s (resolution 0.063 rad/s) and ``overlap = 0.5``. On simulated crane-tip
        motion (AHC-Bench sea states, 100 s training, 500 s test) they add about 4 points
        of 0.5 s accuracy to (32 s, 1.5): a broad mode assumes a short memory
        ``1 / (zeta w)`` and much white acceleration, and extrapolates worse.

        Raises
        ------
        ModelFitError
            Fewer than 8 samples, no energy left above the noise floor (e.g. a
            crane tip that the vessel barely moves in short waves: then the motion is
            all MRU noise), or a fitted model whose Riccati equation has no solution or
            whose steady-state filter is unstable (a motion of nanometres and no noise).
        """
        arr = require_finite_array("x", x)
        dt = require_positive("dt", dt)
        if arr.ndim != 1 or arr.size < 8:
            raise ModelFitError(f"x must be 1-D with >= 8 samples, got shape {arr.shape}")
        omega, s, floor, nu = _welch(arr, dt, min(_TRAIN_SEGMENT, arr.size * dt))
        if noise_std is not None:
            floor = 2.0 * require_nonnegative("noise_std", noise_std) ** 2 * dt / (2.0 * math.pi)
        s = _remove_floor(omega, s, floor, nu)
        if not s.max() > 0.0:
            raise ModelFitError("the motion has no energy above its noise floor (all MRU noise)")
        modes = fit_modes(omega, s, n_modes, overlap=_TRAIN_OVERLAP)
        try:
            pred = cls.from_modes(modes, dt, math.sqrt(math.pi * floor / dt))
        except (ValueError, np.linalg.LinAlgError):  # scipy's DARE: ill-conditioned
            raise ModelFitError("the fitted model's Riccati equation is too ill-conditioned"
                                ) from None
        # the steady-state filter x+ = (I - K c) phi x + K y must be stable: a motion of
        # 1e-9 m without noise gives a DARE "solution" whose filter grows (rho 2)
        closed = (np.eye(pred.c.size) - np.outer(pred.gain, pred.c)) @ pred.phi
        rho = float(np.max(np.abs(np.linalg.eigvals(closed))))
        if not rho < 1.0:
            raise ModelFitError(
                f"the fitted model's Kalman filter is unstable (spectral radius {rho:.3g})")
        return pred

    def preview_rows(self, horizon: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Rows ``(c_pos, c_vel) @ expm(A tau)`` for the forecast ``tau = horizon`` [s] >= 0 ahead.

        ``z_hat(t + tau) = row_pos @ x_hat(t)`` [m], ``dz/dt_hat(t + tau) = row_vel @ x_hat(t)``
        [m/s]; ``horizon = 0`` gives the filtered estimate.
        """
        phi = _discretise(self.modes, require_nonnegative("horizon", horizon))[0]
        _, _, c_pos, c_vel = self.modes.state_space()
        return c_pos @ phi, c_vel @ phi

    def prediction_error_variance(self, horizon: float) -> float:
        """Model steady-state variance of ``z(t + tau) - z_hat(t + tau)`` [m^2].

        ``row_pos P_post row_pos^T + c Q(tau) c^T``: the filtering error propagated
        ``tau = horizon`` [s] ahead plus the process noise over ``tau`` (exact).
        """
        phi, q_tau = _discretise(self.modes, require_nonnegative("horizon", horizon))
        row = self.c @ phi
        return float(row @ self.p_post @ row + self.c @ q_tau @ self.c)

    def filter(self, y: ArrayLike, x0: ArrayLike | None = None) -> NDArray[np.float64]:
        """Filtered states for the measurements ``y`` [m], shape (len(y), 2n) [m, m/s].

        Row ``k`` is the state after the update with ``y[k]``; NaN or infinite samples
        are only predicted (no update). ``x0`` is the state one sample before ``y[0]``
        (default 0, the mean).
        """
        arr = np.ascontiguousarray(y, dtype=np.float64)
        if arr.ndim != 1:
            raise HeavecompInputError(f"y must be 1-D, got shape {arr.shape}")
        out = np.empty((arr.size, self.c.size))
        _filter_kernel()(self.phi, self.gain, self.c, arr, _state(x0, self.c.size), out)
        return out


def _state(x0: ArrayLike | None, n2: int) -> NDArray[np.float64]:
    """A finite float64 state of length ``n2`` (zeros if ``x0`` is None)."""
    if x0 is None:
        return np.zeros(n2)
    x = np.array(require_finite_array("x0", x0), dtype=np.float64)
    if x.shape != (n2,):
        raise HeavecompInputError(f"x0 must have shape ({n2},), got {x.shape}")
    return x


class KalmanHeavePredictor:
    """Stateful steady-state Kalman heave predictor, one MRU sample at a time.

    ``predictor`` (a :class:`ModalPredictor`) is kept as an attribute; ``skipped``
    counts the NaN/inf samples not used since the last :meth:`reset` (state only propagated).
    """

    __slots__ = ("predictor", "skipped", "_x", "_rows", "_scratch")

    def __init__(self, predictor: ModalPredictor) -> None:
        if not isinstance(predictor, ModalPredictor):
            raise HeavecompInputError(
                f"predictor must be a ModalPredictor, got {type(predictor).__name__}"
            )
        self.predictor = predictor
        self._rows: dict[float, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
        self.reset()

    def reset(self, x0: ArrayLike | None = None) -> None:
        """Set the state to ``x0`` (default 0) [m, m/s] and ``skipped`` to 0."""
        self._x = _state(x0, self.predictor.c.size)
        self._scratch = np.empty_like(self._x)
        self.skipped = 0

    def step(self, y: float) -> None:
        """Absorb one MRU sample ``y`` [m]; a NaN or infinite sample is only predicted."""
        try:
            value = float(y)
        except (TypeError, ValueError):
            raise HeavecompInputError(f"y must be a number, got {y!r}") from None
        p = self.predictor
        if not math.isfinite(value):
            self.skipped += 1
        _step_kernel()(p.phi, p.gain, p.c, self._x, self._scratch, value)

    def predict(self, horizon: float) -> tuple[float, float]:
        """Forecast ``(z, dz/dt)`` [m, m/s] at ``t + horizon``, ``horizon`` [s] >= 0.

        The preview rows are computed once per distinct horizon and cached.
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
        """Copy of the filtered state ``[x_1, v_1, x_2, v_2, ...]`` [m, m/s]."""
        return self._x.copy()
