"""What a run is made of: scenario, drive, model, tuned gains, tip motion; and its traces."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from heavecomp._diskcache import disk_memo
from heavecomp._threads import one_blas_thread
from heavecomp._validation import HeavecompInputError
from heavecomp.caches import CACHES
from heavecomp.control.ahc import AHCController, controller_config
from heavecomp.control.pid import PIDGains
from heavecomp.control.reference import ARHeavePredictor
from heavecomp.control.tuning import TuningReport, tune_pid
from heavecomp.controllers import ARReference, ControllerSpec
from heavecomp.delay import DeadTime
from heavecomp.hydraulics import HydraulicWinch
from heavecomp.metrics import RunMetrics
from heavecomp.plant import DiscreteDrive, Plant
from heavecomp.scenarios import Scenario
from heavecomp.simulation.signals import TipMotion, tip_motion, wiener_preview

if TYPE_CHECKING:
    from heavecomp.control.compiled import CompiledController
    from heavecomp.predict.modal import ModalPredictor

__all__ = ["RunSetup", "Traces", "prepare", "tuned", "robust_tuning", "metrics_of", "plant_of",
           "SPEED_LIMIT", "STROKE_GUARD"]


@CACHES.memo("drive", maxsize=32)
def _drive(winch: HydraulicWinch, delay: float, dt: float) -> DiscreteDrive:
    return DiscreteDrive.build(winch, DeadTime(delay, dt))


def plant_of(scenario: Scenario) -> Plant:
    """The true drive of ``scenario`` (:class:`heavecomp.plant.Plant`; one per drive)."""
    return _plant(scenario.winch, scenario.delay, scenario.dt, scenario.plant,
                  scenario.plant_step, scenario.end_stop)


@CACHES.memo("plant", maxsize=32)
def _plant(winch: HydraulicWinch, delay: float, dt: float, kind: str, max_step: float,
           end_stop: bool) -> Plant:
    return Plant(winch, DeadTime(delay, dt), kind=kind, max_step=max_step, end_stop=end_stop)


_DESIGN = ("heavecomp.control.tuning", "heavecomp.control._tuning_kernel",
           "heavecomp.control.margins", "heavecomp.control.pid", "heavecomp.simulation.setup",
           "heavecomp.plant", "heavecomp.hydraulics", "heavecomp.delay", "heavecomp.valve")


@CACHES.memo("tuned", maxsize=32)
@disk_memo("tuned", _DESIGN)
def tuned(winch: HydraulicWinch, delay: float, dt: float, speed: bool, smith: bool) -> TuningReport:
    """PID gains by the section-4.2 procedure for this loop (cached: ``"tuned"``)."""
    with one_blas_thread():
        return tune_pid(_drive(winch, delay, dt), speed, with_delay=not smith)


#: Slowest worst-case decay a robust detuning may leave [1/s]: residuals mopped up within
#: about 10 s (a wave group). A design rule of the loop analysis, set before any run; its
#: effect was checked on held-out seeds 5-9 only (NOTES.md, session 4).
MIN_ROBUST_DECAY = 0.1

#: Model-error sets tried, widest first (+-40 % to 0 % in tau, omega_h and valve gain).
ROBUST_SPREADS = (0.4, 0.3, 0.2, 0.1, 0.0)


@CACHES.memo("robust_tuning", maxsize=32)
@disk_memo("robust_tuning", _DESIGN)
def robust_tuning(winch: HydraulicWinch, delay: float, dt: float, speed: bool) -> TuningReport:
    """The Smith-loop tuning of :func:`tuned`, detuned for robustness (cached: ``"robust_tuning"``).

    For each model-error set of :data:`ROBUST_SPREADS`, widest first, the most robust
    detuning (:func:`heavecomp.control.margins.robust_gains`) and its worst-case decay
    rate sigma; the widest set whose sigma reaches :data:`MIN_ROBUST_DECAY` is used. (A
    detuning that is merely stable for +-40 % can be one that decays over minutes: in
    displacement mode at 0.5 s it scaled K_P by 0.04, sigma 0.005 1/s, and cost 2.6-4.4
    points of Pc on held-out seeds.) Where no set reaches it (long dead times), the widest
    set that some detuning keeps stable is used; the log says which.
    """
    from dataclasses import replace

    from heavecomp.control.margins import robust_gains

    base = tuned(winch, delay, dt, speed, True)
    stable = None
    with one_blas_thread():
        for spread in ROBUST_SPREADS:
            gains, alpha, sigma = robust_gains(_drive(winch, delay, dt), base.gains, speed,
                                               spread)
            if sigma > 0.0 and stable is None:
                stable = (spread, gains, alpha, sigma)
            if sigma >= MIN_ROBUST_DECAY:
                break
        else:
            if stable is not None:
                spread, gains, alpha, sigma = stable
    note = (
        f"robust detuning: K_P and K_P/T_I scaled by {alpha:.3g}, the most robust of the"
        f" grid to +-{spread:.0%} errors in tau, omega_h and gain (worst decay rate"
        f" {sigma:.3g} 1/s; the widest error set whose rate reaches"
        f" {MIN_ROBUST_DECAY:g} 1/s)"
    )
    return replace(base, gains=gains, log=(*base.log, note))


#: bits of :attr:`Traces.flags` set by the controller (the plant's are
#: :data:`heavecomp.plant.RELIEF`, ``END_STOP``, ``SPOOL_SATURATION``: 1, 2, 4)
SPEED_LIMIT, STROKE_GUARD = 8, 16
#: the bit of a period the controller spent in its fail-safe after a fault
#: (:mod:`heavecomp.control.health`), and of one the operator's speed was limited
FAULT, OPERATOR_LIMITED = 32, 64
LIMIT_BITS = 1 | 2 | 4 | SPEED_LIMIT | STROKE_GUARD  # the physical and controller limits


@dataclass
class Traces:
    """Full-rate traces of one run (SI units), sampled at the controller period.

    Attributes
    ----------
    dt : float
        Sample period [s].
    y, v : np.ndarray
        Winch compensation displacement [m] and speed [m/s].
    u : np.ndarray
        Spool command [-].
    p : np.ndarray
        Load pressure [Pa].
    flags : np.ndarray
        Limits that acted from each sample to the next (uint8 bits): relief valve 1,
        end stop 2, spool saturation 4 (the plant, at its sub-steps), speed limit 8,
        stroke guard 16 (the controller clipped its command), fault 32 (the
        controller's fail-safe after a fault) and operator limited 64.
    p_peak, v_peak : np.ndarray
        Largest |load pressure| [Pa] and |hook compensation speed| [m/s] over the
        plant's sub-steps from each sample to the next.
    ar_order : int
        AR order chosen by AIC (0 if no AR).
    operator_speed : float
        The operator's hoisting speed as delivered, after the operator-priority
        limit (:mod:`heavecomp.control.operator`) [m/s].
    """

    dt: float
    y: np.ndarray
    v: np.ndarray
    u: np.ndarray
    p: np.ndarray
    flags: np.ndarray
    p_peak: np.ndarray
    v_peak: np.ndarray
    ar_order: int = 0
    operator_speed: float = 0.0

    @classmethod
    def empty(cls, n: int, dt: float) -> Traces:
        """Zeroed traces for ``n`` samples."""
        z = np.zeros
        return cls(dt, z(n), z(n), z(n), z(n), np.zeros(n, dtype=np.uint8), z(n), z(n))

    @property
    def limited(self) -> np.ndarray:
        """True where any limit acted (:attr:`flags`' limit bits 1-16 not 0)."""
        return (self.flags & LIMIT_BITS) != 0

    @property
    def t(self) -> np.ndarray:
        """Sample times [s]."""
        return np.arange(len(self.y)) * self.dt


@dataclass
class RunSetup:
    """Everything prepared for one run of ``config`` on ``scenario``.

    ``config`` is the spec that runs: where the requested one's Kalman model cannot be
    fitted to the training samples, :func:`prepare` replaces its reference by the
    fallback (:data:`heavecomp.controllers.FALLBACK_RULE`) and ``fallback`` says so
    (``"<from> -> <to>: <reason>"``, None otherwise); ``modal`` is the Kalman model
    fitted there (None without one), handed to every controller the setup builds.
    """

    scenario: Scenario
    config: ControllerSpec
    drive: DiscreteDrive
    model: DiscreteDrive
    tuning: TuningReport
    motion: TipMotion | None
    plant: Plant
    _op: tuple[float, float] = field(default=(0.0, 0.0))
    modal: ModalPredictor | None = None
    fallback: str | None = None

    @property
    def gains(self) -> PIDGains:
        """PID gains in use."""
        return self.tuning.gains

    @property
    def n(self) -> int:
        """Number of controller samples, t = 0 .. t_end [-]."""
        return int(round(self.scenario.t_end / self.scenario.dt)) + 1

    @property
    def k_off(self) -> int:
        """Sample index at which compensation is switched off (n if never) [-]."""
        t_off = self.scenario.t_off
        return self.n if t_off is None else int(round(t_off / self.scenario.dt))

    @property
    def k_on(self) -> int:
        """Sample index at which compensation is switched on [-]."""
        return int(round(self.scenario.t_on / self.scenario.dt))

    def operator(self, t: float, speed: float | None = None) -> tuple[float, float]:
        """Operator's commanded hook travel [m] and speed [m/s] at ``t``, at ``speed``
        [m/s] (default: the scenario's, as requested)."""
        s = self.scenario
        speed = s.operator_speed if speed is None else speed
        if t < s.t_on or speed == 0.0:
            return 0.0, 0.0
        return speed * (t - s.t_on), speed

    def operator_limit(self, z_train: np.ndarray) -> tuple[float, bool]:
        """The operator's speed as delivered [m/s] and whether the operator-priority rule
        cut it (:mod:`heavecomp.control.operator`), from the MRU's training samples."""
        from heavecomp.control.ahc import SPEED_MARGIN
        from heavecomp.control.operator import compensation_speed, operator_speed

        s = self.scenario
        if s.operator_speed == 0.0:
            return 0.0, False
        v_limit = (1.0 - SPEED_MARGIN) * self.plant.winch.spec.max_speed
        return operator_speed(s.operator_speed, v_limit,
                              compensation_speed(z_train, s.dt, s.noise_std))

    def new_ar(self) -> ARHeavePredictor | None:
        """A fresh AR predictor if the controller uses one."""
        source = self.config.reference
        if not isinstance(source, ARReference):
            return None
        # forecasts as far as the controller reads them: tau + the MRU's latency (the
        # predictor adds 3 AR steps, more than the block offset and the central difference)
        return ARHeavePredictor(
            self.scenario.dt, decimation=source.decimation, max_order=source.max_order,
            max_horizon=self.model.dead_time.delay + self.scenario.mru_latency,
        )

    def new_controller(self) -> AHCController:
        """A fresh controller object for this run."""
        return AHCController(
            self.config, self.model, self.gains, self.scenario.speed_mode, ar=self.new_ar(),
            modal=self.modal, mru_latency=self.scenario.mru_latency,
        )

    def new_compiled_controller(self) -> CompiledController:
        """A fresh compiled controller (:mod:`heavecomp.control.compiled`) for this run."""
        from heavecomp.control.compiled import CompiledController

        return CompiledController.from_controller(self.new_controller())


def prepare(
    scenario: Scenario,
    controller: str | ControllerSpec,
    model: DiscreteDrive | None = None,
    *,
    with_motion: bool = True,
    motion: TipMotion | None = None,
) -> RunSetup:
    """Build the :class:`RunSetup` for ``controller`` on ``scenario``.

    Parameters
    ----------
    scenario : Scenario
        The run.
    controller : str or ControllerSpec
        A name from :data:`heavecomp.controllers.CONTROLLERS`, or a specification of
        your own (a :class:`heavecomp.controllers.ControllerSpec`).
    model : DiscreteDrive or None
        The controller's internal model; default: the true drive (perfect model).
    with_motion : bool
        Synthesise the whole crane-tip motion (False: ``motion`` is None, for runs
        fed piece by piece, :func:`heavecomp.simulation.stream.simulate_long`).
    motion : TipMotion or None
        A given crane-tip motion (a measured record,
        :func:`heavecomp.simulation.measured.record_motion`) instead of the synthetic
        sea's; it must have the run's number of samples.
    """
    config = controller_config(controller)
    drive = _drive(scenario.winch, scenario.delay, scenario.dt)
    model = drive if model is None else model
    tuning = tuned(scenario.winch, scenario.delay, scenario.dt, scenario.speed_mode, config.smith)
    if config.robust:
        tuning = robust_tuning(scenario.winch, scenario.delay, scenario.dt, scenario.speed_mode)
    n = int(round(scenario.t_end / scenario.dt)) + 1
    preview = model.dead_time.delay  # the oracle's look-ahead, AHCController.horizon
    plant = plant_of(scenario)
    if not with_motion:
        return RunSetup(scenario, config, drive, model, tuning, None, plant)
    if motion is not None:
        if config.reference.needs_sea:
            raise HeavecompInputError(
                f"controller {config.name!r} forecasts with the true spectrum of a synthetic"
                " sea; a measured record has none: choose another controller")
        if motion.z.shape[0] != n or not math.isclose(motion.dt, scenario.dt):
            raise HeavecompInputError(
                f"the motion has {motion.z.shape[0]} samples at {motion.dt:g} s; the run needs"
                f" {n} at {scenario.dt:g} s")
        if scenario.fault is not None:
            from heavecomp.simulation.faults import FaultInjector

            z_meas = FaultInjector(scenario.fault, scenario.dt).apply(motion.z_meas, 0)
            motion = dataclasses.replace(motion, z_meas=z_meas)
        return _fit_kalman(RunSetup(scenario, config, drive, model, tuning, motion, plant))
    motion = tip_motion(
        scenario.sea, scenario.seed, scenario.dt, n, scenario.noise_std, preview, scenario.vessel,
        scenario.mru_latency,
    )
    if config.reference.needs_sea:  # the Wiener forecasts take the oracle's place
        motion = wiener_preview(scenario.sea, scenario.vessel, motion, scenario.noise_std)
    if scenario.fault is not None:  # the MRU's output as a faulty sensor sends it
        from heavecomp.simulation.faults import FaultInjector

        z_meas = FaultInjector(scenario.fault, scenario.dt).apply(motion.z_meas, 0)
        motion = dataclasses.replace(motion, z_meas=z_meas)
    return _fit_kalman(RunSetup(scenario, config, drive, model, tuning, motion, plant))


def _fit_kalman(setup: RunSetup) -> RunSetup:
    """Train ``setup``'s controller (if it fits a Kalman model in this mode) on the training
    samples once, as it trains at engagement; where the data support no model, the
    setup runs the fallback's spec instead (:meth:`AHCController.engage`), so that
    ``setup.config`` is the spec that runs and every controller built from it agrees."""
    sc = setup.scenario
    if not setup.config.uses_kalman(sc.speed_mode):
        return setup
    probe = setup.new_compiled_controller()  # the controller's own gate and training
    probe.observe_many(setup.motion.z_meas[:setup.k_on])
    probe.engage(sc.t_on)
    py = probe._py
    if py.fallback is None:
        setup.modal = py.modal  # fitted once: the run's controllers take it
    else:
        setup.config, setup.fallback = py.config, py.fallback
    return setup


def metrics_of(setup: RunSetup, tr: Traces, information_limit: bool = True) -> RunMetrics:
    """AHC-Bench metrics of traces ``tr`` over the metric window.

    The same computation as a long run's, fed the whole run at once
    (:class:`heavecomp.simulation.stream.MetricSums`).
    """
    from heavecomp.simulation.stream import MetricSums

    sums = MetricSums(setup, information_limit)
    sums.operator_speed = tr.operator_speed
    sums.add(0, tr, setup.motion)
    return sums.metrics()
