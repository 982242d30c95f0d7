"""Controllers built from a system: the drive model, the tuning, the robust tuning.

:func:`build_controller` makes a fresh controller for a :class:`heavecomp.system.System`
from a :class:`heavecomp.controllers.ControllerSpec` (or a preset's name) and a
compensation mode: its internal model is the system's drive with the loop's dead time
(:meth:`System.drive`), its gains come from the section-4.2 tuning (:func:`tuned`,
detuned for robustness where the spec asks, :func:`robust_tuning`), its predictors
forecast the dead time plus the MRU's latency ahead. Nothing about a sea is needed:
the predictors learn from the MRU samples the controller observes before it engages
(the Kalman model is fitted then, unless one is handed in). The simulation
(:func:`heavecomp.simulation.prepare`), the live loop, the operability studies
and the benchmarks all build their controllers here.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

from heavecomp._diskcache import disk_memo
from heavecomp._threads import one_blas_thread
from heavecomp._validation import require_choice
from heavecomp.caches import CACHES
from heavecomp.control.ahc import AHCController
from heavecomp.control.reference import ARHeavePredictor
from heavecomp.control.tuning import TuningReport, tune_pid
from heavecomp.controllers import ARReference, ControllerSpec, controller_config
from heavecomp.hydraulics import HydraulicWinch
from heavecomp.plant import drive_of
from heavecomp.system import System

if TYPE_CHECKING:
    from heavecomp.control.compiled import CompiledController
    from heavecomp.plant import DiscreteDrive
    from heavecomp.predict.modal import ModalPredictor

__all__ = ["build_controller", "controller_tuning", "tuned", "robust_tuning",
           "MIN_ROBUST_DECAY", "ROBUST_SPREADS", "MODES"]

MODES = ("speed", "displacement")

_DESIGN = ("heavecomp.control.tuning", "heavecomp.control._tuning_kernel",
           "heavecomp.control.margins", "heavecomp.control.pid", "heavecomp.control.build",
           "heavecomp.plant", "heavecomp.hydraulics", "heavecomp.delay", "heavecomp.valve")


@CACHES.memo("tuned", maxsize=32)
@disk_memo("tuned", _DESIGN)
def tuned(winch: HydraulicWinch, delay: float, dt: float, speed: bool, smith: bool) -> TuningReport:
    """PID gains by the section-4.2 procedure for this loop (cached: ``"tuned"``)."""
    with one_blas_thread():
        return tune_pid(drive_of(winch, delay, dt), speed, with_delay=not smith)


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
    from heavecomp.control.margins import robust_gains

    base = tuned(winch, delay, dt, speed, True)
    stable = None
    with one_blas_thread():
        for spread in ROBUST_SPREADS:
            gains, alpha, sigma = robust_gains(drive_of(winch, delay, dt), base.gains, speed,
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


def controller_tuning(system: System, spec: ControllerSpec, speed: bool) -> TuningReport:
    """The tuning ``spec`` runs with on ``system`` in speed (or displacement) mode."""
    if spec.robust:
        return robust_tuning(system.winch, system.delay, system.dt, speed)
    return tuned(system.winch, system.delay, system.dt, speed, spec.smith)


def _ar(system: System, spec: ControllerSpec, model: DiscreteDrive) -> ARHeavePredictor | None:
    """A fresh AR predictor if ``spec`` uses one: forecasts as far as the controller reads
    them, the model's dead time plus the MRU's latency (the predictor adds 3 AR steps,
    more than the block offset and the central difference)."""
    source = spec.reference
    if not isinstance(source, ARReference):
        return None
    return ARHeavePredictor(system.dt, decimation=source.decimation,
                            max_order=source.max_order,
                            max_horizon=model.dead_time.delay + system.mru.latency)


def build_controller(
    system: System,
    spec: str | ControllerSpec,
    mode: str,
    *,
    compiled: bool = False,
    model: DiscreteDrive | None = None,
    modal: ModalPredictor | None = None,
    tuning: TuningReport | None = None,
    simulation: bool = False,
) -> AHCController | CompiledController:
    """A fresh (untrained) controller for ``system``.

    Parameters
    ----------
    system : System
        The compensated crane: drive, MRU, dead time, period.
    spec : str or ControllerSpec
        A preset's name (:data:`heavecomp.controllers.CONTROLLERS`) or a specification.
    mode : str
        "speed" or "displacement" compensation.
    compiled : bool
        A :class:`~heavecomp.control.compiled.CompiledController` (one compiled call
        per period, for a real winch and the engine) instead of the readable
        :class:`~heavecomp.control.ahc.AHCController`.
    model : DiscreteDrive or None
        The controller's internal model (None: the system's drive, a perfect model).
    modal : ModalPredictor or None
        A Kalman model already fitted to the training samples (None: fitted at engage).
    tuning : TuningReport or None
        The gains (None: :func:`controller_tuning`).
    simulation : bool
        Admit the references that need the true future (``needs_future``: the oracle's
        and the Wiener forecast's), which only a simulation can hand in.
    """
    require_choice("mode", mode, MODES)
    config = controller_config(spec)
    speed = mode == "speed"
    model = system.drive() if model is None else model
    tuning = controller_tuning(system, config, speed) if tuning is None else tuning
    ctrl = AHCController(config, model, tuning.gains, speed, ar=_ar(system, config, model),
                         modal=modal, mru_latency=system.mru.latency)
    if not compiled:
        return ctrl
    from heavecomp.control.compiled import CompiledController

    return CompiledController.from_controller(ctrl, simulation=simulation)
