"""Reference generators: what the winch is told to follow.

The controller sees only the MRU's noisy crane-tip displacement (AHC-Bench:
100 Hz, 0.02 m white noise). From it the reference is made in one of three ways:

- ``measured``: the MRU sample itself (displacement mode), or its filtered
  derivative (speed mode), see :class:`FilteredDifferentiator`;
- ``ar``: the AR extremely short-term forecast tau ahead (section 4.4), see
  :class:`ARHeavePredictor`;
- ``oracle``: the true future motion, handed in by the simulation (a bound).

Each per-sample computation is a pure compiled kernel that the readable classes
here and the compiled controller (:mod:`heavecomp.control.compiled`) both call:
:func:`differentiate` (the filtered differentiator), :func:`block_mean_step` (the
AR data acquisition) and :func:`ar_reference` (the forecast at t + tau, interpolated
between the AR's samples).
"""

from __future__ import annotations

import copy
import math

import numba
import numpy as np

from heavecomp._validation import HeavecompInputError, require_positive
from heavecomp.caches import CACHES
from heavecomp.predict import RecursiveAR, fit_selected

__all__ = ["FilteredDifferentiator", "ARHeavePredictor", "differentiator_coefficients",
           "differentiate", "block_mean_step", "ar_reference", "interpolate"]


def differentiator_coefficients(
    cutoff: float, damping: float, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Biquad of the filtered differentiator s w^2 / (s^2 + 2 zeta w s + w^2), by Tustin.

    Parameters
    ----------
    cutoff : float
        w, filter corner [rad/s].
    damping : float
        zeta [-].
    dt : float
        Sample period [s].

    Returns
    -------
    b, a : np.ndarray
        Numerator and denominator (a[0] = 1), length 3 each.
    """
    # Tustin, s = K (1 - 1/z) / (1 + 1/z) with K = 2 / dt, in closed form (checked
    # against scipy.signal.bilinear in the tests)
    w, zeta, k = float(cutoff), float(damping), 2.0 / float(dt)
    a0 = k * k + 2.0 * zeta * w * k + w * w
    b = np.array([w * w * k, 0.0, -w * w * k]) / a0
    a = np.array([a0, 2.0 * (w * w - k * k), k * k - 2.0 * zeta * w * k + w * w]) / a0
    a[0] = 1.0
    return b, a


@numba.njit(cache=True, inline="always", error_model="numpy")
def differentiate(b0: float, b1: float, b2: float, a1: float, a2: float, x1: float,
                  x2: float, y1: float, y2: float, x: float
                  ) -> tuple[float, float, float, float, float]:
    """One sample ``x`` [m] through the biquad: ``(y, x1, x2, y1, y2)``, y the speed [m/s].

    ``x1, x2`` are the last two inputs and ``y1, y2`` the last two outputs; the
    coefficients are those of :func:`differentiator_coefficients` (a0 = 1).
    """
    y = b0 * x + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2
    return y, x, x1, y, y1


@numba.njit(cache=True, inline="always", error_model="numpy")
def block_mean_step(acc: float, k: int, d: int, dt: float, x: float
                    ) -> tuple[bool, float, float, float]:
    """Sample ``x`` number ``k`` into the AR's block of ``d`` samples (integrate and dump).

    Returns ``(done, value, acc, t)``: whether this sample completed a block, its
    mean and time stamp (the block's centre, (k - (d - 1)/2) dt [s]) when it did,
    and the running sum of the block in progress.
    """
    acc += x
    if k % d != d - 1:
        return False, 0.0, acc, 0.0
    return True, acc / d, 0.0, (k - 0.5 * (d - 1)) * dt


@numba.njit(cache=True, inline="always", error_model="numpy")
def interpolate(f, h):
    """``f`` at fractional index ``h``, linear, clamped to [0, len(f) - 1)."""
    h = min(max(h, 0.0), f.shape[0] - 1.000001)
    j = int(h)
    w = h - j
    return (1.0 - w) * f[j] + w * f[j + 1]


@numba.njit(cache=True, inline="always", error_model="numpy")
def ar_reference(f, t: float, horizon: float, t_last: float, step: float
                 ) -> tuple[float, float]:
    """The AR reference at ``t + horizon``: ``(z [m], dz/dt [m/s])``.

    ``f`` holds the last AR sample (time ``t_last``) and the forecasts 1, 2, ...
    AR periods (``step`` [s]) after it (eq. 28); linear interpolation between them,
    the speed the central difference over one AR period.
    """
    h = (t + horizon - t_last) / step
    return interpolate(f, h), (interpolate(f, h + 0.5) - interpolate(f, h - 0.5)) / step


class FilteredDifferentiator:
    """Speed estimate from noisy displacement samples: a low-passed derivative.

    A second-order low-pass (corner ``cutoff``, damping ``damping``) times s,
    discretised by Tustin; its phase lag at wave frequencies is the price for
    keeping the differentiated MRU noise small.

    Parameters
    ----------
    dt : float
        Sample period [s].
    cutoff : float
        Corner frequency [rad/s] (default 5 rad/s, about 5 times the wave band).
    damping : float
        Damping ratio of the low-pass [-].
    """

    def __init__(self, dt: float, cutoff: float = 5.0, damping: float = 0.7071) -> None:
        require_positive("cutoff [rad/s]", cutoff)
        self.b, self.a = differentiator_coefficients(cutoff, damping, dt)
        self.reset()

    def reset(self, x0: float = 0.0) -> None:
        """Start at rest at displacement ``x0``."""
        self.x1 = self.x2 = float(x0)
        self.y1 = self.y2 = 0.0

    @property
    def coefficients(self) -> tuple[float, float, float, float, float]:
        """(b0, b1, b2, a1, a2) as :func:`differentiate` takes them."""
        b, a = self.b, self.a
        return float(b[0]), float(b[1]), float(b[2]), float(a[1]), float(a[2])

    def step(self, x: float) -> float:
        """Take one displacement sample [m]; return the speed estimate [m/s]."""
        y, self.x1, self.x2, self.y1, self.y2 = differentiate(
            *self.coefficients, self.x1, self.x2, self.y1, self.y2, float(x))
        return y


#: Largest root modulus of a trained AR model: 1 % growth per AR sample (6 % over a
#: 0.6 s horizon at 10 Hz); a stationary heave signal's model has all its roots inside
#: the unit circle, near it for a narrow-band sea [-].
AR_MAX_ROOT = 1.01


def _ar_root_modulus(a: np.ndarray) -> float:
    """Largest |root| of the AR polynomial z^p - a_1 z^(p-1) - ... - a_p [-]."""
    a = np.asarray(a, dtype=float)
    if a.size == 0:
        return 0.0
    return float(np.max(np.abs(np.roots(np.concatenate(([1.0], -a))))))


def _fit_stable(data: bytes, max_order: int, forgetting: float) -> tuple[RecursiveAR, float]:
    """The AR fitted to the samples ``data`` (float64 bytes): AIC order and least squares
    (:func:`heavecomp.predict.fit_selected`), stepped down to a stable order; with its
    largest root modulus [-].

    Memoised (``"ar_fit"`` in :mod:`heavecomp.caches`): the runs of one sea and seed
    train their ARs on the same samples (both modes of a controller; the Kalman fit's
    probe and the run itself), ~8 ms each.
    """
    x = np.frombuffer(data, dtype=float)
    model = fit_selected(x, max_order, forgetting=forgetting)
    # a heave signal is stationary: a fitted AR whose roots lie outside the unit circle
    # (a short training, an order near N/2) makes forecasts that explode within the
    # horizon (10^5 m after 2 s of training, seen live): step the order down until the
    # model is stable, as fit_selected does for a singular one
    root = _ar_root_modulus(model.coefficients)
    while root > AR_MAX_ROOT and model.order > 1:
        model = RecursiveAR.from_batch(x, model.order - 1, forgetting=forgetting)
        root = _ar_root_modulus(model.coefficients)
    return model, root


_FIT = CACHES.add("ar_fit", _fit_stable, maxsize=32)


class ARHeavePredictor:
    """The paper's AR extremely short-term heave prediction (section 4.4), in a loop.

    MRU samples are decimated by ``decimation`` (AHC-Bench: 100 Hz -> 10 Hz). The
    paper does not say how; the data-acquisition step here averages each block
    of ``decimation`` samples (integrate-and-dump, the least an engineer would do
    before subsampling: it is the anti-alias filter, and it cuts white MRU noise
    by sqrt(decimation)); the block mean is time-stamped at the block's centre,
    so forecasts reach (decimation - 1)/2 samples further. ``block_mean=False``
    subsamples instead (every ``decimation``-th raw sample). The AR order is chosen by
    AIC (eq. 26-27) on the training data collected before compensation starts,
    fitted by least squares (eq. 23), and then updated by recursive least squares
    (eq. 24-25) on every new decimated sample. Forecasts tau ahead use the
    multi-step recursion (eq. 28 with earlier forecasts substituted).

    Parameters
    ----------
    dt : float
        MRU sample period [s].
    decimation : int
        Keep every ``decimation``-th sample [-].
    max_order : int
        Largest AR order AIC may choose [-].
    max_horizon : float
        Longest forecast that will be asked for [s].
    forgetting : float
        RLS forgetting factor (1 = the paper's growing-memory least squares).
    block_mean : bool
        Average each block of samples (True) or subsample (False).
    """

    def __init__(
        self,
        dt: float,
        decimation: int = 10,
        max_order: int = 40,
        max_horizon: float = 2.0,
        forgetting: float = 1.0,
        block_mean: bool = True,
    ) -> None:
        if decimation < 1:
            raise HeavecompInputError(f"decimation must be >= 1, got {decimation!r}")
        self.dt = float(dt)
        self.decimation = int(decimation)
        self.max_order = int(max_order)
        self.forgetting = float(forgetting)
        self.block_mean = bool(block_mean)
        self._acc = 0.0
        self.step_ar = self.dt * self.decimation  # AR sample period [s]
        self.n_forecast = int(math.ceil(max_horizon / self.step_ar)) + 3
        self.samples: list[float] = []
        self.model: RecursiveAR | None = None
        self.forecasts = np.zeros(self.n_forecast + 1)  # [0] = last sample, [j] = j ahead
        self.t_last = math.nan

    @property
    def block_sum(self) -> float:
        """Sum of the samples of the AR block in progress (block-mean mode) [m]."""
        return self._acc

    @property
    def order(self) -> int:
        """AR order in use (0 before training)."""
        return 0 if self.model is None else self.model.order

    def collect(self, k: int, x: float) -> bool:
        """Offer MRU sample number ``k``; return True if it completed an AR sample."""
        d = self.decimation
        if self.block_mean:
            done, value, self._acc, t = block_mean_step(self._acc, int(k), d, self.dt, float(x))
            if not done:
                return False
            self.t_last = t
        else:
            if k % d != 0:
                return False
            value = float(x)
            self.t_last = k * self.dt
        if self.model is None:
            self.samples.append(value)
        else:
            self.model.update(value)
            self._refresh(value)
        return True

    def add_training(self, values: np.ndarray, t_last: float) -> None:
        """Append AR samples computed elsewhere (the compiled controller's block means).

        Same effect as :meth:`collect` over the MRU samples they came from, which
        must end on a block boundary; ``t_last`` is the time stamp of the last one [s].
        """
        if self.model is not None or self._acc != 0.0:
            raise RuntimeError("add_training() is for whole blocks before training")
        self.samples.extend(float(v) for v in values)
        self.t_last = float(t_last)

    def train(self) -> None:
        """Choose the order by AIC and fit by least squares on the collected samples.

        See :func:`heavecomp.predict.fit_selected` (a singular order steps down).
        """
        data = np.asarray(self.samples)
        if len(data) < 8:
            raise HeavecompInputError(
                f"the AR predictor has only {len(data)} training samples; switch"
                " compensation on later (at least 8 AR samples are needed)"
            )
        model, root = _FIT(np.ascontiguousarray(data, dtype=float).tobytes(), self.max_order,
                           float(self.forgetting))
        model = copy.deepcopy(model)  # the memo's stays as fitted
        if root > AR_MAX_ROOT:
            raise HeavecompInputError(
                f"the AR model fitted to {len(data)} training samples is unstable (a root of"
                f" modulus {root:.3g} > {AR_MAX_ROOT:g}); switch compensation on later")
        self.model = model
        self._refresh(float(data[-1]))

    def _refresh(self, last: float) -> None:
        assert self.model is not None
        self.forecasts[0] = last
        self.forecasts[1:] = self.model.forecast(self.n_forecast)

    def predict(self, t: float, horizon: float) -> tuple[float, float]:
        """Forecast displacement [m] and speed [m/s] at time ``t + horizon``.

        Linear interpolation between the AR's forecasts at its own sample
        instants; the speed is the central difference of the interpolated
        forecast over one AR sample period.
        """
        return ar_reference(self.forecasts, float(t), float(horizon), self.t_last,
                            self.step_ar)
