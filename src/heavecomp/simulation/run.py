"""One run: prepare, execute on an engine, measure.

The engine is an object with ``run(setup) -> Traces`` (:class:`RunEngine`), handed to
:func:`simulate`: :data:`FAST` (the compiled loop, :mod:`heavecomp.simulation.kernel`)
or :data:`REFERENCE` (the readable loop, :mod:`heavecomp.simulation.reference`), or
one of your own. The former names "fast" and "reference" are still accepted for one
release (:data:`ENGINES`, with a DeprecationWarning).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from heavecomp import __version__
from heavecomp._threads import one_blas_thread
from heavecomp._validation import HeavecompInputError, require_choice
from heavecomp.control.pid import PIDGains
from heavecomp.controllers import ControllerSpec
from heavecomp.metrics import RunMetrics
from heavecomp.plant import DiscreteDrive
from heavecomp.scenarios import Scenario
from heavecomp.simulation.setup import RunSetup, Traces, prepare
from heavecomp.simulation.signals import TipMotion
from heavecomp.simulation.sums import metrics_of

__all__ = ["RunResult", "simulate", "RunEngine", "FastEngine", "ReferenceEngine", "FAST",
           "REFERENCE", "ENGINES", "engine_of"]


@runtime_checkable
class RunEngine(Protocol):
    """What :func:`simulate` runs a prepared run on (:data:`FAST`, :data:`REFERENCE`, or
    an object of your own)."""

    def run(self, setup: RunSetup) -> Traces:
        """Run ``setup`` (a :class:`~heavecomp.simulation.setup.RunSetup`) to full traces."""
        ...


class FastEngine:
    """The compiled engine (:func:`heavecomp.simulation.kernel.run_fast`)."""

    name = "fast"

    def run(self, setup: RunSetup) -> Traces:
        """Run ``setup`` on the compiled loop."""
        from heavecomp.simulation.kernel import run_fast

        return run_fast(setup)

    def __repr__(self) -> str:
        return "FAST"


class ReferenceEngine:
    """The readable loop (:func:`heavecomp.simulation.reference.run_reference`), one
    readable controller call per period: the same numbers, much slower."""

    name = "reference"

    def run(self, setup: RunSetup) -> Traces:
        """Run ``setup`` on the readable loop with a readable controller."""
        from heavecomp.simulation.reference import run_reference

        return run_reference(setup)

    def __repr__(self) -> str:
        return "REFERENCE"


#: the compiled engine, :func:`simulate`'s default
FAST = FastEngine()
#: the readable loop
REFERENCE = ReferenceEngine()
#: the engines' former names, accepted by :func:`simulate` for one release (deprecated)
ENGINES: dict[str, RunEngine] = {"fast": FAST, "reference": REFERENCE}


def engine_of(engine: RunEngine | str) -> RunEngine:
    """The engine object of ``engine``: itself, or the one of a former name (deprecated)."""
    if isinstance(engine, str):
        require_choice("engine", engine, tuple(ENGINES))
        warnings.warn(f"engine={engine!r} is deprecated: pass the engine object"
                      f" heavecomp.simulation.run.{ENGINES[engine]!r}", DeprecationWarning,
                      stacklevel=3)
        return ENGINES[engine]
    if not isinstance(engine, RunEngine):
        raise HeavecompInputError(f"engine must be an object with run(setup) -> Traces (e.g."
                                  f" heavecomp.simulation.run.FAST), got {engine!r}")
    return engine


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
    engine: RunEngine | str = FAST,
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
    engine : RunEngine
        What runs it: :data:`FAST` (compiled, the default), :data:`REFERENCE` (the
        readable loop), or any object with ``run(setup) -> Traces``. The former names
        "fast" and "reference" are accepted for one release (deprecated).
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
    runner = engine_of(engine)
    with one_blas_thread():  # small matrices: BLAS threads would only spin
        setup = prepare(scenario, controller, model, motion=motion)
        if motion is not None:
            information_limit = False
        tr = runner.run(setup)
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
