"""Rolling (walk-forward) evaluation of heave predictors on measured records.

A :class:`Predictor` is trained on a window of past samples, then fed the
measurements one at a time; before each new sample it forecasts the heave ``h``
samples ahead. :func:`rolling_forecast` walks a :class:`~heavecomp.io.HeaveRecord`
this way over every clean segment, re-training a fresh predictor every
``refit_s`` seconds on the most recent ``train_s`` seconds, and scores the
forecasts against what was then measured. Only the past is ever seen.

Predictors (:data:`PREDICTORS`):

* ``persistence`` -- the forecast is the last sample (the baseline every
  predictor must beat);
* ``ar`` -- the paper's AR(p) predictor, section 4.4: order by AIC and batch least
  squares on the training window (:func:`~heavecomp.predict.ar.fit_selected`), then
  recursive least squares on every sample (forgetting factor 1) and the multi-step
  forecast of eq. (28);
* ``kalman`` -- a steady-state Kalman filter on a multi-oscillator model fitted to
  the spectrum of the training window (:mod:`heavecomp.predict.modal`);
* ``ar-fb-rls`` -- AR(50) fitted to the forward *and* backward prediction equations
  by weighted least squares, then recursive least squares with exponential
  forgetting (memory 300 s) and the multi-step forecast of eq. (28)
  (:class:`ForwardBackwardARPredictor`, :mod:`heavecomp.predict.forward_backward`);

``ar-fb-rls`` is the project's recommended predictor and the default
(:data:`DEFAULT_PREDICTOR`). It was also registered as ``recommended``, which is the
name of a controller (:mod:`heavecomp.controllers`); that alias is gone
(:data:`RENAMED_PREDICTORS`: the command line still takes it, with a note on stderr).

On both measured records in ``shared/data/real`` (CDIP buoy at 1.28 Hz, Spotter buoy at
2.5 Hz; train 100 s, re-train every 600 s) ``ar-fb-rls`` has a lower RMS error and a
lower Fig. 4 error than ``persistence`` and ``ar`` at 0.5, 1 and 2 s (the margin over
``ar`` is small: 0.3 % to 2.5 % of the RMS error); at the time of writing ``kalman``
loses to ``ar`` there.
The setting (order 50, memory 300 s, backward equations on) was chosen on the first
hour of the Spotter record (lowest worst-horizon RMS ratio to ``ar``) and checked on
the AHC-Bench crane-tip motion, then frozen.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from heavecomp._validation import (
    HeavecompInputError,
    require_choice,
    require_finite,
    require_finite_array,
    require_nonnegative,
    require_positive,
)

if TYPE_CHECKING:
    from heavecomp.io import HeaveRecord

__all__ = [
    "Predictor",
    "PersistencePredictor",
    "ARPredictor",
    "KalmanPredictor",
    "ForwardBackwardARPredictor",
    "PREDICTORS",
    "DEFAULT_PREDICTOR",
    "RECOMMENDED",
    "RENAMED_PREDICTORS",
    "make_predictor",
    "horizon_steps",
    "RollingResult",
    "rolling_forecast",
    "rolling_forecasts",
]

#: The name of the project's recommended predictor, ``predict --rolling``'s default.
DEFAULT_PREDICTOR = "ar-fb-rls"
#: the earlier name of :data:`DEFAULT_PREDICTOR`
RECOMMENDED = DEFAULT_PREDICTOR
#: Earlier names of predictors -> their names now (``heavecomp predict --predictor`` takes
#: them for now, with a one-line note on stderr; :func:`make_predictor` does not).
RENAMED_PREDICTORS = {"recommended": DEFAULT_PREDICTOR}


@runtime_checkable
class Predictor(Protocol):
    """What :func:`rolling_forecast` needs of a heave predictor.

    Attributes
    ----------
    name : str
        Short name used in reports.

    Notes
    -----
    :meth:`forecast` must not change the predictor's state: several horizons may be
    asked for between two :meth:`update` calls.
    """

    name: str

    def train(self, x: np.ndarray, dt: float) -> None:
        """(Re)initialise on the training window ``x`` [m] at sample period ``dt`` [s].

        Afterwards the last sample seen is ``x[-1]``.
        """
        ...

    def update(self, sample: float) -> None:
        """Absorb the next measured sample [m] (finite)."""
        ...

    def forecast(self, steps: int) -> float:
        """The heave [m] ``steps >= 1`` samples after the last sample seen."""
        ...


def _training(x: np.ndarray, dt: float, need: int = 2) -> tuple[np.ndarray, float]:
    arr = require_finite_array("training window", x)
    if arr.ndim != 1 or arr.size < need:
        raise HeavecompInputError(
            f"training window must be 1-D with >= {need} samples, got shape {arr.shape}"
        )
    return arr, require_positive("dt [s]", dt)


class PersistencePredictor:
    """The naive forecast: the heave stays at the last measured sample."""

    name = "persistence"

    def __init__(self) -> None:
        self._last = math.nan

    def train(self, x: np.ndarray, dt: float) -> None:
        """Remember ``x[-1]`` [m]; nothing is fitted."""
        arr, _ = _training(x, dt, 1)
        self._last = float(arr[-1])

    def update(self, sample: float) -> None:
        """Remember the new sample [m]."""
        self._last = require_finite("sample", sample)

    def forecast(self, steps: int) -> float:
        """The last sample [m], whatever ``steps``."""
        return self._last


class ARPredictor:
    """The paper's AR(p) predictor (section 4.4): AIC order, LS fit, then RLS.

    Parameters
    ----------
    max_order : int
        Largest order the Akaike criterion (eq. 26-27) may choose; capped at half the
        training window (eq. 16: ``N >= 2p``).

    Notes
    -----
    :meth:`train` calls :func:`~heavecomp.predict.ar.fit_selected` with forgetting
    factor 1 (the paper's recursion); :meth:`update` is one RLS step, eq. (24)-(25);
    :meth:`forecast` is the recursive multi-step forecast of eq. (28). No mean is
    removed: buoy and MRU heave records are zero-mean displacements.
    """

    name = "ar"

    def __init__(self, max_order: int = 40) -> None:
        if isinstance(max_order, bool) or not isinstance(max_order, int) or max_order < 1:
            raise HeavecompInputError(f"max_order must be an integer >= 1, got {max_order!r}")
        self.max_order = max_order
        self._model = None

    @property
    def order(self) -> int:
        """AR order of the current model (0 before :meth:`train`)."""
        return 0 if self._model is None else self._model.order

    def train(self, x: np.ndarray, dt: float) -> None:
        """Choose the order and fit on ``x`` [m]."""
        from heavecomp.predict.ar import fit_selected

        arr, _ = _training(x, dt, 4)
        self._model = fit_selected(arr, self.max_order, forgetting=1.0)

    def update(self, sample: float) -> None:
        """One RLS update with the new sample [m]."""
        self._model.update(sample)

    def forecast(self, steps: int) -> float:
        """The eq. (28) forecast ``steps`` samples ahead [m]."""
        return float(self._model.forecast(steps)[-1])


def _modal():
    """The :mod:`heavecomp.predict.modal` module, or a one-line error if it is unusable."""
    try:
        from heavecomp.predict import modal
    except ImportError as exc:
        raise HeavecompInputError(
            f"the kalman predictor needs heavecomp.predict.modal, which cannot be imported"
            f" ({exc}); use --predictor ar or persistence"
        ) from None
    for name in ("ModalPredictor", "KalmanHeavePredictor"):
        if not hasattr(modal, name):
            raise HeavecompInputError(
                f"the kalman predictor needs heavecomp.predict.modal.{name}, which is missing;"
                " use --predictor ar or persistence"
            )
    return modal


class KalmanPredictor:
    """Kalman-filter forecast on a multi-oscillator model of the training spectrum.

    Parameters
    ----------
    n_modes : int
        Number of oscillators fitted to the spectrum of the training window.
    noise_std : float or None
        Standard deviation of the white measurement noise [m]; None: estimated from
        the spectral floor of the training window.

    Notes
    -----
    Wraps :class:`heavecomp.predict.modal.ModalPredictor` (``from_series``) and
    :class:`heavecomp.predict.modal.KalmanHeavePredictor`. After fitting, the filter
    is run through the training window so that its state is that of the last
    training sample; :meth:`forecast` is the position forecast at ``steps * dt``.

    Raises
    ------
    HeavecompInputError
        At construction, if :mod:`heavecomp.predict.modal` is not available.
    """

    name = "kalman"

    def __init__(self, n_modes: int = 10, noise_std: float | None = None) -> None:
        self._mod = _modal()
        self.n_modes = n_modes
        self.noise_std = None if noise_std is None else require_nonnegative(
            "noise_std [m]", noise_std)
        self._kf = None
        self._dt = math.nan

    def train(self, x: np.ndarray, dt: float) -> None:
        """Fit the modes on ``x`` [m] and filter through it."""
        arr, dt = _training(x, dt, 8)
        pred = self._mod.ModalPredictor.from_series(arr, dt, noise_std=self.noise_std,
                                                    n_modes=self.n_modes)
        kf = self._mod.KalmanHeavePredictor(pred)
        if hasattr(pred, "filter") and hasattr(kf, "reset"):
            kf.reset(pred.filter(arr)[-1])  # the state after the last training sample (fast)
        else:  # pragma: no cover - the documented minimal API only
            for v in arr:
                kf.step(float(v))
        self._kf, self._dt = kf, dt

    def update(self, sample: float) -> None:
        """One Kalman step with the new sample [m]."""
        self._kf.step(sample)

    def forecast(self, steps: int) -> float:
        """Position forecast ``steps * dt`` ahead [m]."""
        return self._kf.predict(steps * self._dt)[0]


class ForwardBackwardARPredictor:
    """Forward-backward least-squares AR(p) with exponential forgetting, then RLS.

    Parameters
    ----------
    order : int
        AR order ``p`` (default 50), fixed (no order criterion); capped at half the
        training window (``N >= 2p``). If the training window makes the regressor
        matrix singular (noise-free, very smooth data) the next lower order is
        tried, down to 1.
    memory_s : float or None
        Time constant ``T`` of the exponential forgetting [s] (default 300 s): at
        sample period ``dt`` the forgetting factor is ``lambda = exp(-dt / T)``, so
        an equation ``T`` seconds old weighs ``1/e``. None: no forgetting
        (``lambda = 1``).
    backward : bool
        Also fit the backward prediction equations (default True); False with
        ``memory_s=None`` is the paper's RLS-AR at a fixed order.

    Notes
    -----
    :meth:`train` is :meth:`heavecomp.predict.forward_backward.ForwardBackwardAR.from_batch`
    on the training window (the exact weighted least-squares fit); :meth:`update`
    absorbs the forward and the backward equation of the new sample by two RLS steps;
    :meth:`forecast` is the recursive multi-step forecast of eq. (28). No mean is
    removed. The default setting was chosen on the first hour (9000 samples) of the
    Spotter record, from a grid of orders (eq. (27) up to 40, or fixed 40 to 60),
    memories (150 s to 2400 s, or none), with and without the backward equations and
    with iterated or direct multi-step forecasts, as the one with the lowest
    worst-horizon (0.5, 1, 2 s) ratio of its RMS error to that of
    :class:`ARPredictor`; it was then frozen for all records, horizons and sample rates.
    """

    name = "ar-fb-rls"

    def __init__(self, order: int = 50, memory_s: float | None = 300.0,
                 backward: bool = True) -> None:
        if isinstance(order, bool) or not isinstance(order, int) or order < 1:
            raise HeavecompInputError(f"order must be an integer >= 1, got {order!r}")
        self.order_max = order
        self.memory_s = None if memory_s is None else require_positive("memory [s]", memory_s)
        self.backward = bool(backward)
        self._model = None

    @property
    def order(self) -> int:
        """AR order of the current model (0 before :meth:`train`)."""
        return 0 if self._model is None else self._model.order

    def forgetting(self, dt: float) -> float:
        """The forgetting factor ``exp(-dt / memory_s)`` at sample period ``dt`` [s]."""
        dt = require_positive("dt [s]", dt)
        return 1.0 if self.memory_s is None else math.exp(-dt / self.memory_s)

    def train(self, x: np.ndarray, dt: float) -> None:
        """Fit on the training window ``x`` [m] sampled every ``dt`` [s]."""
        from heavecomp.predict.forward_backward import ForwardBackwardAR

        arr, dt = _training(x, dt, 4)
        lam = self.forgetting(dt)
        p = min(self.order_max, arr.size // 2)
        while True:
            try:
                self._model = ForwardBackwardAR.from_batch(arr, p, lam, self.backward)
                return
            except HeavecompInputError:
                if p == 1:
                    raise
                p -= 1

    def update(self, sample: float) -> None:
        """Absorb the new sample [m]: one forward and one backward RLS step."""
        self._model.update(sample)

    def forecast(self, steps: int) -> float:
        """The eq. (28) forecast ``steps`` samples ahead [m]."""
        return float(self._model.forecast(steps)[-1])


#: Registry: name -> factory of a fresh, untrained predictor (the project's recommended
#: one: :data:`DEFAULT_PREDICTOR`).
PREDICTORS: dict[str, Callable[[], Predictor]] = {
    "persistence": PersistencePredictor,
    "ar": ARPredictor,
    "kalman": KalmanPredictor,
    "ar-fb-rls": ForwardBackwardARPredictor,
}


def make_predictor(name: str) -> Predictor:
    """A fresh predictor from :data:`PREDICTORS` by name.

    Raises
    ------
    HeavecompInputError
        Unknown name (an earlier name is refused with its name now), or a predictor
        whose implementation is not available.
    """
    if name in RENAMED_PREDICTORS:
        raise HeavecompInputError(
            f"predictor {name!r} is now called {RENAMED_PREDICTORS[name]!r}")
    require_choice("predictor", name, PREDICTORS)
    return PREDICTORS[name]()


def horizon_steps(horizon_s: float, dt: float) -> int:
    """Forecast horizon in samples: ``round(horizon_s / dt)``, half up, at least 1.

    Parameters
    ----------
    horizon_s : float
        Requested horizon [s], > 0.
    dt : float
        Sample period [s], > 0.

    Returns
    -------
    int
        ``h >= 1``; the horizon actually used is ``h * dt`` [s]. A ratio within
        ``1e-9`` of a half integer rounds up (``1 s / 0.4 s = 2.5 -> 3``).
    """
    ratio = require_positive("horizon [s]", horizon_s) / require_positive("dt [s]", dt)
    return max(1, math.floor(ratio + 0.5 + 1e-9))


@dataclass(frozen=True, eq=False)
class RollingResult:
    """The score of one predictor at one horizon on one record.

    Attributes
    ----------
    predictor : str
        Predictor name (as asked for, e.g. ``ar-fb-rls``).
    horizon_s : float
        Requested horizon [s].
    horizon_used_s : float
        Horizon actually used, ``steps * dt`` [s].
    steps : int
        Horizon in samples, ``h``.
    dt : float
        Sample period of the record [s].
    samples : int
        Number of scored (forecast, truth) pairs.
    gaps : int
        Gaps of the record (:attr:`heavecomp.io.HeaveRecord.gaps`).
    segments : tuple of (int, int)
        Clean segments used, as ``(start, stop)`` indices into the record.
    refits : int
        Number of trainings (one per segment plus the periodic re-trainings).
    train_s, refit_s : float
        Training window and re-training interval [s].
    error_pct : float
        ``100 sum|f - z| / sum|z|`` [%], the measure of the paper's Fig. 4.
    rms_error_m : float
        ``sqrt(mean((f - z)^2))`` [m].
    forecast, truth : numpy.ndarray or None
        The scored pairs [m] (only if asked for).
    index : numpy.ndarray or None
        Record index of each ``truth`` sample (only if asked for).
    """

    predictor: str
    horizon_s: float
    horizon_used_s: float
    steps: int
    dt: float
    samples: int
    gaps: int
    segments: tuple[tuple[int, int], ...]
    refits: int
    train_s: float
    refit_s: float
    error_pct: float
    rms_error_m: float
    forecast: np.ndarray | None = None
    truth: np.ndarray | None = None
    index: np.ndarray | None = None

    def as_dict(self) -> dict[str, object]:
        """The scalars as a JSON-ready dict (arrays left out)."""
        return {
            "predictor": self.predictor, "horizon_s": self.horizon_s,
            "horizon_used_s": self.horizon_used_s, "steps": self.steps,
            "sample_period_s": self.dt, "samples": self.samples, "gaps": self.gaps,
            "segments_used": len(self.segments), "refits": self.refits,
            "train_s": self.train_s, "refit_s": self.refit_s,
            "error_pct": self.error_pct, "rms_error_m": self.rms_error_m,
        }


def _factory(predictor_factory: Callable[[], Predictor] | str) -> tuple[Callable[[], Predictor],
                                                                        str | None]:
    if isinstance(predictor_factory, str):
        require_choice("predictor", predictor_factory, PREDICTORS)
        return PREDICTORS[predictor_factory], predictor_factory
    if not callable(predictor_factory):
        raise HeavecompInputError("predictor_factory must be a predictor name or a callable")
    return predictor_factory, None


def rolling_forecasts(
    record: HeaveRecord,
    predictor_factory: Callable[[], Predictor] | str,
    horizons_s: Sequence[float],
    train_s: float = 100.0,
    refit_s: float = 600.0,
    *,
    min_eval_s: float = 180.0,
    keep_arrays: bool = False,
) -> tuple[RollingResult, ...]:
    """:func:`rolling_forecast` at several horizons in one walk (same results, faster).

    Parameters
    ----------
    record, predictor_factory, train_s, refit_s, min_eval_s, keep_arrays
        As :func:`rolling_forecast`.
    horizons_s : sequence of float
        Requested horizons [s], each > 0.

    Returns
    -------
    tuple of RollingResult
        One per horizon, in the order given.
    """
    factory, label = _factory(predictor_factory)
    dt = record.dt
    train_s = require_positive("train [s]", train_s)
    refit_s = require_positive("refit [s]", refit_s)
    min_eval_s = require_nonnegative("min_eval [s]", min_eval_s)
    if len(horizons_s) == 0:
        raise HeavecompInputError("give at least one horizon")
    steps = [horizon_steps(h, dt) for h in horizons_s]
    n_train = int(round(train_s / dt))
    if n_train < 8:
        raise HeavecompInputError(
            f"train [s] = {train_s:g} s gives only {n_train} samples at dt = {dt:g} s; need >= 8"
        )
    n_refit = max(1, int(round(refit_s / dt)))
    need_s = n_train * dt + max(min_eval_s, max(steps) * dt + dt)
    segs = record.segments(need_s)
    if not segs:
        raise HeavecompInputError(
            f"{record.source or 'record'}: no clean run of at least train + {min_eval_s:g} s"
            f" = {need_s:.1f} s ({record.gaps} gap(s) of NaN/missing samples or time jumps;"
            f" longest clean run {record.longest_segment_s():.1f} s); shorten --train"
        )
    z = record.z
    h_min = min(steps)
    fc: list[list[float]] = [[] for _ in steps]
    tr: list[list[float]] = [[] for _ in steps]
    ix: list[list[int]] = [[] for _ in steps]
    name = label
    refits = 0
    for a, b in segs:
        pred = factory()
        if name is None:
            name = str(getattr(pred, "name", type(pred).__name__))
        j = a + n_train - 1  # index of the last sample seen
        pred.train(np.array(z[a : j + 1]), dt)
        refits += 1
        since = 0
        while j + h_min < b:
            if since >= n_refit:
                pred = factory()
                pred.train(np.array(z[j - n_train + 1 : j + 1]), dt)
                refits += 1
                since = 0
            for k, h in enumerate(steps):
                if j + h < b:
                    truth = z[j + h]
                    if not math.isnan(truth):
                        fc[k].append(float(pred.forecast(h)))
                        tr[k].append(float(truth))
                        ix[k].append(j + h)
            if j + 1 < b:
                pred.update(float(z[j + 1]))
            j += 1
            since += 1
    out = []
    for k, (h_req, h) in enumerate(zip(horizons_s, steps, strict=True)):
        f, t = np.array(fc[k]), np.array(tr[k])
        if f.size == 0:  # pragma: no cover - the segment length guarantees pairs
            raise HeavecompInputError("no forecast could be scored")
        err = f - t
        den = float(np.sum(np.abs(t)))
        out.append(RollingResult(
            predictor=str(name), horizon_s=float(h_req), horizon_used_s=h * dt, steps=h, dt=dt,
            samples=int(f.size), gaps=record.gaps, segments=tuple(segs), refits=refits,
            train_s=train_s, refit_s=refit_s,
            error_pct=100.0 * float(np.sum(np.abs(err))) / den if den > 0 else math.inf,
            rms_error_m=float(np.sqrt(np.mean(err**2))),
            forecast=f if keep_arrays else None, truth=t if keep_arrays else None,
            index=np.array(ix[k], dtype=np.int64) if keep_arrays else None,
        ))
    return tuple(out)


def rolling_forecast(
    record: HeaveRecord,
    predictor_factory: Callable[[], Predictor] | str,
    horizon_s: float,
    train_s: float = 100.0,
    refit_s: float = 600.0,
    *,
    min_eval_s: float = 180.0,
    keep_arrays: bool = False,
) -> RollingResult:
    """Walk-forward evaluation of a predictor on a measured record.

    Parameters
    ----------
    record : HeaveRecord
        The measured heave (:func:`heavecomp.io.read_record`).
    predictor_factory : callable or str
        Makes a fresh, untrained :class:`Predictor` (e.g. ``ARPredictor`` or
        ``lambda: ARPredictor(20)``), or a name from :data:`PREDICTORS`.
    horizon_s : float
        Requested forecast horizon [s]; the horizon used is ``h * dt`` with
        ``h = horizon_steps(horizon_s, dt)`` (rounded half up, at least 1 sample).
    train_s : float
        Training window [s] (default 100 s, the paper's).
    refit_s : float
        Every ``refit_s`` [s] a fresh predictor is trained on the last ``train_s``
        seconds (every predictor alike; persistence has nothing to fit).
    min_eval_s : float
        A clean segment is used only if it lasts at least ``train_s + min_eval_s``
        [s] (default 3 minutes of scoring).
    keep_arrays : bool
        Keep the scored forecasts, truths and their indices in the result.

    Returns
    -------
    RollingResult

    Raises
    ------
    HeavecompInputError
        Bad parameters, or no clean segment long enough.

    Notes
    -----
    In each segment ``[a, b)``: train on ``z[a : a + n_train]``; then, with ``j`` the
    last sample seen, forecast ``z[j + h]``, score it against the measurement, and
    update with ``z[j + 1]``; ``j += 1``; until ``j + h`` leaves the segment. The
    predictor never sees a sample later than ``j`` when it forecasts ``j + h``.
    """
    return rolling_forecasts(record, predictor_factory, [horizon_s], train_s, refit_s,
                             min_eval_s=min_eval_s, keep_arrays=keep_arrays)[0]
