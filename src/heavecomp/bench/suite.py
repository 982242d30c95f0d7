"""``heavecomp bench``: every figure of issue 4, measured side by side in one run.

:func:`run_suite` runs, in this order, with the BLAS libraries held to one
thread (``threadpoolctl``: on a shared 2-core machine several
BLAS threads per process make every timing of small matrix work erratic, for
heavecomp and for the references alike):

1. the whole AHC-Bench, 300 runs, on all cores (:func:`heavecomp.bench.engine.bench_ahc`);
2. the ``pid-smith`` loop against python-control
   (:func:`heavecomp.bench.vs_python_control.compare_python_control`);
3. AIC order selection and fit against statsmodels
   (:func:`heavecomp.bench.vs_statsmodels.compare_statsmodels`);
4. the real-time controller's ``step()`` latency (:func:`heavecomp.bench.engine.bench_step`);
5. a 24 h run's peak memory (:func:`heavecomp.bench.engine.bench_long`);
6. the spectral operability study (:func:`heavecomp.bench.spectral.bench_spectral`);
7. the robust controller design at tau = 5 s from a cold cache
   (:func:`heavecomp.bench.robust.bench_robust_design`);

and compares each figure with its target (:data:`TARGETS`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

__all__ = ["TARGETS", "run_suite", "evaluate_targets", "failed_targets", "headline", "cpu_model"]

#: (key, comparison, target, unit, what): the targets of issues 4, 8, 10 and 18.
TARGETS = (
    ("bench_wall_s", "<", 5.0, "s", "AHC-Bench ({runs} runs), wall time"),
    ("ratio_vs_python_control", ">=", 150.0, "x", "faster than python-control, same loop"),
    ("ratio_vs_statsmodels", ">=", 10.0, "x", "faster than statsmodels, AIC order selection"),
    ("same_order_as_statsmodels", "==", True, "", "same AR order as statsmodels"),
    ("step_median_us", "<=", 5.0, "us", "controller step(), median"),
    ("step_p99_us", "<", 100.0, "us", "controller step(), 99th percentile"),
    ("peak_memory_mb_24h", "<", 500.0, "MB", "24 h simulated run, peak memory"),
    ("spectral_study_s", "<", 1.0, "s",
     "spectral operability study, shipped diagram x 12 headings x 2 controllers"),
    ("campaign_overhead_pct", "<", 5.0, "%",
     "campaign task overhead, 2 local Dask workers, {campaign_runs} runs"),
    ("robust_design_s", "<", 10.0, "s",
     "robust controller design, tau = 5 s, displacement mode, cold cache"),
)


def _met(value: Any, op: str, target: Any) -> bool:
    if value is None:
        return False
    return {"<": value < target, "<=": value <= target, ">=": value >= target,
            "==": value == target}[op]


def run_suite(
    quick: bool = False, progress: Callable[[str], None] | None = None
) -> dict[str, Any]:
    """Run every benchmark; return one flat dict of headline figures plus the details.

    Parameters
    ----------
    quick : bool
        A small version for tests (1 seed, 60 s loops, 20 000 steps, a 0.1 h long
        run): the figures are then NOT the targets' figures.
    progress : callable or None
        Called with the name of each benchmark as it starts.
    """
    import importlib.util

    from heavecomp._validation import HeavecompInputError
    from heavecomp.bench import compare_python_control, compare_statsmodels
    from heavecomp.bench.engine import bench_ahc, bench_long, bench_step

    needed = {"control": "python-control", "statsmodels": "statsmodels",
              "distributed": "dask.distributed", "pyarrow": "pyarrow"}
    missing = [name for m, name in needed.items() if importlib.util.find_spec(m) is None]
    if missing:  # before anything runs: nothing computed is thrown away
        raise HeavecompInputError(
            f"heavecomp bench compares with {' and '.join(missing)}, not installed here;"
            " install the bench extra: pip install 'heavecomp[bench]'"
        )
    from threadpoolctl import threadpool_limits

    say = progress or (lambda _name: None)
    limiter, blas = threadpool_limits(limits=1, user_api="blas"), "1 (threadpoolctl)"
    t0 = time.perf_counter()
    with limiter:
        say("AHC-Bench")
        ahc = bench_ahc(seeds=(0,) if quick else (0, 1, 2, 3, 4))
        say("python-control")
        pc = compare_python_control(seconds=60.0 if quick else 700.0, repeats=1 if quick else 3,
                                    io_response=not quick)
        say("statsmodels")
        sm = compare_statsmodels(repeats=2 if quick else 5)
        say("step() latency")
        st = bench_step(20_000 if quick else 100_000)
        say("24 h run")
        lg = bench_long(0.1 if quick else 24.0)
        say("spectral operability study")
        from heavecomp.bench.spectral import bench_spectral

        sp = bench_spectral(repeats=1 if quick else 3)
        say("robust design at tau = 5 s")
        from heavecomp.bench.robust import bench_robust_design

        rd = bench_robust_design()
    say("campaign on Dask")  # outside the BLAS limit: its worker processes set their own
    from heavecomp.bench.campaign import bench_campaign

    cp = bench_campaign(runs=8 if quick else 40, measure_runs=0 if quick else 2000)
    both: dict[str, Any] = {}
    if not quick:
        say("--method both study")
        from heavecomp.bench.spectral import bench_both

        both = bench_both()
    out: dict[str, Any] = {
        "quick": quick,
        "bench_wall_s": ahc["bench_wall_s"],
        "bench_runs": ahc["runs"],
        "sim_s_per_wall_s_per_core": ahc["sim_s_per_wall_s_per_core"],
        "ratio_vs_python_control": pc["ratio_vs_python_control"],
        "max_abs_diff_vs_python_control": pc["max_abs_diff_vs_python_control"],
        "ratio_vs_statsmodels": sm["ratio_vs_statsmodels"],
        "same_order_as_statsmodels": sm["same_order_as_statsmodels"],
        "step_median_us": st["step_median_us"],
        "step_p99_us": st["step_p99_us"],
        "peak_memory_mb_24h": lg["peak_memory_mb"],
        "spectral_study_s": sp["spectral_study_s"],
        "spectral_cells_per_s": sp["spectral_cells_per_s"],
        "robust_design_s": rd["robust_design_s"],
        "campaign_runs_per_s_1": cp.get("runs_per_s_1"),
        "campaign_runs_per_s_2": cp.get("runs_per_s_2"),
        "campaign_scaling_efficiency": cp["scaling_efficiency"],
        # the target's campaign: the measured one (thousands of runs) where it ran; the
        # 40-run timing set is mostly its last batches' idle tail
        "campaign_overhead_pct": cp.get("measured_overhead_pct", cp["overhead_pct"]),
        "campaign_timing_set_overhead_pct": cp["overhead_pct"],
        "campaign_extrapolated_10k_s": cp["extrapolated_s"],
        "campaign_measured_runs": cp.get("measured_runs"),
        "campaign_measured_s": cp.get("measured_s"),
        # --method both on the shipped diagram: the spectral study, then its time-domain
        # runs (700 s each, ~3.9x a 180 s bench run) at the measured campaign's rate
        "both_study_runs": sp["both_runs"],
        "both_study_s": both.get("both_study_s"),
        "both_study_estimated_s": sp["spectral_study_s"] + sp["both_runs"] * (700.0 / 180.0)
        / (cp["measured_runs"] / cp["measured_s"] if cp.get("measured_s")
           else cp["runs_per_s_2"]),
        "long_run_hours": lg["hours"],
        "blas_threads": blas,
        "cpu": cpu_model(),
        "suite_wall_s": time.perf_counter() - t0,
        "details": {"ahc_bench": ahc, "python_control": pc, "statsmodels": sm, "step": st,
                    "long_run": lg, "spectral": sp, "campaign": cp, "both": both,
                    "robust_design": rd},
    }
    out["targets"] = evaluate_targets(out)
    return out


def evaluate_targets(result: dict[str, Any]) -> list[dict[str, Any]]:
    """Each target of :data:`TARGETS` judged on the figures of ``result``.

    A pure function of the dict :func:`run_suite` returns (or of a ``bench.json``
    written from it): a figure that is missing or null (not measured, NaN) fails.

    Returns
    -------
    list of dict
        ``key``, ``value``, ``target`` (e.g. ``"< 5 s"``), ``what`` and ``met`` (bool),
        in the order of :data:`TARGETS`.
    """
    cp = (result.get("details") or {}).get("campaign") or {}
    runs = result.get("bench_runs", "?")
    campaign_runs = cp.get("measured_runs", cp.get("runs", "?"))
    out = []
    for k, op, tgt, unit, what in TARGETS:
        value = result.get(k)
        shown = f"{op} {tgt}" if isinstance(tgt, bool) else f"{op} {tgt:g} {unit}".rstrip()
        try:
            met = bool(_met(value, op, tgt))
        except TypeError:  # a figure of the wrong type (a hand-edited file): not met
            met = False
        out.append({"key": k, "value": value, "target": shown,
                    "what": what.format(runs=runs, campaign_runs=campaign_runs), "met": met})
    return out


def failed_targets(result: dict[str, Any]) -> list[dict[str, Any]]:
    """The targets of :func:`evaluate_targets` that ``result`` does not meet."""
    return [t for t in evaluate_targets(result) if not t["met"]]


def cpu_model() -> str:
    """The CPU the figures come from: its model name and the cores this process may use."""
    import os
    import platform

    name = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    name = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return f"{name}, {cores} cores"


def headline(result: dict[str, Any]) -> list[tuple[str, str, str, str]]:
    """(what, value, target, met) rows for the report table."""
    rows = []
    for t in result["targets"]:
        v = t["value"]
        shown = f"{v:.4g}" if isinstance(v, float) else str(v)
        rows.append((t["what"], shown, t["target"], "yes" if t["met"] else "NO"))
    d = result["details"]
    pc, st, lg, ahc = d["python_control"], d["step"], d["long_run"], d["ahc_bench"]
    rows += [
        ("simulated s per wall s per core (AHC-Bench)",
         f"{result['sim_s_per_wall_s_per_core']:.0f}", "", ""),
        ("max |y| difference vs python-control (m)",
         f"{result['max_abs_diff_vs_python_control']:.2g}", "", ""),
        ("heavecomp engine / python-control forced_response (ms)",
         f"{1e3 * pc['heavecomp_s']:.1f} / {1e3 * pc['python_control_forced_response_s']:.0f}",
         "", ""),
        ("step() p99.9 / max (us)", f"{st['step_p999_us']:.1f} / {st['step_max_us']:.0f}", "", ""),
        (f"{lg['hours']:g} h run: wall (s), x real time",
         f"{lg['wall_s']:.1f}, {lg['sim_s_per_wall_s']:.0f}", "", ""),
        ("AHC-Bench workers", str(ahc["workers"]), "", ""),
        ("spectral screening (combinations / s)", f"{result['spectral_cells_per_s']:.0f}",
         "", ""),
        ("campaign runs/s, 1 / 2 local workers (180 s runs)",
         f"{result['campaign_runs_per_s_1']:.2f} / {result['campaign_runs_per_s_2']:.2f}",
         "", ""),
        ("campaign scaling efficiency, 1 -> 2 workers",
         f"{result['campaign_scaling_efficiency']:.2f}", "", ""),
        ("10^4-run campaign, extrapolated (s)", f"{result['campaign_extrapolated_10k_s']:.0f}",
         "", ""),
    ]
    if result.get("both_study_s"):
        rows.append((f"--method both, shipped diagram ({result['both_study_runs']} runs),"
                     " measured (s; 2 local workers)", f"{result['both_study_s']:.0f}", "", ""))
    else:  # --quick: the estimate from the campaign's rate (700 s runs ~3.9x a 180 s one)
        rows.append((f"--method both, shipped diagram ({result['both_study_runs']} runs),"
                     " estimated (s)", f"{result['both_study_estimated_s']:.0f}", "", ""))
    if result.get("campaign_measured_runs"):
        rows.append((f"{result['campaign_measured_runs']}-run campaign, measured (s)",
                     f"{result['campaign_measured_s']:.0f}", "", ""))
    return rows
