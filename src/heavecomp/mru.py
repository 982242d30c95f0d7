"""The motion reference unit (MRU) built like the instrument (AHC-Bench v3, issue 19.1).

An inertial MRU measures the vertical acceleration and integrates it twice in real time.
Integrating a constant accelerometer bias twice gives a heave growing as t^2, so every
real-time heave output goes through a high-pass filter, whose corner period trades the
drift against the amplitude loss and phase lead that long swells suffer. The facts this
model rests on: Applanix documents its POS MV real-time heave filter by a "heave
bandwidth" given as a period (default 20 s) and a damping ratio, to be chosen at or above
the longest heave period, and a trade-off between steady-state percentage error and
settling time (POS MV V5 Installation and Operation Guide, 2017, app. B, pp. B-12/13);
it states that traditional real-time heave filters show their worst artefacts in swells
longer than 16 s and sells a delayed, two-sided ("TrueHeave") solution, zero-phase over
5-30 s, for that reason (ch. 6). Kongsberg Seatex tunes the MRU's heave filter to the sea
state (Godhavn, "Adaptive tuning of heave filter in motion sensor", OCEANS '98). Datasheets
quote real-time heave as "5 cm or 5 %, whichever is highest" (AHC-Bench v3's first class).
The structure and the numbers below are ours.

Structure (one filter chain, SI units)
--------------------------------------
measured acceleration   a_m = a + n + b: the true vertical acceleration a, white noise n
                        of one-sided density q^2 [(m/s^2)^2/Hz] and a first-order
                        Gauss-Markov bias b (std sigma_b, correlation time tau_b);
heave / a_m             G(s) = s^(n-2) / (s + wc)^n, wc = 2 pi / Tc, order n >= 3;
heave / true heave      H(s) = s^2 G(s) = (s / (s + wc))^n (n cascaded first-order
                        high-passes of the double integral);
heave rate / a_m        s G(s) (the same chain, its last section a high-pass instead of
                        a low-pass), so the rate is exactly the derivative of the heave;
acceleration output     a_m itself (noise and bias included);
latency                 every output is delayed by L (a whole number of output periods).

Why this structure: G has n - 2 >= 1 zeros at s = 0, so a constant bias b0 gives zero heave
in steady state (its step response is b0 L^-1{1 / (s + wc)^3} = b0 t^2 exp(-wc t) / 2 for
n = 3, largest 2 exp(-2) b0 / wc^2 = 0.271 b0 / wc^2 at t = 2 / wc, then back to zero:
:func:`bias_step_peak`), and a constant rate offset too; n = 2 would leave a heave offset
b0 / wc^2. A long swell (omega not >> wc) loses amplitude and gains phase lead, both from
the filter: |H| = (1 + (wc/omega)^2)^(-n/2) and arg H = n atan(wc/omega); for omega >> wc the
error is almost all phase lead, |H - 1| ~ n wc / omega = n T / Tc. The cascade of equal
real poles has no overshoot (|H| <= 1 at every frequency, unlike a complementary
"phase-compensated" design whose gain peaks near the corner).

The consequence, stated rather than hidden: for the error to stay at a few per cent in a
16 s swell the plain cascade needs a corner period of the order of 60 T, near a thousand
seconds (the real units reach the same accuracy with adaptive, phase-compensated filters
that this linear model does not try to copy). The heave error from white accelerometer
noise through G is then concentrated near the corner: variance int_0^inf |G|^2 q^2 df =
q^2 / (32 wc^3) for n = 3 (the integral int_0^inf w^2 / (w^2 + wc^2)^3 dw = pi / (16 wc^3)),
so the MRU's absolute error is a slow wander with a correlation time of a few 1 / wc.

Calibration (the arithmetic; :func:`predicted_heave_error` computes it)
----------------------------------------------------------------------
The error is e = heave_MRU - z, every frequency from 0 to the Nyquist frequency (the
"wave band" of the spec is taken as all of it: a winch follows a slow MRU wander as
faithfully as a wave). Its one-sided spectrum (:func:`heave_error_psd`) is

    S_e(w) = |H(jw) exp(-jwL) - 1|^2 S_z(w) + |G(jw)|^2 (q^2 / (2 pi) + S_b(w)),
    S_b(w) = 2 sigma_b^2 tau_b / (pi (1 + w^2 tau_b^2))   [(m/s^2)^2 s/rad],

three independent parts: the filter's (and latency's) error on the true motion, which scales
with the heave and is the percentage part; the noise and the bias through G, the absolute
floor, the same in every sea. A class "A or P %" is calibrated so that the floor is 0.85 A
and the filter part, in the Tp 16 s swell of :data:`CALIBRATION_SWELL`, is 0.85 P of the
heave RMS (less in the shorter AHC-Bench seas). Then sqrt(floor^2 + filter^2) lies between
0.85 max(A, P rms) (one part negligible) and 0.85 sqrt(2) = 1.20 max(A, P rms) (the two equal):
within +-30 % of the spec wherever the filter part is at most P rms.
The fixed numbers of the two classes (:data:`MRU_CLASSES`) were found this way once and are
written in the code; no sea is fitted.

Time domain
-----------
Tustin (bilinear) discretisation of each first-order section at the output rate, run with
:func:`scipy.signal.sosfilt` as first-order sections with carried state: an exact zero at
z = 1 for each s = 0 (a constant bias still gives zero heave), each pole stored as a number
(no repeated-pole polynomial, whose roots would be ill-conditioned at poles 1 - 1e-4 from
z = 1). Tustin maps s = j Omega with Omega = (2/dt) tan(omega dt / 2): at the shortest wave
period (2 s) and dt = 0.01 s the frequency is warped by 8e-5 relative, so no prewarping is
needed. The output is stationary once the filter has forgotten its zero initial state: the
caller feeds :func:`warmup` seconds of acceleration before the record and drops them
(:func:`measure` does it with ``discard``). The white-noise samples have std q sqrt(rate/2)
(density q up to the Nyquist frequency); the bias is the exact discrete Gauss-Markov
recursion b_k = phi b_{k-1} + sigma_b sqrt(1 - phi^2) w_k, phi = exp(-dt / tau_b), started
from its stationary distribution.

Physics only. Wired in by :class:`heavecomp.system.MRU` (``model = "inertial"``,
:meth:`~heavecomp.system.MRU.instrument`) and :mod:`heavecomp.motion` (``instrument``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from heavecomp._validation import (
    HeavecompInputError,
    require_choice,
    require_finite_array,
    require_range,
)
from heavecomp.sea import SeaState

__all__ = [
    "InertialMRU", "WhiteMRU", "MRU_CLASSES", "CALIBRATION_SWELL", "mru_class",
    "MRUOutput", "MRUState", "HeaveErrorBudget",
    "heave_transfer", "accel_to_heave", "accel_error_psd", "heave_error_psd",
    "predicted_heave_error", "bias_step_peak", "warmup", "start_state", "mru_step",
    "measure",
]

#: the Tp 16 s swell on which the percentage part is calibrated (Hs 4 m, JONSWAP 3.3,
#: AHC-Bench's heading): its crane-tip heave RMS is about 1.1 m on the default vessel
CALIBRATION_SWELL = SeaState(hs=4.0, tp=16.0)


@dataclass(frozen=True)
class InertialMRU:
    """An inertial MRU: accelerometer errors through a real-time heave filter.

    Attributes
    ----------
    accel_noise : float
        White noise density q of the vertical acceleration [m/s^2/sqrt(Hz)], one-sided;
        an effective figure (accelerometer, attitude error, vibration), in [0, 1].
    bias_std : float
        Standard deviation sigma_b of the Gauss-Markov accelerometer bias [m/s^2], [0, 1].
    bias_time : float
        Correlation time tau_b of the bias [s], in [1, 1e6].
    corner_period : float
        Corner period Tc = 2 pi / wc of the heave filter [s], in [5, 1e5].
    order : int
        Order n of the heave filter [-], 3 to 6: heave / true heave = (s / (s + wc))^n.
    latency : float
        Output latency L [s], a whole number of output periods in [0, 1].
    rate : float
        Output rate [Hz], in [1, 2000].
    spec_abs, spec_pct : float
        The class spec the numbers were calibrated to: RMS heave error max(spec_abs
        [m], spec_pct [-] x heave RMS); reported, not used by the model.
    """

    accel_noise: float
    bias_std: float
    bias_time: float
    corner_period: float
    order: int = 3
    latency: float = 0.0
    rate: float = 100.0
    spec_abs: float = 0.05
    spec_pct: float = 0.05

    def __post_init__(self) -> None:
        require_range("accel_noise [m/s^2/sqrt(Hz)]", self.accel_noise, 0.0, 1.0)
        require_range("bias_std [m/s^2]", self.bias_std, 0.0, 1.0)
        require_range("bias_time [s]", self.bias_time, 1.0, 1e6)
        require_range("corner_period [s]", self.corner_period, 5.0, 1e5)
        if isinstance(self.order, bool) or not isinstance(self.order, int | np.integer) \
                or not 3 <= self.order <= 6:
            raise HeavecompInputError(
                f"order [-] must be an integer in [3, 6], got {self.order!r}")
        require_range("rate [Hz]", self.rate, 1.0, 2000.0)
        require_range("latency [s]", self.latency, 0.0, 1.0)
        steps = self.latency * self.rate
        if abs(steps - round(steps)) > 1e-9:
            raise HeavecompInputError(
                f"latency [s] must be a whole number of output periods (1/rate ="
                f" {1.0 / self.rate:g} s), got {self.latency!r}")
        require_range("spec_abs [m]", self.spec_abs, 0.0, 10.0)
        require_range("spec_pct [-]", self.spec_pct, 0.0, 1.0)

    @property
    def wc(self) -> float:
        """Corner angular frequency 2 pi / Tc [rad/s]."""
        return 2.0 * math.pi / self.corner_period

    @property
    def delay_samples(self) -> int:
        """The latency in output periods [-]."""
        return int(round(self.latency * self.rate))


@dataclass(frozen=True)
class WhiteMRU:
    """AHC-Bench v2's MRU: the true heave plus i.i.d. Gaussian noise on each sample.

    Attributes
    ----------
    noise_std : float
        Standard deviation of the heave noise on each sample [m], in [0, 10]; 0 is an
        ideal MRU. The rate and acceleration outputs are the true ones (v2 had neither).
    rate : float
        Output rate [Hz], in [1, 2000].
    """

    noise_std: float = 0.02
    rate: float = 100.0

    def __post_init__(self) -> None:
        require_range("noise_std [m]", self.noise_std, 0.0, 10.0)
        require_range("rate [Hz]", self.rate, 1.0, 2000.0)


#: the MRU classes by name; the two inertial ones calibrated as the module docstring says
MRU_CLASSES: dict[str, InertialMRU | WhiteMRU] = {
    # real-time heave "5 cm or 5 %": Tc 900 s (filter part 4.2 % in the 16 s swell), noise
    # and bias giving a 4.1 cm floor (3.8 cm from the noise, 1.6 cm from the bias), 20 ms
    "5cm-5pct": InertialMRU(accel_noise=1.25e-4, bias_std=3.0e-6, bias_time=300.0,
                            corner_period=900.0, order=3, latency=0.02,
                            spec_abs=0.05, spec_pct=0.05),
    # a premium real-time unit "2 cm or 2 %" (a delayed, two-sided heave reaches that
    # accuracy minutes late: no use to a control loop): Tc 2300 s (filter part 1.6 % in
    # the swell), a 1.7 cm floor (1.6 cm from the noise, 0.6 cm from the bias), 10 ms
    "2cm-2pct": InertialMRU(accel_noise=1.3e-5, bias_std=1.75e-7, bias_time=600.0,
                            corner_period=2300.0, order=3, latency=0.01,
                            spec_abs=0.02, spec_pct=0.02),
    "white": WhiteMRU(0.02),
    "ideal": WhiteMRU(0.0),
}


def mru_class(name: str = "5cm-5pct") -> InertialMRU | WhiteMRU:
    """The MRU of class ``name``: "5cm-5pct" (default), "2cm-2pct", "white" or "ideal"."""
    return MRU_CLASSES[require_choice("MRU class", name, MRU_CLASSES)]


# --- closed forms ------------------------------------------------------------------
def _omega(omega: npt.ArrayLike) -> np.ndarray:
    return require_finite_array("omega [rad/s]", omega)


def heave_transfer(mru: InertialMRU | WhiteMRU, omega: npt.ArrayLike) -> np.ndarray:
    """True heave -> MRU heave, H(jw) exp(-jwL) = (jw / (jw + wc))^n exp(-jwL), complex [-].

    Continuous time; the discrete filter matches it to the Tustin warping (module
    docstring). A :class:`WhiteMRU` passes the heave unchanged (1).
    """
    w = _omega(omega)
    if isinstance(mru, WhiteMRU):
        return np.ones(w.shape, dtype=complex)
    s = 1j * w
    return (s / (s + mru.wc)) ** mru.order * np.exp(-s * mru.latency)


def accel_to_heave(mru: InertialMRU, omega: npt.ArrayLike) -> np.ndarray:
    """Measured acceleration -> MRU heave, G(jw) exp(-jwL) = (jw)^(n-2) / (jw + wc)^n [s^2]."""
    s = 1j * _omega(omega)
    return s ** (mru.order - 2) / (s + mru.wc) ** mru.order * np.exp(-s * mru.latency)


def accel_error_psd(mru: InertialMRU, omega: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """One-sided spectra of the acceleration noise and bias [(m/s^2)^2 s/rad].

    Noise q^2 / (2 pi) (density q^2 per Hz, converted to per rad/s); bias
    2 sigma_b^2 tau_b / (pi (1 + w^2 tau_b^2)), which integrates to sigma_b^2.
    """
    w = _omega(omega)
    noise = np.full(w.shape, mru.accel_noise**2 / (2.0 * math.pi))
    tau = mru.bias_time
    bias = 2.0 * mru.bias_std**2 * tau / (math.pi * (1.0 + (w * tau) ** 2))
    return noise, bias


def heave_error_psd(mru: InertialMRU | WhiteMRU, omega: npt.ArrayLike,
                    tip_psd: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The MRU heave error's one-sided spectrum in two parts [m^2 s/rad].

    Returns ``(filter_part, sensor_part)``: |H exp(-jwL) - 1|^2 S_z (the filter and the
    latency on the true motion ``tip_psd`` [m^2 s/rad] at ``omega``) and |G|^2 (noise +
    bias), the same in every sea; for a :class:`WhiteMRU` 0 and the white noise
    sigma^2 / (pi rate) spread evenly up to the Nyquist frequency pi rate [rad/s].
    """
    w = _omega(omega)
    sz = require_finite_array("tip_psd [m^2 s/rad]", tip_psd)
    if isinstance(mru, WhiteMRU):
        return np.zeros(w.shape), np.full(w.shape, mru.noise_std**2 / (math.pi * mru.rate))
    filt = np.abs(heave_transfer(mru, w) - 1.0) ** 2 * sz
    noise, bias = accel_error_psd(mru, w)
    return filt, np.abs(accel_to_heave(mru, w)) ** 2 * (noise + bias)


class HeaveErrorBudget(NamedTuple):
    """The predicted RMS heave error of an MRU in one sea and its parts [m]."""

    noise: float
    bias: float
    filter: float
    total: float
    heave_rms: float
    spec: float


def _sensor_grid(mru: InertialMRU) -> np.ndarray:
    # log-spaced from 1e-4 wc to Nyquist: |G|^2 ~ w^2 below wc, ~ w^-4 above
    return np.geomspace(1e-4 * mru.wc, math.pi * mru.rate, 20001)


def predicted_heave_error(mru: InertialMRU | WhiteMRU, omega: npt.ArrayLike,
                          tip_psd: npt.ArrayLike) -> HeaveErrorBudget:
    """The closed-form RMS heave error in a sea, every frequency up to Nyquist.

    ``omega`` [rad/s] and ``tip_psd`` [m^2 s/rad]: the true heave's one-sided spectrum on
    a grid covering it (e.g. :func:`heavecomp.motion.tip_spectrum`). The noise and bias
    parts are integrated on their own logarithmic grid (trapezoid, 20001 points: 1e-6
    relative), the filter part on ``omega``. ``spec`` is max(spec_abs, spec_pct x heave
    RMS) for an :class:`InertialMRU`, the noise itself for a :class:`WhiteMRU`.
    """
    w = _omega(omega)
    sz = require_finite_array("tip_psd [m^2 s/rad]", tip_psd)
    heave_rms = math.sqrt(max(float(np.trapezoid(sz, w)), 0.0))
    if isinstance(mru, WhiteMRU):
        return HeaveErrorBudget(mru.noise_std, 0.0, 0.0, mru.noise_std, heave_rms,
                                mru.noise_std)
    filt = math.sqrt(float(np.trapezoid(heave_error_psd(mru, w, sz)[0], w)))
    g = _sensor_grid(mru)
    g2 = np.abs(accel_to_heave(mru, g)) ** 2
    noise_psd, bias_psd = accel_error_psd(mru, g)
    noise = math.sqrt(float(np.trapezoid(g2 * noise_psd, g)))
    bias = math.sqrt(float(np.trapezoid(g2 * bias_psd, g)))
    total = math.sqrt(noise**2 + bias**2 + filt**2)
    spec = max(mru.spec_abs, mru.spec_pct * heave_rms)
    return HeaveErrorBudget(noise, bias, filt, total, heave_rms, spec)


def bias_step_peak(mru: InertialMRU) -> float:
    """Largest |heave| [m] per 1 m/s^2 of a constant bias switched on at t = 0 [s^2].

    The step response L^-1{G(s) / s} = L^-1{s^(n-3) / (s + wc)^n} rises and returns to
    0 (steady-state offset exactly zero for n >= 3). For n = 3 it is t^2 exp(-wc t) / 2,
    largest 2 exp(-2) / wc^2 at t = 2 / wc; for n > 3 the peak is found on a grid.
    """
    n, wc = mru.order, mru.wc
    if n == 3:
        return 2.0 * math.exp(-2.0) / wc**2
    t = np.linspace(0.0, 40.0 / wc, 40001)
    # L^-1{s^k / (s + wc)^n} = d^k/dt^k [t^(n-1) exp(-wc t) / (n-1)!], k = n - 3
    from numpy.polynomial import polynomial as P

    # t^(n-1) exp(-wc t) = p(t) exp(-wc t); d/dt -> (p' - wc p)
    p = np.zeros(n)
    p[n - 1] = 1.0 / math.factorial(n - 1)
    for _ in range(n - 3):
        p = P.polysub(P.polyder(p), wc * p)
    return float(np.max(np.abs(P.polyval(t, p) * np.exp(-wc * t))))


def warmup(mru: InertialMRU | WhiteMRU) -> float:
    """Seconds of acceleration to feed before a record so that it starts stationary [s].

    (n + 14) / wc: the filter's impulse response, a polynomial of degree n - 1 in t times
    exp(-wc t), is then below 1e-4 of its peak (tested). 0 for a :class:`WhiteMRU`.
    """
    return 0.0 if isinstance(mru, WhiteMRU) else (mru.order + 14) / mru.wc


# --- time domain -------------------------------------------------------------------
class MRUOutput(NamedTuple):
    """The MRU's outputs at its output rate.

    Attributes
    ----------
    heave : numpy.ndarray
        Heave [m], up positive.
    heave_rate : numpy.ndarray
        Heave rate [m/s].
    accel : numpy.ndarray
        Vertical acceleration as measured (noise and bias included) [m/s^2].
    """

    heave: np.ndarray
    heave_rate: np.ndarray
    accel: np.ndarray


class MRUState(NamedTuple):
    """What an :class:`InertialMRU` carries from one chunk to the next.

    Attributes
    ----------
    zi_common : numpy.ndarray
        :func:`scipy.signal.sosfilt` state of the shared n - 1 sections, shape (n - 1, 2).
    zi_heave, zi_rate : numpy.ndarray
        States of the last section of the heave and of the rate path, shape (1, 2).
    bias : float
        The bias at the last sample [m/s^2].
    pending : numpy.ndarray
        The latency's queue: the last L rate samples of (heave, rate, accel), shape (3, m).
    """

    zi_common: np.ndarray
    zi_heave: np.ndarray
    zi_rate: np.ndarray
    bias: float
    pending: np.ndarray


def _sections(mru: InertialMRU) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tustin first-order sections: the shared chain, the heave and the rate ends."""
    k, wc = 2.0 * mru.rate, mru.wc
    a = [1.0, -(k - wc) / (k + wc), 0.0]
    high = [k / (k + wc), -k / (k + wc), 0.0] + a   # s / (s + wc)
    low = [1.0 / (k + wc), 1.0 / (k + wc), 0.0] + a  # 1 / (s + wc)
    common = np.array([high] * (mru.order - 2) + [low])
    return common, np.array([low]), np.array([high])


def start_state(mru: InertialMRU, rng: np.random.Generator) -> MRUState:
    """Filters at rest and the bias drawn from its stationary distribution N(0, sigma_b^2)."""
    _require_rng(rng)
    bias = mru.bias_std * float(rng.standard_normal())
    return MRUState(np.zeros((mru.order - 1, 2)), np.zeros((1, 2)), np.zeros((1, 2)),
                    bias, np.zeros((3, mru.delay_samples)))


def _require_rng(rng: object) -> None:
    if not isinstance(rng, np.random.Generator):
        raise HeavecompInputError(
            f"rng must be a numpy.random.Generator, got {type(rng).__name__}")


def mru_step(mru: InertialMRU, state: MRUState, az: np.ndarray,
             rng: np.random.Generator) -> tuple[MRUOutput, MRUState]:
    """One chunk of the inertial MRU: pure given ``rng``'s draws (state in, state out).

    ``az``: the true vertical acceleration at the output rate [m/s^2], 1-D. Draws one
    (noise, bias innovation) pair per sample, in sample order, so that chunks give the
    same numbers as one call.
    """
    from scipy.signal import lfilter, sosfilt

    a = require_finite_array("az [m/s^2]", az)
    if a.ndim != 1:
        raise HeavecompInputError(f"az must be 1-D, got shape {a.shape}")
    n = a.size
    draws = rng.standard_normal((n, 2))  # per sample (noise, bias innovation): chunkable
    noise = mru.accel_noise * math.sqrt(0.5 * mru.rate) * draws[:, 0]
    phi = math.exp(-1.0 / (mru.rate * mru.bias_time))
    gain = mru.bias_std * math.sqrt(max(1.0 - phi * phi, 0.0))
    bias, _ = lfilter([gain], [1.0, -phi], draws[:, 1], zi=[phi * state.bias])
    am = a + noise + bias
    common, end_h, end_r = _sections(mru)
    mid, zc = sosfilt(common, am, zi=state.zi_common)
    heave, zh = sosfilt(end_h, mid, zi=state.zi_heave)
    rate, zr = sosfilt(end_r, mid, zi=state.zi_rate)
    fresh = np.vstack([heave, rate, am])
    queue = np.concatenate([state.pending, fresh], axis=1)  # latency: m samples late
    out, pending = queue[:, :n], queue[:, n:]
    last_bias = float(bias[-1]) if n else state.bias
    return (MRUOutput(out[0].copy(), out[1].copy(), out[2].copy()),
            MRUState(zc, zh, zr, last_bias, pending.copy()))


def measure(mru: InertialMRU | WhiteMRU, az: npt.ArrayLike, dt: float,
            rng: np.random.Generator, *, z: npt.ArrayLike | None = None,
            vz: npt.ArrayLike | None = None, state: MRUState | None = None,
            discard: int = 0) -> tuple[MRUOutput, MRUState | None]:
    """The MRU's outputs from the true motion, sampled at the MRU's rate.

    Parameters
    ----------
    mru : InertialMRU or WhiteMRU
        The unit (:func:`mru_class`).
    az : array_like
        True vertical acceleration at t_k = k dt [m/s^2], 1-D.
    dt : float
        Sample period [s]; must be 1 / ``mru.rate``.
    rng : numpy.random.Generator
        The noise stream (the only randomness).
    z, vz : array_like, optional
        True heave [m] and rate [m/s]: needed by a :class:`WhiteMRU` only.
    state : MRUState, optional
        The state after the previous chunk; None starts afresh (:func:`start_state`).
    discard : int
        Leading samples dropped from the outputs (the :func:`warmup`, fed before the
        record) [-].

    Returns
    -------
    (MRUOutput, MRUState or None)
        The outputs (without the discarded samples) and the state to continue from
        (None for a :class:`WhiteMRU`, which has none).
    """
    _require_rng(rng)
    dt = require_range("dt [s]", dt, 1e-6, 1.0)
    if abs(dt * mru.rate - 1.0) > 1e-9:
        raise HeavecompInputError(
            f"dt [s] must be 1/rate = {1.0 / mru.rate:g} of the MRU, got {dt!r}")
    d = int(require_range("discard [-]", discard, 0, 1e12))
    if isinstance(mru, WhiteMRU):
        if z is None or vz is None:
            raise HeavecompInputError("a white-noise MRU needs the true heave z and rate vz")
        zz, vv = require_finite_array("z [m]", z), require_finite_array("vz [m/s]", vz)
        aa = require_finite_array("az [m/s^2]", az)
        if not zz.shape == vv.shape == aa.shape:
            raise HeavecompInputError(f"z, vz and az differ in shape: {zz.shape},"
                                      f" {vv.shape}, {aa.shape}")
        heave = zz + mru.noise_std * rng.standard_normal(zz.size)
        return MRUOutput(heave[d:], vv[d:].copy(), aa[d:].copy()), None
    out, new = mru_step(mru, start_state(mru, rng) if state is None else state,
                        np.asarray(az, dtype=float), rng)
    return MRUOutput(out.heave[d:], out.heave_rate[d:], out.accel[d:]), new
