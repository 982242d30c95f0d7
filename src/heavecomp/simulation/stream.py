"""Long runs in flat memory: synthesise, simulate and measure one piece at a time.

A 24 h run at 100 Hz is 8.6 million samples; its full-rate traces and tip
motion would take about 1 GB. :func:`simulate_long` synthesises the crane-tip
motion in pieces (:func:`heavecomp.simulation.signals.tip_motion_chunks`), runs
each through the compiled engine (:class:`heavecomp.simulation.kernel.Engine`,
whose state lives in its arrays between pieces) and folds the traces into
:class:`MetricSums`, which gives the same :class:`heavecomp.metrics.RunMetrics`
as :func:`heavecomp.simulation.sums.metrics_of` on the full traces. Only a
piece's worth of samples is ever held.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from heavecomp._validation import HeavecompInputError, require_positive
from heavecomp.plant import DiscreteDrive
from heavecomp.scenarios import Scenario
from heavecomp.simulation.run import RunResult
from heavecomp.simulation.setup import Traces, prepare
from heavecomp.simulation.signals import tip_motion_chunks
from heavecomp.simulation.sums import (  # noqa: F401  (re-exported)
    MetricSums,
    information_limit_predictor,
)

__all__ = ["MetricSums", "simulate_long", "information_limit_predictor"]


def simulate_long(
    scenario: Scenario,
    controller: str,
    *,
    chunk_s: float = 600.0,
    model: DiscreteDrive | None = None,
    progress: Callable[[float], None] | None = None,
) -> RunResult:
    """Run ``controller`` on ``scenario`` of any length in flat memory (metrics only).

    Parameters
    ----------
    scenario : Scenario
        The run; ``t_end`` may be days.
    controller : str
        A controller name; not ``wiener`` (its Wiener preview needs the whole record).
    chunk_s : float
        Length of a piece [s]; memory is about 100 bytes per sample of a piece.
    model : DiscreteDrive or None
        Controller's internal model (default: perfect).
    progress : callable or None
        Called with the simulated time reached [s] after each piece.

    Returns
    -------
    RunResult
        With ``traces=None``.
    """
    require_positive("chunk_s [s]", chunk_s)
    from heavecomp.controllers import controller_config

    spec = controller_config(controller)
    if spec.reference.needs_sea:
        raise HeavecompInputError(
            f"controller {spec.name!r} cannot run piecewise (its Wiener preview filters the"
            " whole record): use heavecomp.simulation.simulate for it"
        )
    from heavecomp._threads import one_blas_thread

    with one_blas_thread():  # small matrices: BLAS threads would only spin
        return _simulate_long(scenario, controller, chunk_s, model, progress)


def _simulate_long(scenario: Scenario, controller: str, chunk_s: float,
                   model: DiscreteDrive | None, progress: Callable[[float], None] | None
                   ) -> RunResult:
    from heavecomp.simulation.kernel import Engine

    setup = prepare(scenario, controller, model, with_motion=False)
    sc = scenario
    chunk = max(1, int(round(chunk_s / sc.system.dt)))
    eng = Engine(setup)
    sums = MetricSums(setup)
    tr = Traces.empty(chunk, sc.system.dt)
    pieces = tip_motion_chunks(
        sc.sea,
        sc.seed,
        sc.system.dt,
        setup.n,
        sc.system.mru.white_noise,
        setup.model.dead_time.delay,
        sc.system.vessel,
        chunk,
        with_preview=setup.config.needs_future,
        latency=sc.system.mru.latency,
        instrument=sc.system.mru.inertial(sc.system.dt),
    )
    inject = None
    if sc.fault is not None:
        from heavecomp.simulation.faults import FaultInjector

        inject = FaultInjector(sc.fault, sc.system.dt)
    for k0, m, az_next in pieces:
        if inject is not None:  # the MRU's output as a faulty sensor sends it
            m = dataclasses.replace(m, z_meas=inject.apply(m.z_meas, k0))
        L = len(m.z)
        part = tr if L == chunk else Traces.empty(L, sc.system.dt)
        az = np.append(m.az, az_next) if np.isfinite(az_next) else m.az
        eng.feed(m.z_meas, az, m.preview_z, m.preview_vz, part)
        sums.operator_speed = eng.operator_speed
        sums.add(k0, part, m)
        if progress is not None:
            progress((k0 + L) * sc.system.dt)
    py = eng.ctrl._py
    return RunResult(
        scenario=scenario,
        controller=setup.config.name,
        metrics=sums.metrics(),
        gains=setup.gains,
        ar_order=py.ar.order if py.ar is not None else 0,
        traces=None,
        fallback=py.fallback,  # decided at engagement (no motion was prepared)
    )
