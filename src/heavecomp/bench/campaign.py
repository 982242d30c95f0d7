"""Campaign figures for ``heavecomp bench``: runs/s on 1 and 2 local Dask workers.

:func:`bench_campaign` times :func:`heavecomp.operability.campaign.run_campaign` on
local clusters of each worker count, for one seeded task set (time-domain runs of
an operability study: two controllers, twelve headings, nine sea states), and
extrapolates a 10^4-run campaign from the rate. Needs the ``scale`` extra.
"""

from __future__ import annotations

import itertools
import math
import os
import tempfile
import time
from pathlib import Path
from typing import Any

from heavecomp._validation import HeavecompInputError, require_positive
from heavecomp.controllers import names

__all__ = ["bench_campaign", "bench_tasks"]

_CONTROLLERS = names("study")  # the pair an operability study compares by default
_SEAS = tuple(itertools.product((1.0, 2.0, 3.0), (7.0, 9.0, 11.0)))  # (Hs [m], Tp [s])


def bench_tasks(n: int, duration: float = 180.0, seed0: int = 0) -> list[Any]:
    """``n`` distinct :class:`~heavecomp.operability.study.RunTask` s of ``duration`` s.

    Controllers x headings (every 30 deg) x sea states (Hs 1-3 m, Tp 7-11 s), then
    the next seed from ``seed0`` on: the same list for the same arguments.
    """
    from heavecomp.operability.study import DEFAULT_HEADINGS, RunTask

    combos = list(itertools.product(_CONTROLLERS, DEFAULT_HEADINGS, enumerate(_SEAS)))
    out = []
    for k in range(n):
        controller, heading, (i, (hs, tp)) = combos[k % len(combos)]
        out.append(RunTask(controller, "displacement", heading, hs, tp, i // 3, i % 3,
                           1.0 / len(_SEAS), seed0 + k // len(combos), duration))
    return out


def _one(workers: int, tasks: list[Any], folder: Path) -> dict[str, Any]:
    """Start a local cluster of ``workers``, warm every worker, then time the campaign."""
    from distributed import Client, LocalCluster

    from heavecomp.operability.campaign import run_campaign
    from heavecomp.operability.study import run_batch

    t0 = time.perf_counter()
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=None,
                      preload=["heavecomp.operability._worker"]) as cluster, \
            Client(cluster) as client:
        client.wait_for_workers(workers)
        startup = time.perf_counter() - t0
        # warm-up: each worker loads numba's cache and the package with one short run
        # of its own (a seed that no timed run has)
        warm_task = bench_tasks(1, tasks[0].duration, seed0=10**6)
        t1 = time.perf_counter()
        client.gather([client.submit(run_batch, warm_task, workers=[addr],
                                     allow_other_workers=False, pure=False)
                       for addr in sorted(client.nthreads())])
        warmup = time.perf_counter() - t1
        res = run_campaign(tasks, folder, scheduler=cluster.scheduler_address)
    return {
        "workers": workers,
        "runs_per_s": res.runs_per_s,
        "compute_s": res.compute_s,
        "overhead_pct": res.overhead_pct,
        "batch_size": res.batch_size,
        "batches": res.batches,
        "mean_run_s": res.run_s / res.runs,
        "startup_s": startup,
        "warmup_s": warmup,
    }


def bench_campaign(runs: int = 40, duration: float = 180.0, workers: tuple[int, ...] = (1, 2),
                   extrapolate_to: int = 10_000, measure_runs: int = 0) -> dict[str, Any]:
    """Throughput of a time-domain campaign on local Dask clusters of 1 and 2 workers.

    For each worker count a fresh ``LocalCluster`` (one single-threaded process per
    worker) is started and every worker warmed with one run; then the same
    ``runs`` tasks (:func:`bench_tasks`, ``duration`` simulated seconds each) run as
    one campaign, timed from the first submission to the last batch written.

    Parameters
    ----------
    runs : int
        Runs of the timed campaign (>= 1).
    duration : float
        Simulated time of a run [s] (>= 180).
    workers : tuple of int
        Worker counts to time, in order; scaling is of the last over the first.
    extrapolate_to : int
        Runs of the extrapolated campaign.
    measure_runs : int
        If > 0, also run a campaign of this many runs from cold (cluster start
        included) on the last worker count and report its wall time.

    Returns
    -------
    dict
        ``runs``, ``duration_s``, ``cores`` (CPUs this process may use);
        ``per_workers``: one dict per worker count with ``workers``, ``runs_per_s``,
        ``compute_s`` [s], ``overhead_pct`` [%] (worker time not spent in runs),
        ``batch_size``, ``batches``, ``mean_run_s`` [s] (a warm run), ``startup_s``
        [s] (the cluster) and ``warmup_s`` [s] (a first run per worker: numba's
        cache loaded);
        ``runs_per_s_<n>`` for each worker count n (``runs_per_s_1``, ``runs_per_s_2``);
        ``scaling_efficiency``: last rate / (first rate x worker ratio) [-];
        ``overhead_pct``: the last count's task overhead [%];
        ``extrapolated_runs`` and ``extrapolated_s`` [s]: startup + warm-up + runs /
        rate on the last count;
        with ``measure_runs``: ``measured_runs``, ``measured_s`` [s] and
        ``measured_overhead_pct`` [%].
    """
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise HeavecompInputError(f"runs must be a whole number >= 1, got {runs!r}")
    if require_positive("duration", duration) < 180.0:
        raise HeavecompInputError(f"duration must be >= 180 s, got {duration!r}")
    if not workers or any(not isinstance(w, int) or w < 1 for w in workers):
        raise HeavecompInputError(f"workers must be whole numbers >= 1, got {workers!r}")
    tasks = bench_tasks(runs, duration)
    with tempfile.TemporaryDirectory(prefix="heavecomp-bench-campaign-") as tmp:
        per = [_one(w, tasks, Path(tmp) / f"w{w}") for w in workers]
        measured: dict[str, Any] = {}
        if measure_runs > 0:
            from heavecomp.operability.campaign import run_campaign

            t0 = time.perf_counter()
            big = run_campaign(bench_tasks(measure_runs, duration), Path(tmp) / "measured",
                               workers=workers[-1])
            measured = {"measured_runs": measure_runs, "measured_s": time.perf_counter() - t0,
                        "measured_overhead_pct": big.overhead_pct}
    first, last = per[0], per[-1]
    ratio = last["workers"] / first["workers"]
    eff = (last["runs_per_s"] / (first["runs_per_s"] * ratio)
           if ratio != 1 and first["runs_per_s"] > 0 else math.nan)
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return {
        "runs": runs,
        "duration_s": duration,
        "cores": cores,
        "per_workers": per,
        **{f"runs_per_s_{p['workers']}": p["runs_per_s"] for p in per},
        "scaling_efficiency": eff,
        "overhead_pct": last["overhead_pct"],
        "extrapolated_runs": extrapolate_to,
        "extrapolated_s": (last["startup_s"] + last["warmup_s"]
                           + extrapolate_to / last["runs_per_s"]),
        **measured,
    }
