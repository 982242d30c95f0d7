"""heavecomp's own figures for ``heavecomp bench``: AHC-Bench wall time, step latency, 24 h memory.

* :func:`bench_ahc` -- the whole AHC-Bench (6 sea states x 2 modes x 5 seeds x the five
  controllers of :data:`BENCH_CONTROLLERS`, those ``reproduce`` runs: 300 runs) on all
  cores: wall time and simulated seconds per wall second per core;
* :func:`bench_step` -- the latency of one ``step()`` of the real-time
  :class:`heavecomp.control.compiled.CompiledController` (``recommended``: Kalman
  filter, AR acquisition with its RLS update and forecast, Smith-PID, guard);
* :func:`bench_long` -- a 24 h simulated run (:func:`heavecomp.simulation.stream.simulate_long`)
  in a fresh child process, whose peak resident memory is read from the kernel.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np

from heavecomp._validation import HeavecompInputError, require_positive
from heavecomp.controllers import names
from heavecomp.scenarios import AHC_BENCH, bench_scenario

__all__ = ["BENCH_CONTROLLERS", "bench_ahc", "bench_step", "bench_long"]

#: What AHC-Bench is timed on: the registry's "bench" tag (the paper's four and the
#: recommended one, as ``heavecomp reproduce`` runs them).
BENCH_CONTROLLERS = names("bench")


def bench_ahc(workers: int | None = None, seeds: tuple[int, ...] = AHC_BENCH.seeds) -> dict:
    """Run AHC-Bench once (after a warm-up that compiles and caches) and time it.

    Returns
    -------
    dict
        ``runs``, ``workers``, ``bench_wall_s``, ``simulated_s``,
        ``sim_s_per_wall_s_per_core`` and ``mean_accuracy_pct`` (a checksum of the work).
    """
    from heavecomp.simulation.batch import run_bench

    # warm-up: numba's compiled functions loaded from its cache, tuning caches filled
    run_bench(seeds=(seeds[0],), controllers=BENCH_CONTROLLERS, cases=AHC_BENCH.cases[:1],
              workers=1)
    n_workers = (os.cpu_count() or 1) if workers is None else int(workers)
    t0 = time.perf_counter()
    rows = run_bench(seeds=seeds, controllers=BENCH_CONTROLLERS, workers=n_workers)
    wall = time.perf_counter() - t0
    simulated = sum(r.result.scenario.t_end for r in rows)
    return {
        "runs": len(rows),
        "workers": n_workers,
        "bench_wall_s": wall,
        "simulated_s": simulated,
        "sim_s_per_wall_s_per_core": simulated / wall / n_workers,
        "mean_accuracy_pct": 100.0 * float(np.mean([r.result.metrics.accuracy for r in rows])),
    }


def bench_step(n_steps: int = 100_000, controller: str = "recommended") -> dict:
    """Latency of :meth:`CompiledController.step` over ``n_steps`` calls [us].

    The controller is trained on AHC-Bench S4 in speed mode (100 s of MRU data; for
    ``recommended`` that is its heavier configuration, with the Kalman filter) and then stepped
    with that sea's MRU samples, open loop (the winch encoders read as a winch
    that follows 90 % of the motion), after 1000 warm-up steps. Each call is timed
    with ``time.perf_counter_ns``; the timer's own cost (measured, ~0.1 us) is
    included, so the figures are an upper bound.
    """
    from heavecomp.control.build import build_controller
    from heavecomp.motion import tip_motion

    if n_steps < 100:
        raise HeavecompInputError(f"n_steps must be >= 100, got {n_steps}")
    # speed mode: recommended runs its Kalman filter there as well (the heavier step)
    sc = bench_scenario(AHC_BENCH.cases[3], "speed", 0, t_end=AHC_BENCH.t_on + 60.0)
    sy = sc.system
    k_on = int(round(sc.t_on / sy.dt))
    m = tip_motion(sc.sea, sc.seed, sy.dt, int(round(sc.t_end / sy.dt)) + 1,
                   sy.mru.noise_std, sy.delay, sy.vessel, sy.mru.latency)
    ctrl = build_controller(sy, controller, sc.mode, compiled=True)
    ctrl.observe_many(m.z_meas[:k_on])
    t0 = time.perf_counter()
    ctrl.engage()
    engage_s = time.perf_counter() - t0
    tail = slice(k_on, None)
    z = np.resize(m.z_meas[tail], n_steps + 1000)
    y = 0.9 * np.resize(m.z[tail], n_steps + 1000)
    v = 0.9 * np.resize(m.vz[tail], n_steps + 1000)
    step = ctrl.step
    clock = time.perf_counter_ns
    for i in range(1000):  # warm-up
        step(0.0, z[i], y[i], v[i])
    lat = np.empty(n_steps)
    zl, yl, vl = z[1000:].tolist(), y[1000:].tolist(), v[1000:].tolist()
    for i in range(n_steps):
        a = clock()
        u = step(0.0, zl[i], yl[i], vl[i])
        lat[i] = clock() - a
        if not ctrl.u_min <= u <= ctrl.u_max:  # pragma: no cover - a defect if it happens
            raise RuntimeError(f"command {u} outside the limits")
    overhead = np.empty(1000)
    for i in range(1000):
        a = clock()
        overhead[i] = clock() - a
    lat_us = lat / 1e3
    return {
        "controller": controller,
        "steps": n_steps,
        "step_median_us": float(np.median(lat_us)),
        "step_p99_us": float(np.percentile(lat_us, 99)),
        "step_p999_us": float(np.percentile(lat_us, 99.9)),
        "step_max_us": float(lat_us.max()),
        "timer_overhead_us": float(np.median(overhead) / 1e3),
        "engage_s": engage_s,
        "ar_order": int(ctrl.arrays.a.size),
        "kalman_states": int(ctrl.arrays.kf_x.size) if ctrl._py.uses_kalman else 0,
    }


_CHILD = """
import json, resource, sys, time
from heavecomp.scenarios import AHC_BENCH, bench_scenario
from heavecomp.simulation.stream import simulate_long


def status(key):
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) / 1024
    except OSError:
        return None


hours, controller = float(sys.argv[1]), sys.argv[2]
case = AHC_BENCH.cases[3]
warm = bench_scenario(case, "displacement", 0, t_end=AHC_BENCH.t_on + 60.0)
simulate_long(warm, controller)  # loads (or compiles) the compiled functions
# VmHWM, not ru_maxrss: Linux carries ru_maxrss over exec from the parent that forked us
start_peak = status("VmHWM") or resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
base = status("VmRSS")
try:  # Linux: reset the peak-RSS mark, so that VmHWM is the long run's own peak
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")
    reset = True
except OSError:
    reset = False
sc = bench_scenario(case, "displacement", 0, t_end=AHC_BENCH.t_on + hours * 3600.0)
t0 = time.perf_counter()
r = simulate_long(sc, controller)
wall = time.perf_counter() - t0
run_peak = status("VmHWM") if reset else None
process_peak = max(start_peak, run_peak) if run_peak is not None else \
    resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({"hours": hours, "controller": controller, "wall_s": wall,
                  "peak_memory_mb": run_peak if run_peak is not None else process_peak,
                  "run_peak_measured": run_peak is not None,
                  "process_peak_mb": process_peak, "startup_peak_mb": start_peak,
                  "baseline_memory_mb": base, "accuracy_pct": 100 * r.metrics.accuracy,
                  "samples": int(round(sc.t_end / sc.system.dt)) + 1}))
"""


def bench_long(hours: float = 24.0, controller: str = "recommended") -> dict:
    """A ``hours``-long run of ``controller`` (S4, displacement) in a fresh child process.

    Returns ``peak_memory_mb``, the child's peak resident set size during the long
    run (the whole process: interpreter, numpy, numba, the run; on Linux the
    peak mark VmHWM is reset after a short warm-up run, so that a numba compilation
    at start-up is not counted); ``process_peak_mb`` (the peak since the process
    started, start-up included; from VmHWM, since ``ru_maxrss`` carries the parent's
    size over the exec),
    ``baseline_memory_mb`` (resident before the long run), the wall time and the
    accuracy over the whole run.
    """
    require_positive("hours", hours)
    proc = subprocess.run(
        [sys.executable, "-c", _CHILD, repr(float(hours)), controller],
        capture_output=True, text=True, check=False,
    )
    if proc.returncode != 0:
        raise RuntimeError(f"the long run failed: {proc.stderr.strip().splitlines()[-1:]}")
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out["sim_s_per_wall_s"] = hours * 3600.0 / out["wall_s"]
    return out
