"""AHC-Bench's runs in a batch: every case x mode x controller x seed, on worker processes.

:func:`run_bench` runs the benchmark (or a part of it, or on a user's system) and
returns one :class:`BenchRow` per run, in the same order and with the same numbers
whatever the number of workers; ``heavecomp reproduce`` and ``heavecomp bench`` both
run it.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from heavecomp.controllers import controller_config
from heavecomp.scenarios import AHC_BENCH, MODES, BenchCase, bench_scenario
from heavecomp.simulation.run import RunResult, simulate
from heavecomp.system import System

__all__ = ["BenchRow", "run_bench"]


@dataclass(frozen=True)
class BenchRow:
    """One AHC-Bench run's headline numbers."""

    case: BenchCase
    mode: str
    controller: str
    seed: int
    result: RunResult


def run_bench(
    seeds: Iterable[int] = AHC_BENCH.seeds,
    controllers: Iterable[str] = AHC_BENCH.controllers,
    modes: Iterable[str] = MODES,
    cases: Iterable[BenchCase] = AHC_BENCH.cases,
    progress: Callable[[int, int, str], None] | None = None,
    workers: int | None = 1,
    system: System | None = None,
) -> list[BenchRow]:
    """Run AHC-Bench: every case x mode x controller x seed.

    Parameters
    ----------
    seeds, controllers, modes, cases
        Which part of the benchmark to run (default: all of it).
    progress : callable or None
        Called as ``progress(done, total, label)`` after each run.
    workers : int or None
        Worker processes (None: one per CPU core; 1: in this process). The runs
        of one (case, mode, seed) stay together, so each worker synthesises a sea
        once; the rows come back in the same order and with the same numbers
        whatever the number of workers.
    system : System or None
        A user's system (:meth:`heavecomp.rig.Rig.system`: drive, vessel, MRU, dead time,
        period, plant) in place of AHC-Bench's in every run.
    """
    controllers = tuple(controllers)
    system = AHC_BENCH.system if system is None else system
    for name in controllers:
        controller_config(name)  # one clear error before anything runs
    modes = tuple(modes)
    seeds = tuple(seeds)
    # one task per (case, seed): both modes share its sea synthesis and the Wiener design
    cases = tuple(cases)
    groups = [(c, modes, s) for c in cases for s in seeds]
    total = len(groups) * len(modes) * len(controllers)
    n_workers = (os.cpu_count() or 1) if workers is None else int(workers)
    n_workers = max(1, min(n_workers, len(groups)))
    rows: list[BenchRow] = []

    def collect(group_rows: list[BenchRow]) -> None:
        for row in group_rows:
            rows.append(row)
            if progress is not None:
                progress(len(rows), total,
                         f"{row.case.case} {row.mode} {row.controller} seed {row.seed}")

    order = ([c.case for c in cases], seeds)
    if n_workers == 1:
        for case, group_modes, seed in groups:
            collect(_bench_group(case, group_modes, seed, controllers, system))
        return _in_order(rows, modes, order)
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    _warm_up(groups[0][0], set(modes), controllers, system)  # inherited by the workers

    from heavecomp._interrupt import prepare_fork, stop_pool

    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    ctx = multiprocessing.get_context(method)
    prepare_fork()
    ex = ProcessPoolExecutor(n_workers, mp_context=ctx, initializer=_worker_init,
                             initargs=(os.getpid(),))
    futures = []
    try:
        # the heavier seas first (more limits act, more sub-steps): the last tasks are
        # the short ones, so that neither worker waits long for the other at the end
        futures = [ex.submit(_bench_group, c, m, s, controllers, system)
                   for c, m, s in reversed(groups)]
        for fut in futures:  # in submission order: deterministic row order
            collect(fut.result())
    except BaseException:  # Ctrl-C, SIGTERM, a failed run: end the workers, wait on nothing
        stop_pool(ex, futures)
        raise
    ex.shutdown(wait=True)
    return _in_order(rows, modes, order)


def _in_order(rows: list[BenchRow], modes: tuple[str, ...],
              order: tuple[list[str], tuple[int, ...]]) -> list[BenchRow]:
    """Rows ordered case, mode, seed (each as given), controller (the order of the
    tables and CSVs), whatever order the groups ran in."""
    rank = {m: i for i, m in enumerate(modes)}
    case_rank = {c: i for i, c in enumerate(order[0])}
    seed_rank = {s: i for i, s in enumerate(order[1])}
    return sorted(rows, key=lambda r: (case_rank[r.case.case], rank[r.mode],
                                       seed_rank[r.seed]))  # stable: controllers


def _worker_init(parent_pid: int) -> None:
    """Worker initialiser: the interrupt rules of :func:`heavecomp._interrupt.worker_init`
    (SIGINT ignored, dies with its parent), then BLAS on one thread."""
    from heavecomp._interrupt import worker_init

    worker_init(parent_pid)
    _one_blas_thread()


def _one_blas_thread() -> None:
    """BLAS on one thread (workers already use every core; a multi-threaded BLAS per
    worker oversubscribes them and runs several times slower)."""
    from threadpoolctl import threadpool_limits

    global _BLAS_LIMIT
    _BLAS_LIMIT = threadpool_limits(limits=1, user_api="blas")


_BLAS_LIMIT = None


def _warm_up(case: BenchCase, modes: set[str], controllers: tuple[str, ...],
             system: System) -> None:
    """Fill the tuning caches and load the compiled functions once, before forking.

    A short run of each controller in each mode: the section-4.2 tuning and the
    robust detuning (seconds each, cached per process) and numba's cache loads
    are then inherited by every worker instead of repeated in each.
    """
    b = AHC_BENCH
    for mode in sorted(modes):
        for name in controllers:
            simulate(bench_scenario(case, mode, 0, t_end=b.t_on + 2.0, t_metric=b.t_on,
                                    system=system), name)


def _bench_group(case: BenchCase, modes: tuple[str, ...], seed: int,
                 controllers: tuple[str, ...], system: System) -> list[BenchRow]:
    """Every controller in every mode on one (case, seed): one sea synthesis (cached).

    The information limit depends on the sea, the MRU, the dead time and the mode
    only: it is computed with the first run of each mode and shared by its rows.
    """
    from dataclasses import replace

    rows = []
    for mode in modes:
        sc = bench_scenario(case, mode, seed, system=system)
        info = None
        for k in controllers:
            res = simulate(sc, k, information_limit=info is None)
            if info is None:
                info = res.metrics.information_limit
            else:
                res = replace(res, metrics=replace(res.metrics, information_limit=info))
            rows.append(BenchRow(case, mode, k, seed, res))
    return rows
