"""One run: prepare, execute on an engine, measure."""

from __future__ import annotations

from dataclasses import dataclass

from heavecomp import __version__
from heavecomp._threads import one_blas_thread
from heavecomp._validation import require_choice
from heavecomp.control.pid import PIDGains
from heavecomp.controllers import ControllerSpec
from heavecomp.metrics import RunMetrics
from heavecomp.plant import DiscreteDrive
from heavecomp.scenarios import Scenario
from heavecomp.simulation.setup import Traces, prepare
from heavecomp.simulation.signals import TipMotion
from heavecomp.simulation.sums import metrics_of

__all__ = ["RunResult", "simulate", "ENGINES"]

ENGINES = ("fast", "reference")


@dataclass(frozen=True)
class RunResult:
    """Result of one run.

    Attributes
    ----------
    scenario : Scenario
        What was run.
    controller : str
        Controller name.
    metrics : RunMetrics
        Metrics over the AHC-Bench window.
    gains : PIDGains
        PID gains in use.
    ar_order : int
        AR order (0 if no AR).
    traces : Traces or None
        Full-rate traces if asked for.
    version : str
        heavecomp version that produced it.
    fallback : str or None
        ``"<from> -> <to>: <reason>"`` where the controller's predictor could not be
        trained and it ran a simpler reference instead
        (:data:`heavecomp.controllers.FALLBACK_RULE`); None where it ran as specified.
    motion : TipMotion or None
        The crane-tip motion the run compensated (as the MRU sent it, a fault
        included), kept with the traces.
    """

    scenario: Scenario
    controller: str
    metrics: RunMetrics
    gains: PIDGains
    ar_order: int
    traces: Traces | None
    version: str = __version__
    fallback: str | None = None
    motion: TipMotion | None = None


def simulate(
    scenario: Scenario,
    controller: str | ControllerSpec,
    *,
    engine: str = "fast",
    keep_traces: bool = False,
    model: DiscreteDrive | None = None,
    information_limit: bool = True,
    motion: TipMotion | None = None,
) -> RunResult:
    """Run ``controller`` on ``scenario``.

    Parameters
    ----------
    scenario : Scenario
        The run (sea, mode, seed, drive, delay, timeline).
    controller : str or ControllerSpec
        A name of :data:`heavecomp.controllers.CONTROLLERS` (listed by
        :func:`heavecomp.controllers.names`), or a specification of your own
        (:class:`heavecomp.controllers.ControllerSpec`, e.g. a preset with
        ``dataclasses.replace``).
    engine : str
        "fast" (compiled) or "reference" (readable Python).
    keep_traces : bool
        Keep the full-rate traces in the result.
    model : DiscreteDrive or None
        Controller's internal model (default: perfect).
    information_limit : bool
        Also compute the information limit of this sea and MRU
        (:attr:`heavecomp.metrics.RunMetrics.information_limit`; NaN if False).
    motion : TipMotion or None
        A given crane-tip motion, e.g. a measured record
        (:func:`heavecomp.simulation.measured.record_motion`), instead of the synthetic
        sea's. Its true spectrum is unknown, so the information limit is NaN then.

    Returns
    -------
    RunResult
    """
    require_choice("engine", engine, ENGINES)
    with one_blas_thread():  # small matrices: BLAS threads would only spin
        setup = prepare(scenario, controller, model, motion=motion)
        if motion is not None:
            information_limit = False
        if engine == "reference":
            from heavecomp.simulation.reference import run_reference

            tr = run_reference(setup)
        else:
            from heavecomp.simulation.kernel import run_fast

            tr = run_fast(setup)
        metrics = metrics_of(setup, tr, information_limit)
    return RunResult(
        scenario=scenario,
        controller=controller if isinstance(controller, str) else controller.name,
        metrics=metrics,
        gains=setup.gains,
        ar_order=tr.ar_order,
        traces=tr if keep_traces else None,
        fallback=setup.fallback,
        motion=setup.motion if keep_traces else None,
    )
