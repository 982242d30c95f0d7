"""Benchmark of the spectral screening: a whole scatter-diagram study, timed.

:func:`bench_spectral` runs the study of ``heavecomp operability --method spectral``
on the shipped diagram (every cell with probability > 0, 12 headings, the default
controllers, displacement mode): the spectral rows and the verdicts, the controller
design (tuning) done before the clock starts (it is kept on disk after a first run,
and it is not the screening), and reports the wall time and cells/s.
"""

from __future__ import annotations

import time
from typing import Any

__all__ = ["bench_spectral", "bench_both"]


def _shipped_study(method: str) -> Any:
    """The study of ``heavecomp operability --method METHOD`` with its defaults: the
    shipped diagram, 12 headings, its default controllers (the registry's "study" tag),
    displacement mode."""
    from heavecomp.controllers import names
    from heavecomp.operability.criteria import Criteria
    from heavecomp.operability.scatter import shipped_scatter
    from heavecomp.operability.study import DEFAULT_HEADINGS, Study

    return Study(scatter=shipped_scatter().to_tp(),
                 controllers=names("study"), headings_deg=DEFAULT_HEADINGS,
                 mode="displacement", seeds=1, duration=700.0, criteria=Criteria(),
                 method=method)


def bench_spectral(repeats: int = 3) -> dict[str, Any]:
    """Time the shipped diagram's spectral study; the best of ``repeats`` runs.

    Returns
    -------
    dict
        ``spectral_study_s`` (spectral rows and verdicts of every combination, best of
        the repeats) [s], ``combinations``, ``cells``, ``spectral_cells_per_s``,
        ``design_s`` (the controllers' design before the first repeat, from disk or
        computed) [s], ``operability_pct`` (per controller), ``both_runs`` (the
        time-domain runs ``--method both`` would add: the combinations near a
        criterion's limit and the 5 % sample).
    """
    from heavecomp.control.build import build_controller
    from heavecomp.operability.study import judge, select_for_time, spectral_rows

    study = _shipped_study("spectral")
    t0 = time.perf_counter()
    system = study.rig().system()
    for c in study.controllers:
        build_controller(system, c, study.mode)  # the design: tuning, robust detuning
    design = time.perf_counter() - t0
    spectral_rows(study)  # compiles / loads the kernels, warms the caches
    best, result = float("inf"), None
    for _ in range(max(1, repeats)):
        t1 = time.perf_counter()
        rows = spectral_rows(study)
        result = judge(study, rows, [])
        best = min(best, time.perf_counter() - t1)
    assert result is not None
    n = len(result.cells)
    return {
        "spectral_study_s": best,
        "combinations": n,
        "cells": len({(v.i_hs, v.j_period) for v in result.cells}),
        "spectral_cells_per_s": n / best,
        "design_s": design,
        "operability_pct": dict(result.operability_pct),
        "both_runs": len(study.tasks(select_for_time(study, rows))),
    }


def bench_both(workers: int = 2) -> dict[str, Any]:
    """Time ``--method both`` on the shipped diagram, end to end but for the report.

    The spectral study of :func:`bench_spectral`, the selection of the time-domain
    runs, their campaign on a fresh local Dask cluster of ``workers`` (into a temporary
    folder) and the verdicts. Returns ``both_study_s`` [s], ``both_runs``,
    ``both_spectral_s`` [s] and ``both_campaign_s`` [s].
    """
    import tempfile
    from pathlib import Path

    from heavecomp.operability.campaign import run_campaign
    from heavecomp.operability.study import judge, select_for_time, spectral_rows

    study = _shipped_study("both")
    t0 = time.perf_counter()
    rows = spectral_rows(study)
    tasks = study.tasks(select_for_time(study, rows))
    t1 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="heavecomp-bench-both-") as tmp:
        res = run_campaign(tasks, Path(tmp), workers=workers)
    t2 = time.perf_counter()
    judge(study, rows, list(res.rows))
    return {"both_study_s": time.perf_counter() - t0, "both_runs": len(tasks),
            "both_spectral_s": t1 - t0, "both_campaign_s": t2 - t1}
