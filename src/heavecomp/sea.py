"""Irregular sea states: wave spectra, random wave components and fast synthesis.

Conventions: one-sided spectral densities per unit angular frequency [m^2 s/rad],
angular frequencies [rad/s], and ``eta(t) = sum_i a_i cos(omega_i t + phi_i)
= Re(sum_i c_i exp(1j omega_i t))`` with complex amplitudes ``c_i = a_i exp(1j phi_i)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from heavecomp._validation import (
    HeavecompInputError,
    require_choice,
    require_finite,
    require_finite_array,
    require_positive,
    require_range,
)
from heavecomp.caches import CACHES

__all__ = [
    "SPECTRA",
    "SeaState",
    "spreading_weights",
    "densities",
    "SpectralStats",
    "WaveComponents",
    "elevation",
    "jonswap",
    "pierson_moskowitz",
    "spectral_moment",
    "spectral_stats",
    "synthesize",
    "wave_components",
    "steepness_limit",
    "min_tp",
    "require_steepness",
]

SPECTRA = ("jonswap", "pm")
_X_CUTOFF = 0.1  # x = omega/omega_p; below it exp(-1.25 x^-4) <= exp(-12500) == 0.0 in float64
_NORM_STEP = 1.0 / 2000.0  # step in x of the JONSWAP normalisation grid, x in (0, 40]
_NORM_XMAX = 40.0
_MEMORY_BUDGET = 64 * 2**20  # [bytes] intermediates per group of blocks in synthesize


#: DNV-RP-C205 sec. 3.5.5 (limiting steepness of a sea state): the average steepness
#: S_p = Hs / (g Tp^2 / (2 pi)) (Hs over the deep-water length of a wave of period Tp)
#: stays within 1/15 for Tp <= 8 s and 1/25 for Tp >= 15 s, linear in Tp between.
STEEPNESS_POINTS = ((8.0, 1.0 / 15.0), (15.0, 1.0 / 25.0))  # ([s], [-])
_G = 9.81  # [m/s^2]


def steepness_limit(tp: float) -> float:
    """Largest average steepness Hs / (g Tp^2 / 2 pi) of a sea of peak period ``tp`` [s]
    (DNV-RP-C205 sec. 3.5.5: 1/15 up to 8 s, 1/25 from 15 s, linear between) [-]."""
    (t0, s0), (t1, s1) = STEEPNESS_POINTS
    return float(np.interp(tp, (t0, t1), (s0, s1)))


def min_tp(hs: float) -> float:
    """Shortest peak period [s] a sea of ``hs`` [m] can have (DNV-RP-C205 sec. 3.5.5).

    Hs = S(Tp) g Tp^2 / (2 pi) is solved for Tp: in closed form on each constant part of
    S, by bisection on the linear part (where S(Tp) Tp^2 increases with Tp).
    """
    (t0, s0), (t1, s1) = STEEPNESS_POINTS
    need = 2.0 * math.pi * hs / _G  # = S(Tp) Tp^2
    if need <= s0 * t0 * t0:
        return math.sqrt(need / s0)
    if need >= s1 * t1 * t1:
        return math.sqrt(need / s1)
    lo, hi = t0, t1
    for _ in range(60):  # 2^-60 of 7 s
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if steepness_limit(mid) * mid * mid < need else (lo, mid)
    return 0.5 * (lo + hi)


def require_steepness(hs: float, tp: float, what: str = "--hs/--tp") -> None:
    """One line (exit 2) unless a sea of ``hs`` [m] and ``tp`` [s] can exist: its average
    steepness within DNV-RP-C205 sec. 3.5.5's limit (:func:`steepness_limit`)."""
    steep = 2.0 * math.pi * hs / (_G * tp * tp)
    limit = steepness_limit(tp)
    if steep > limit * (1.0 + 1e-12):
        raise HeavecompInputError(
            f"{what}: Hs {hs:g} m with Tp {tp:g} s is steeper than a sea can be: its"
            f" steepness Hs / (g Tp^2 / 2 pi) = 1/{1 / steep:.3g} exceeds DNV-RP-C205"
            f" sec. 3.5.5's limit 1/{1 / limit:.3g} at Tp {tp:g} s; for Hs {hs:g} m give"
            f" Tp >= {math.ceil(10 * min_tp(hs)) / 10:g} s")


def _require_int(name: str, value: object, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
        raise HeavecompInputError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


def _pm_shape(x: np.ndarray) -> np.ndarray:
    """Unit-variance PM shape in x = omega/omega_p: 5 x^-5 exp(-1.25 x^-4)."""
    out = np.zeros_like(x)
    ok = x > _X_CUTOFF
    out[ok] = 5.0 * x[ok] ** -5 * np.exp(-1.25 * x[ok] ** -4)
    return out


def _peak_factor(x: np.ndarray, gamma: float, sigma_a: float, sigma_b: float) -> np.ndarray:
    """JONSWAP peak enhancement gamma^r(x), sigma_a for x <= 1 and sigma_b above."""
    sigma = np.where(x <= 1.0, sigma_a, sigma_b)
    return gamma ** np.exp(-0.5 * ((x - 1.0) / sigma) ** 2)


@CACHES.memo("jonswap_norm", maxsize=64)
def _jonswap_norm(gamma: float, sigma_a: float, sigma_b: float) -> float:
    """Exact factor A making A * S_PM * gamma^r integrate to hs^2/16.

    S_PM integrates to hs^2/16 in closed form, so only the excess
    ``I = int S_PM,unit(x) (gamma^r - 1) dx`` is integrated numerically and
    ``A = 1 / (1 + I)``. The excess vanishes a few sigma from the peak (no tail
    truncation error); the trapezoid rule on x = k/2000 has x = 1 as a node where
    S_PM' = 0, so the kink in sigma costs nothing and the error is O(h^6).
    """
    if gamma == 1.0:
        return 1.0
    x = np.arange(1, int(round(_NORM_XMAX / _NORM_STEP)) + 1) * _NORM_STEP
    f = _pm_shape(x) * (_peak_factor(x, gamma, sigma_a, sigma_b) - 1.0)
    excess = _NORM_STEP * (float(np.sum(f)) - 0.5 * float(f[-1]))  # f(0) = 0
    return 1.0 / (1.0 + excess)


def pierson_moskowitz(omega: npt.ArrayLike, hs: float, tp: float) -> np.ndarray:
    """Pierson-Moskowitz spectrum (DNV-RP-C205 eq. 3.5.3), the ``gamma = 1`` JONSWAP.

    ``S = 5/16 hs^2 omega_p^4 omega^-5 exp(-5/4 (omega_p/omega)^4)``; it integrates
    exactly to ``hs^2/16`` and peaks exactly at ``omega_p = 2 pi / tp``.

    Parameters
    ----------
    omega : array_like
        Angular frequencies [rad/s]; ``omega <= 0`` gives 0.
    hs, tp : float
        Significant wave height [m] and peak period [s].

    Returns
    -------
    numpy.ndarray
        One-sided spectral density [m^2 s/rad], shaped like ``omega``.
    """
    hs = require_positive("hs", hs)
    wp = 2.0 * math.pi / require_positive("tp", tp)
    return (hs * hs / 16.0 / wp) * _pm_shape(require_finite_array("omega", omega) / wp)


def jonswap(
    omega: npt.ArrayLike,
    hs: float,
    tp: float,
    gamma: float = 3.3,
    sigma_a: float = 0.07,
    sigma_b: float = 0.09,
) -> np.ndarray:
    """JONSWAP spectrum (DNV-RP-C205 eq. 3.5.5), normalised exactly to ``m0 = hs^2/16``.

    ``S = A S_PM(omega) gamma^exp(-0.5 ((omega - omega_p) / (sigma omega_p))^2)`` with
    ``sigma = sigma_a`` for ``omega <= omega_p``, else ``sigma_b``. DNV's
    ``A = 1 - 0.287 ln(gamma)`` is only approximate (0.2 % off in m0 at gamma = 3.3, 2 % at 7);
    here A is computed by integrating the peak enhancement numerically on a fixed fine
    grid ``omega in (0, 40 omega_p]`` (about 10 ms, once per (gamma, sigma_a, sigma_b):
    cache ``"jonswap_norm"`` of :mod:`heavecomp.caches`), so that m0 = hs^2/16 to about
    1e-10. ``gamma = 1`` gives exactly
    :func:`pierson_moskowitz`.

    Parameters
    ----------
    omega : array_like
        Angular frequencies [rad/s]; ``omega <= 0`` gives 0.
    hs, tp : float
        Significant wave height [m] and peak period [s].
    gamma : float
        Peak enhancement factor [-], >= 1.
    sigma_a, sigma_b : float
        Spectral width below / above the peak [-], in (0, 1].

    Returns
    -------
    numpy.ndarray
        One-sided spectral density [m^2 s/rad], shaped like ``omega``.
    """
    gamma = require_range("gamma", gamma, 1.0, math.inf, hi_open=True)
    sigma_a = require_range("sigma_a", sigma_a, 0.0, 1.0, lo_open=True)
    sigma_b = require_range("sigma_b", sigma_b, 0.0, 1.0, lo_open=True)
    s_pm = pierson_moskowitz(omega, hs, tp)
    if gamma == 1.0:
        return s_pm
    x = np.asarray(omega, dtype=float) * (tp / (2.0 * math.pi))
    return _jonswap_norm(gamma, sigma_a, sigma_b) * s_pm * _peak_factor(x, gamma, sigma_a, sigma_b)


@dataclass(frozen=True)
class SeaState:
    """A stationary irregular sea state, long-crested or with cos-2s directional spreading.

    Parameters
    ----------
    hs, tp : float
        Significant wave height [m] and peak period [s], both > 0.
    gamma : float
        JONSWAP peak enhancement factor [-], >= 1 (unused for ``"pm"``).
    sigma_a, sigma_b : float
        JONSWAP width below / above the peak [-], in (0, 1].
    heading : float
        Wave heading relative to the bow [rad]; pi is head seas.
    spectrum : str
        ``"jonswap"`` or ``"pm"`` (Pierson-Moskowitz).
    spreading : float or None
        Exponent s of the cos-2s directional spreading D(theta) ~ cos^(2s)((theta -
        heading) / 2) [-] (:func:`spreading_weights`), > 0; None: long-crested (all
        energy from ``heading``). Typical wind seas s = 5-15, swell s >= 20.
    """

    hs: float
    tp: float
    gamma: float = 3.3
    sigma_a: float = 0.07
    sigma_b: float = 0.09
    heading: float = math.radians(150.0)
    spectrum: str = "jonswap"
    spreading: float | None = None

    def __post_init__(self) -> None:
        checked = {
            "hs": require_positive("hs", self.hs),
            "tp": require_positive("tp", self.tp),
            "gamma": require_range("gamma", self.gamma, 1.0, math.inf, hi_open=True),
            "sigma_a": require_range("sigma_a", self.sigma_a, 0.0, 1.0, lo_open=True),
            "sigma_b": require_range("sigma_b", self.sigma_b, 0.0, 1.0, lo_open=True),
            "heading": require_finite("heading", self.heading),
            "spectrum": require_choice("spectrum", self.spectrum, SPECTRA),
            "spreading": None if self.spreading is None else require_range(
                "spreading", self.spreading, 0.0, 1000.0, lo_open=True),
        }
        for name, value in checked.items():
            object.__setattr__(self, name, value)

    @property
    def omega_p(self) -> float:
        """Peak angular frequency ``2 pi / tp`` [rad/s]."""
        return 2.0 * math.pi / self.tp

    def density(self, omega: npt.ArrayLike) -> np.ndarray:
        """One-sided spectral density S [m^2 s/rad] at angular frequencies ``omega`` [rad/s]."""
        if self.spectrum == "pm":
            return pierson_moskowitz(omega, self.hs, self.tp)
        return jonswap(omega, self.hs, self.tp, self.gamma, self.sigma_a, self.sigma_b)


def densities(seas: list[SeaState], omega: npt.ArrayLike) -> np.ndarray:
    """:meth:`SeaState.density` of every sea of ``seas`` on one grid, shape (len(seas), m).

    The same numbers as calling each sea's ``density``, to rounding (one vectorised
    evaluation per spectral shape: spectrum, gamma, sigma_a, sigma_b), for screening
    many sea states.
    """
    w = require_finite_array("omega", omega)
    out = np.empty((len(seas), w.size))
    groups: dict[tuple, list[int]] = {}
    for i, sea in enumerate(seas):
        shape = (sea.spectrum, sea.gamma, sea.sigma_a, sea.sigma_b)
        groups.setdefault(shape if sea.spectrum == "jonswap" else ("pm",), []).append(i)
    for shape, idx in groups.items():
        wp = np.array([seas[i].omega_p for i in idx])[:, None]
        hs = np.array([seas[i].hs for i in idx])[:, None]
        x = w[None, :] / wp
        s = (hs * hs / 16.0 / wp) * _pm_shape(x)
        if shape[0] == "jonswap" and shape[1] != 1.0:
            gamma, sa, sb = shape[1:]
            s = _jonswap_norm(gamma, sa, sb) * s * _peak_factor(x, gamma, sa, sb)
        out[idx] = s
    return out


N_DIRECTIONS = 72  # spreading quadrature: 5 deg steps over the circle


def spreading_weights(s: float, n: int = N_DIRECTIONS) -> tuple[np.ndarray, np.ndarray]:
    """Directions and weights of the cos-2s spreading function on a uniform grid.

    D(theta) = C(s) cos^(2s)(theta / 2) on |theta| <= pi, with C(s) = Gamma(s + 1) /
    (2 sqrt(pi) Gamma(s + 1/2)) so that D integrates to 1 (Longuet-Higgins et al. 1963;
    DNV-RP-C205 sec. 3.5.8 gives the cos^n form; this is the cos-2s one, Mitsuyasu's).
    The uniform grid of ``n`` directions is spectrally accurate for this smooth periodic
    function, so the weights D(theta_i) dtheta sum to 1 within rounding (tested against
    the closed form C(s)).

    Parameters
    ----------
    s : float
        Spreading exponent [-], > 0.
    n : int
        Number of directions over the circle [-].

    Returns
    -------
    offsets, weights : numpy.ndarray
        Directions relative to the mean heading [rad] and their weights [-] (summing to 1).
    """
    s = require_range("spreading", s, 0.0, 1000.0, lo_open=True)
    theta = -math.pi + (np.arange(n) + 0.5) * (2.0 * math.pi / n)
    log_c = math.lgamma(s + 1.0) - math.lgamma(s + 0.5) - math.log(2.0 * math.sqrt(math.pi))
    w = np.exp(log_c + 2.0 * s * np.log(np.abs(np.cos(0.5 * theta)))) * (2.0 * math.pi / n)
    return theta, w / w.sum()


def spectral_moment(omega: npt.ArrayLike, s: npt.ArrayLike, n: float) -> float:
    """Spectral moment ``m_n = int omega^n S(omega) domega`` by the trapezoid rule.

    Parameters
    ----------
    omega, s : array_like
        Non-decreasing frequency grid [rad/s], >= 0, and one-sided density [m^2 s/rad].
    n : float
        Order of the moment [-]; for ``n < 0`` the point ``omega = 0`` counts as 0.

    Returns
    -------
    float
        ``m_n`` [m^2 (rad/s)^n].
    """
    w, sv = require_finite_array("omega", omega), require_finite_array("s", s)
    if w.ndim != 1 or w.shape != sv.shape or w.size < 2:
        raise HeavecompInputError(
            f"omega and s must be 1-D of equal length >= 2, got shapes {w.shape} and {sv.shape}"
        )
    if np.any(w < 0.0) or np.any(np.diff(w) < 0.0):
        raise HeavecompInputError("omega must be >= 0 and non-decreasing (one-sided spectrum)")
    n = require_finite("n", n)
    pos = w > 0.0
    y = np.zeros_like(w) if n < 0.0 else np.where(pos, 0.0, sv * 0.0**n)
    y[pos] = w[pos] ** n * sv[pos]
    return float(0.5 * np.sum((y[1:] + y[:-1]) * np.diff(w)))


@dataclass(frozen=True)
class SpectralStats:
    """Spectral moments and the wave parameters derived from them.

    Attributes
    ----------
    m0, m1, m2, m4 : float
        Moments ``int omega^n S domega`` [m^2 (rad/s)^n]; m0 is the variance [m^2].
    hs : float
        Spectral significant wave height ``Hm0 = 4 sqrt(m0)`` [m].
    tz : float
        Mean zero-upcrossing period ``Tm02 = 2 pi sqrt(m0 / m2)`` [s].
    tm01 : float
        Mean (centroid) period ``Tm01 = 2 pi m0 / m1`` [s].
    """

    m0: float
    m1: float
    m2: float
    m4: float
    hs: float
    tz: float
    tm01: float


def spectral_stats(omega: npt.ArrayLike, s: npt.ArrayLike) -> SpectralStats:
    """Moments and periods of a spectrum sampled on a grid (trapezoid rule).

    Parameters
    ----------
    omega, s : array_like
        Non-decreasing frequency grid [rad/s], >= 0, and one-sided density [m^2 s/rad].

    Returns
    -------
    SpectralStats
        m4 of an ``omega^-5`` (PM) tail diverges logarithmically: it depends on the grid's end.
    """
    m0, m1, m2, m4 = (spectral_moment(omega, s, k) for k in (0, 1, 2, 4))
    if m0 <= 0.0 or m1 <= 0.0 or m2 <= 0.0:
        raise HeavecompInputError(f"spectrum has no positive energy: m0={m0!r}, m2={m2!r}")
    tz, tm01 = 2.0 * math.pi * math.sqrt(m0 / m2), 2.0 * math.pi * m0 / m1
    return SpectralStats(m0, m1, m2, m4, hs=4.0 * math.sqrt(m0), tz=tz, tm01=tm01)


@dataclass(frozen=True, eq=False)
class WaveComponents:
    """Discrete harmonic wave components, ``eta(t) = sum_i a_i cos(omega_i t + phi_i)``.

    Parameters
    ----------
    omega, amplitude, phase : numpy.ndarray
        1-D, equal length: frequencies [rad/s] > 0, amplitudes [m] >= 0, phases [rad].
        Stored as read-only float copies.
    """

    omega: np.ndarray
    amplitude: np.ndarray
    phase: np.ndarray

    def __post_init__(self) -> None:
        sizes = {}
        for name in ("omega", "amplitude", "phase"):
            arr = np.array(require_finite_array(name, getattr(self, name)), dtype=float)
            if arr.ndim != 1:
                raise HeavecompInputError(f"{name} must be 1-D, got shape {arr.shape}")
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
            sizes[name] = arr.size
        if len(set(sizes.values())) != 1:
            raise HeavecompInputError(f"omega, amplitude and phase differ in length: {sizes}")
        if np.any(self.omega <= 0.0):
            raise HeavecompInputError("omega must be > 0 for every component")
        if np.any(self.amplitude < 0.0):
            raise HeavecompInputError("amplitude must be >= 0 for every component")

    def __len__(self) -> int:
        return int(self.omega.size)

    @property
    def hs(self) -> float:
        """Significant wave height of the components, ``4 sqrt(sum a^2 / 2)`` [m]."""
        return 4.0 * math.sqrt(0.5 * float(np.sum(self.amplitude**2)))

    def complex_amplitude(self) -> np.ndarray:
        """Complex amplitudes ``a exp(1j phi)`` [m]."""
        return self.amplitude * np.exp(1j * self.phase)


def wave_components(
    sea: SeaState,
    rng: np.random.Generator,
    n_components: int = 300,
    omega_min: float | None = None,
    omega_max: float | None = None,
) -> WaveComponents:
    """Random-phase, random-frequency discretisation of a sea state.

    ``[omega_min, omega_max]`` is split into ``n_components`` equal bins of width
    ``d_omega``; each frequency is drawn uniformly inside its bin (first draw), each
    phase uniformly in [0, 2 pi) (second draw), and ``a_i = sqrt(2 S(omega_i) d_omega)``.
    The frequencies are incommensurate, so the signal never repeats and no finite AR
    model predicts it exactly.

    Parameters
    ----------
    sea : SeaState
    rng : numpy.random.Generator
        Source of randomness; the same seed gives the same components.
    n_components : int
        Number of components [-], >= 1.
    omega_min, omega_max : float, optional
        Band [rad/s]; defaults ``max(0.3 omega_p, 0.05)`` and ``4 omega_p``.

    Returns
    -------
    WaveComponents
        ``n_components`` components in increasing frequency.
    """
    if not isinstance(sea, SeaState):
        raise HeavecompInputError(f"sea must be a SeaState, got {type(sea).__name__}")
    if not isinstance(rng, np.random.Generator):
        raise HeavecompInputError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    n_components = _require_int("n_components", n_components, 1)
    wp = sea.omega_p
    lo = max(0.3 * wp, 0.05) if omega_min is None else require_positive("omega_min", omega_min)
    hi = 4.0 * wp if omega_max is None else require_positive("omega_max", omega_max)
    if hi <= lo:
        raise HeavecompInputError(f"omega_max must be > omega_min = {lo:g}, got {hi!r}")
    d_omega = (hi - lo) / n_components
    omega = lo + (np.arange(n_components) + rng.uniform(0.0, 1.0, n_components)) * d_omega
    phase = rng.uniform(0.0, 2.0 * math.pi, n_components)
    amplitude = np.sqrt(2.0 * sea.density(omega) * d_omega)
    return WaveComponents(omega=omega, amplitude=amplitude, phase=phase)


def synthesize(
    omega: npt.ArrayLike,
    complex_amplitude: npt.ArrayLike,
    t0: float,
    dt: float,
    n: int,
    derivative: int = 0,
    *,
    block_length: int = 1024,
) -> np.ndarray:
    """Exact sum ``x(t_k) = Re(sum_i c_i (1j omega_i)^d exp(1j omega_i t_k))``, t_k = t0 + k dt.

    The samples are cut into blocks of L samples. With ``E[i, j] = exp(1j omega_i j dt)``
    (computed once) and ``C[b, i] = c_i (1j omega_i)^d exp(1j omega_i (t0 + b L dt))``,
    block b is ``Re(C[b] @ E)``, evaluated as the real product ``[Re C, -Im C] @ [Re E;
    Im E]`` written straight into the output. Blocks are processed in groups so that the
    intermediates stay below about 64 MB. Knows nothing about waves: ``c`` may be any
    complex amplitude (e.g. wave amplitude times a complex RAO).

    Parameters
    ----------
    omega : array_like
        Angular frequencies [rad/s], 1-D.
    complex_amplitude : array_like
        Complex amplitudes ``c_i`` [U], same length.
    t0, dt : float
        Time of the first sample [s] and sample interval [s], dt > 0.
    n : int
        Number of samples [-], >= 0.
    derivative : int
        Order d of the time derivative [-], >= 0.
    block_length : int
        Samples per block L [-], >= 1; tuning only, the result does not depend on it.

    Returns
    -------
    numpy.ndarray
        Real array of length n [U s^-d].
    """
    return synthesize_derivatives(omega, complex_amplitude, t0, dt, n, (derivative,),
                                  block_length=block_length)[0]


def synthesize_derivatives(
    omega: npt.ArrayLike,
    complex_amplitude: npt.ArrayLike,
    t0: float,
    dt: float,
    n: int,
    derivatives: tuple[int, ...],
    *,
    block_length: int = 1024,
) -> np.ndarray:
    """:func:`synthesize` for several derivative orders at once: shape (len(derivatives), n).

    The same sums as separate calls (the same operations on each row), but the block
    matrix E and the block phases are computed once and all orders go through one
    matrix product: about half the time of three calls for (0, 1, 2).
    """
    w = require_finite_array("omega", omega)
    c = np.asarray(complex_amplitude, dtype=complex)
    if w.ndim != 1 or c.shape != w.shape:
        raise HeavecompInputError(
            f"omega and complex_amplitude must be 1-D of equal length, got {w.shape}, {c.shape}"
        )
    if not np.all(np.isfinite(c)):
        raise HeavecompInputError("complex_amplitude contains NaN or infinite value(s)")
    t0, dt = require_finite("t0", t0), require_positive("dt", dt)
    n = _require_int("n", n, 0)
    orders = [_require_int("derivative", d, 0) for d in derivatives]
    block_length = _require_int("block_length", block_length, 1)
    n_d = len(orders)
    if n == 0 or w.size == 0 or n_d == 0:
        return np.zeros((n_d, n))
    m = w.size
    length = max(1, min(block_length, n, _MEMORY_BUDGET // (32 * m)))  # E: 2m x L floats
    n_blocks = -(-n // length)
    cd = [c * (1j * w) ** d if d else c for d in orders]
    phase_in_block = np.outer(w, np.arange(length) * dt)
    e = np.concatenate([np.cos(phase_in_block), np.sin(phase_in_block)])  # (2m, L)
    out = np.empty((n_d, n_blocks, length))
    group = max(1, _MEMORY_BUDGET // (48 * m * n_d))  # per block: phases, C, [Re, -Im]
    for b0 in range(0, n_blocks, group):
        b1 = min(n_blocks, b0 + group)
        ph = np.exp(1j * np.outer(t0 + np.arange(b0, b1) * (length * dt), w))  # (G, m)
        rows = np.concatenate(
            [np.concatenate([(ci * ph).real, -(ci * ph).imag], axis=1) for ci in cd])
        prod = rows @ e  # (n_d G, L): every order in one product
        out[:, b0:b1] = prod.reshape(n_d, b1 - b0, length)
    return out.reshape(n_d, -1)[:, :n]


def elevation(
    components: WaveComponents, t0: float, dt: float, n: int, derivative: int = 0
) -> np.ndarray:
    """Wave elevation [m], or its d-th time derivative [m s^-d], at ``t0 + k dt``, k < n.

    Parameters
    ----------
    components : WaveComponents
    t0, dt, n, derivative
        As in :func:`synthesize` [s], [s], [-], [-]; derivative 1 is velocity, 2 acceleration.
    """
    return synthesize(components.omega, components.complex_amplitude(), t0, dt, n, derivative)
