"""Long runs in flat memory: synthesise, simulate and measure one piece at a time.

A 24 h run at 100 Hz is 8.6 million samples; its full-rate traces and tip
motion would take about 1 GB. :func:`simulate_long` synthesises the crane-tip
motion in pieces (:func:`heavecomp.simulation.signals.tip_motion_chunks`), runs
each through the compiled engine (:class:`heavecomp.simulation.kernel.Engine`,
whose state lives in its arrays between pieces) and folds the traces into
:class:`MetricSums`, which gives the same :class:`heavecomp.metrics.RunMetrics`
as :func:`heavecomp.simulation.setup.metrics_of` on the full traces. Only a
piece's worth of samples is ever held.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from heavecomp._validation import HeavecompInputError, require_positive
from heavecomp.metrics import RunMetrics
from heavecomp.plant import DiscreteDrive
from heavecomp.scenarios import Scenario
from heavecomp.simulation.run import RunResult
from heavecomp.simulation.setup import RunSetup, Traces, prepare
from heavecomp.simulation.signals import TipMotion, tip_motion_chunks

__all__ = ["MetricSums", "simulate_long"]


class MetricSums:
    """Running sums of the AHC-Bench metrics over the metric window.

    Feed consecutive pieces of a run with :meth:`add`; :meth:`metrics` gives the
    same numbers as :func:`heavecomp.simulation.setup.metrics_of` on the whole
    run (equal up to the summation order, ~1e-12 relative).

    Parameters
    ----------
    setup : RunSetup
        The run (scenario: mode, metric window, operator, delay).
    """

    def __init__(self, setup: RunSetup) -> None:
        sc = setup.scenario
        self.sc = sc
        self.k0 = int(round(sc.t_metric / sc.dt))
        self.k1 = int(round(sc.t_metric_end / sc.dt)) + 1
        self.abs_err = self.abs_ref = self.sq_err = self.sq_ref = 0.0
        self.count = 0
        self.limited = 0
        self.peak = self.stroke = self.speed = self.pressure = 0.0

    def add(self, k0: int, tr: Traces, motion: TipMotion) -> None:
        """Fold in samples k0 .. k0 + len(tr.y) - 1 (traces and the true tip motion)."""
        sc = self.sc
        lo = max(self.k0, k0)
        hi = min(self.k1, k0 + len(tr.y))
        if hi <= lo:
            return
        j = slice(lo - k0, hi - k0)
        t = np.arange(lo, hi) * sc.dt - sc.delay  # operator's travel as delivered
        op_y = np.where(t >= sc.t_on, sc.operator_speed * (t - sc.t_on), 0.0)
        op_v = np.where(t >= sc.t_on, sc.operator_speed, 0.0)
        y_c = tr.y[j] - op_y
        v_c = tr.v[j] - op_v
        z, vz = motion.z[j], motion.vz[j]
        out, ref = (v_c, vz) if sc.speed_mode else (y_c, z)
        err = out - ref
        self.abs_err += float(np.sum(np.abs(err)))
        self.abs_ref += float(np.sum(np.abs(ref)))
        self.sq_err += float(np.dot(err, err))
        self.sq_ref += float(np.dot(ref, ref))
        self.count += hi - lo
        self.limited += int(np.count_nonzero(tr.limited[j]))
        self.peak = max(self.peak, float(np.max(np.abs(z - y_c))))
        self.stroke = max(self.stroke, float(np.max(np.abs(y_c))))
        self.speed = max(self.speed, float(np.max(np.abs(tr.v[j]))))
        self.pressure = max(self.pressure, float(np.max(np.abs(tr.p[j]))))

    def metrics(self) -> RunMetrics:
        """The metrics of everything added (eq. 29/30 and companions)."""
        if self.count == 0 or self.abs_ref == 0.0:
            raise HeavecompInputError("no motion in the metric window: metrics are undefined")
        return RunMetrics(
            accuracy=1.0 - self.abs_err / self.abs_ref,
            rms_efficiency=1.0 - float(np.sqrt(self.sq_err / self.sq_ref)),
            peak_residual=self.peak,
            max_stroke=self.stroke,
            max_speed=self.speed,
            limit_fraction=self.limited / self.count,
            max_pressure=self.pressure,
        )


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
        A controller name; not ``optimal`` (its Wiener preview needs the whole record).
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
    if controller == "optimal":
        raise HeavecompInputError(
            "controller 'optimal' cannot run piecewise (its Wiener preview filters the whole"
            " record): use heavecomp.simulation.simulate for it"
        )
    from heavecomp.simulation.kernel import Engine

    setup = prepare(scenario, controller, model, with_motion=False)
    sc = scenario
    chunk = max(1, int(round(chunk_s / sc.dt)))
    eng = Engine(setup)
    sums = MetricSums(setup)
    tr = Traces.empty(chunk, sc.dt)
    pieces = tip_motion_chunks(
        sc.sea,
        sc.seed,
        sc.dt,
        setup.n,
        sc.noise_std,
        setup.model.dead_time.delay,
        sc.vessel,
        chunk,
        with_preview=setup.config.reference == "oracle",
    )
    for k0, m, az_next in pieces:
        L = len(m.z)
        part = tr if L == chunk else Traces.empty(L, sc.dt)
        az = np.append(m.az, az_next) if np.isfinite(az_next) else m.az
        eng.feed(m.z_meas, az, m.preview_z, m.preview_vz, part)
        sums.add(k0, part, m)
        if progress is not None:
            progress((k0 + L) * sc.dt)
    py = eng.ctrl._py
    return RunResult(
        scenario=scenario,
        controller=controller,
        metrics=sums.metrics(),
        gains=setup.gains,
        ar_order=py.ar.order if py.ar is not None else 0,
        traces=None,
    )
