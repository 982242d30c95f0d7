"""What a run is made of: scenario, model, tuned gains, tip motion; and its traces.

The controllers are built from the scenario's system (:mod:`heavecomp.control.build`);
:func:`prepare` adds what a run needs beyond them: the crane-tip motion (synthesised, or
a measured record), the MRU fault, the Kalman model fitted once on the training samples.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from heavecomp._validation import HeavecompInputError
from heavecomp.control.ahc import AHCController, controller_config
from heavecomp.control.build import build_controller, controller_tuning
from heavecomp.control.pid import PIDGains
from heavecomp.control.tuning import TuningReport
from heavecomp.controllers import ControllerSpec
from heavecomp.plant import DiscreteDrive, Plant
from heavecomp.scenarios import Scenario
from heavecomp.simulation.signals import TipMotion, tip_motion, wiener_preview
from heavecomp.simulation.traces import (  # noqa: F401  (re-exported)
    FAULT,
    LIMIT_BITS,
    OPERATOR_LIMITED,
    SPEED_LIMIT,
    STROKE_GUARD,
    Traces,
)

if TYPE_CHECKING:
    from heavecomp.control.compiled import CompiledController
    from heavecomp.predict.modal import ModalPredictor

__all__ = ["RunSetup", "Traces", "prepare", "SPEED_LIMIT", "STROKE_GUARD",
           "FAULT", "OPERATOR_LIMITED"]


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
        return int(round(self.scenario.t_end / self.scenario.system.dt)) + 1

    @property
    def k_off(self) -> int:
        """Sample index at which compensation is switched off (n if never) [-]."""
        t_off = self.scenario.t_off
        return self.n if t_off is None else int(round(t_off / self.scenario.system.dt))

    @property
    def k_on(self) -> int:
        """Sample index at which compensation is switched on [-]."""
        return int(round(self.scenario.t_on / self.scenario.system.dt))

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
                              compensation_speed(z_train, s.system.dt, s.system.mru.noise_std))

    def new_controller(self) -> AHCController:
        """A fresh controller object for this run
        (:func:`heavecomp.control.build.build_controller`)."""
        s = self.scenario
        return build_controller(s.system, self.config, s.mode, model=self.model,
                                modal=self.modal, tuning=self.tuning)

    def new_compiled_controller(self) -> CompiledController:
        """A fresh compiled controller (:mod:`heavecomp.control.compiled`) for this run."""
        s = self.scenario
        return build_controller(s.system, self.config, s.mode, model=self.model,
                                modal=self.modal, tuning=self.tuning, compiled=True)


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
    system = scenario.system
    drive = system.drive()
    model = drive if model is None else model
    tuning = controller_tuning(system, config, scenario.speed_mode)
    n = int(round(scenario.t_end / system.dt)) + 1
    preview = model.dead_time.delay  # the oracle's look-ahead, AHCController.horizon
    plant = system.plant()
    if not with_motion:
        return RunSetup(scenario, config, drive, model, tuning, None, plant)
    if motion is not None:
        if config.reference.needs_sea:
            raise HeavecompInputError(
                f"controller {config.name!r} forecasts with the true spectrum of a synthetic"
                " sea; a measured record has none: choose another controller")
        if motion.z.shape[0] != n or not math.isclose(motion.dt, system.dt):
            raise HeavecompInputError(
                f"the motion has {motion.z.shape[0]} samples at {motion.dt:g} s; the run needs"
                f" {n} at {system.dt:g} s")
        if scenario.fault is not None:
            from heavecomp.simulation.faults import FaultInjector

            z_meas = FaultInjector(scenario.fault, system.dt).apply(motion.z_meas, 0)
            motion = dataclasses.replace(motion, z_meas=z_meas)
        return _fit_kalman(RunSetup(scenario, config, drive, model, tuning, motion, plant))
    motion = tip_motion(
        scenario.sea, scenario.seed, system.dt, n, system.mru.white_noise, preview,
        system.vessel, system.mru.latency, instrument=system.mru.inertial(system.dt),
    )
    if config.reference.needs_sea:  # the Wiener forecasts take the oracle's place
        motion = wiener_preview(scenario.sea, system.vessel, motion, system.mru.white_noise,
                                system.mru.inertial(system.dt))
    if scenario.fault is not None:  # the MRU's output as a faulty sensor sends it
        from heavecomp.simulation.faults import FaultInjector

        z_meas = FaultInjector(scenario.fault, system.dt).apply(motion.z_meas, 0)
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
