"""Command line of heavecomp: reproduce, simulate, compare, predict, bench, live.

The parser is built and heavy modules are imported inside :func:`main`, so that
``heavecomp --help`` stays fast. Bad input gives one line on stderr and exit
status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from heavecomp import __version__
from heavecomp._entry import Parser, out_folder, run_guarded
from heavecomp._validation import (
    HeavecompInputError,
    require_finite,
    require_input_path,
    require_output_path,
)
from heavecomp.controllers import DEFAULT_CONTROLLER, names
from heavecomp.live import cli as live_cli  # standard library only: --help stays fast
from heavecomp.operability import cli as operability_cli  # the same

__all__ = ["main"]

CONTROLLERS = names()  # the registry's names (heavecomp.controllers)
#: the MRU models and inertial classes (heavecomp.system.MRU_MODELS, MRU_ACCURACIES; written
#: here so that the parser needs no physics import, and tested equal)
MRU_MODELS = ("white", "inertial", "ideal")
MRU_ACCURACIES = ("5cm-5pct", "2cm-2pct")


#: How a run's files replace the previous run's in --out (heavecomp._staging), for --help.
_REPLACE_RULE = (" The run writes into a staging folder there and, only once it has finished,"
                 " replaces the files of the previous '{cmd}' run (listed in"
                 " .heavecomp-run-{cmd}.json) as a whole; an interrupted run changes nothing;"
                 " other files in the folder are kept")

#: What `reproduce` runs: AHC-Bench's four controllers and the recommended one (the
#: registry's "bench" tag; heavecomp.readme.REPRODUCE_CONTROLLERS, the tables' columns).
REPRODUCE = names("bench")


def _build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="heavecomp", description=__doc__.splitlines()[0])
    p.add_argument("--version", action="version", version=f"heavecomp {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)

    r = sub.add_parser("reproduce", help="run AHC-Bench, print Tables 1 and 2, write figures")
    r.add_argument("--out", type=out_folder, default=Path("results"),
                   help="output folder (default results)." + _REPLACE_RULE.format(cmd="reproduce"))
    r.add_argument("--seeds", type=int, default=5, help="number of seeds, 1..5 (default 5)")
    r.add_argument("--rig", type=Path, help="your rig (TOML, see `heavecomp init`): its drive,"
                   " vessel, MRU and loop replace AHC-Bench's")

    i = sub.add_parser("init", help="write the default rig as a commented TOML file")
    i.add_argument("file", type=Path, help="the rig file to write, e.g. rig.toml")
    i.add_argument("--force", action="store_true", help="overwrite an existing file")

    s = sub.add_parser("simulate", help="one closed-loop run")
    s.add_argument("--mode", choices=("speed", "displacement"), required=True)
    s.add_argument("--hs", type=float, help="significant wave height [m] (a synthetic sea;"
                   " required unless --motion)")
    s.add_argument("--tp", type=float, help="peak period [s] (default: AHC-Bench Tp for Hs)")
    s.add_argument("--rig", type=Path, help="your rig (TOML, see `heavecomp init`); the"
                   " options below override it")
    s.add_argument("--delay", type=float,
                   help="loop dead time [s], 0-5 (default: the rig's, 0.5); the robust"
                   " controllers' first run at a new dead time tunes them (measured on a"
                   " 2-core AMD EPYC: ~1 s at 0.5 s, ~2 s at 5 s, growing about"
                   " linearly), then it is cached on disk")
    s.add_argument("--controller", help=f"default: the rig's, {DEFAULT_CONTROLLER}; one of "
                   + ", ".join(CONTROLLERS))
    s.add_argument("--mru-noise", type=float,
                   help="MRU noise std [m] (default: the rig's, 0.02; 0 allowed)")
    s.add_argument("--mru-latency", type=float, metavar="S",
                   help="MRU output lag [s] (default: the rig's, 0); the predictors forecast"
                   " the dead time + this ahead")
    s.add_argument("--mru-model", choices=MRU_MODELS,
                   help="MRU model: white (AHC-Bench v2's noise, the default), inertial (built"
                   " like the instrument) or ideal (no error); default: the rig's; one of "
                   + ", ".join(MRU_MODELS))
    s.add_argument("--mru-accuracy", choices=MRU_ACCURACIES,
                   help="the inertial MRU's class (real-time heave error 5 cm or 5 %%, 2 cm or"
                   " 2 %%); default: the rig's, 5cm-5pct; one of " + ", ".join(MRU_ACCURACIES))
    s.add_argument("--heading", type=float,
                   help="wave heading relative to the bow [deg] (180 head seas; default 150)")
    s.add_argument("--spectrum", choices=("jonswap", "pm"), default="jonswap",
                   help="wave spectrum: JONSWAP (default) or Pierson-Moskowitz")
    s.add_argument("--gamma", type=float,
                   help="JONSWAP peak enhancement factor (default 3.3; not with --spectrum pm)")
    s.add_argument("--spreading", type=float, metavar="S",
                   help="short-crested sea: cos-2s directional spreading exponent s > 0"
                   " (wind sea 5-15, swell >= 20; default: long-crested)")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--operator-speed", type=float, default=0.0,
                   help="operator's lowering (+) / lifting (-) speed [m/min]")
    s.add_argument("--fault", choices=("dropout", "spike", "frozen", "bias"),
                   help="inject an MRU fault: no samples, a burst of +-SIZE outliers, a"
                        " frozen output, or a SIZE offset; the JSON's 'fault' says when it"
                        " was detected, the fail-safe, the peak residual and the recovery")
    s.add_argument("--fault-at", type=float, default=400.0, metavar="S",
                   help="when the fault begins [s] (default 400)")
    s.add_argument("--fault-for", type=float, default=2.0, metavar="S",
                   help="how long it lasts [s] (default 2)")
    s.add_argument("--fault-size", type=float, metavar="M",
                   help="outlier size of a spike (default 5 m), offset of a bias (default"
                        " 2 m) [m]")
    s.add_argument("--rao-csv", type=Path,
                   help="your own RAO table (format of heavecomp/data/default_vessel_raos.csv)")
    s.add_argument("--hours", type=float,
                   help="compensate this many hours after the 100 s of training (a long run"
                   " in flat memory; default: the AHC-Bench timeline, 700 s)")
    s.add_argument("--plant", choices=("orifice", "linear"),
                   help="the true drive's valve: the orifice valve (the rig's default) or the"
                   " paper's linear eq. (1)-(4)")
    s.add_argument("--motion", type=Path,
                   help="a measured record (CSV, CDIP netCDF, Spotter CSV) as the motion instead"
                   " of a synthetic sea: its first 100 s train, metrics run to its end")
    s.add_argument("--motion-column", default="heave",
                   help="heave column of a generic CSV record [m] (default: heave)")
    s.add_argument("--motion-time-column", default="time",
                   help="time column of a generic CSV record [s] (default: time)")
    s.add_argument("--motion-scale", type=float, default=1.0,
                   help="factor on the record (e.g. 0.001 for mm; default 1)")
    s.add_argument("--motion-kind", choices=("tip", "vessel"), default="tip",
                   help="the record is the crane tip's vertical motion (default) or the"
                   " vessel's heave at its origin")
    s.add_argument("--out", type=out_folder,
                   help="also write the time series, run.json and run.png into this folder;"
                   " they replace the previous simulate run's files there as a whole"
                   " (.heavecomp-run-simulate.json lists them)")
    s.add_argument("--format", choices=("parquet", "csv"), default="parquet",
                   help="time series format with --out (parquet needs the io extra: pyarrow)")
    s.add_argument("--json", action="store_true", help="print one JSON object")

    c = sub.add_parser("compare", help="every controller on AHC-Bench, delay sweep, robustness")
    c.add_argument("--out", type=out_folder, default=Path("results/compare"),
                   help="output folder (default results/compare)."
                   + _REPLACE_RULE.format(cmd="compare"))
    c.add_argument("--seeds", type=int, default=5, help="number of seeds, 1..5 (default 5)")
    c.add_argument("--rig", type=Path, help="your rig (TOML, see `heavecomp init`)")
    c.add_argument("--quick", action="store_true",
                   help="a smoke run: S2 and S4 only, tau in {0, 0.5, 1} s")

    b = sub.add_parser("bench", help="speed, latency and memory figures, side by side with"
                       " python-control and statsmodels (needs the bench extra)")
    b.add_argument("--json", action="store_true", help="print one JSON object")
    b.add_argument("--out", type=out_folder, help="also write bench.json into this folder")
    b.add_argument("--quick", action="store_true",
                   help="a smoke run with small sizes (figures NOT comparable to the targets)")
    b.add_argument("--check", action="store_true",
                   help="exit 1 if any target is not met, naming the failed targets and the"
                   " CPU (0 if all are met)")
    b.add_argument("--results", type=Path, metavar="BENCH_JSON",
                   help="judge (and show) a bench.json written earlier instead of running"
                   " the suite")

    live_cli.add_parser(sub)
    operability_cli.add_parser(sub)

    m = sub.add_parser("readme", help="rewrite README.md's generated tables from results/"
                       " (written by reproduce and compare)")
    m.add_argument("--results", type=Path, default=Path("results"), help="results folder")
    m.add_argument("--file", type=Path, default=Path("README.md"), help="the README")
    m.add_argument("--check", action="store_true",
                   help="change nothing; exit 1 if the README differs from the results")

    q = sub.add_parser("predict", help="the Fig. 4 AR prediction experiment, or a rolling"
                       " forecast of a measured record (--rolling)")
    q.add_argument("--hs", type=float, help="significant wave height [m] (synthetic sea)")
    q.add_argument("--tp", type=float, help="peak period [s]")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--input", type=Path,
                   help="heave record: CSV with a header and time [s], heave [m]; a CDIP"
                   " netCDF (.nc); or a Sofar Spotter FLT CSV")
    q.add_argument("--time-column", default="time")
    q.add_argument("--heave-column", default="heave")
    q.add_argument("--motion-scale", type=float, default=1.0,
                   help="factor on the --input record's heave (e.g. 0.001 for mm; default 1)")
    q.add_argument("--train", type=float, default=100.0, help="training length [s]")
    q.add_argument("--horizon", type=float,
                   help="forecast length [s] (default 15 s; with --rolling 1 s ahead)")
    q.add_argument("--rolling", action="store_true",
                   help="walk-forward forecast of the whole --input record at --horizon,"
                   " scored against persistence and the paper's AR")
    q.add_argument("--predictor", default="ar-fb-rls",
                   help="with --rolling: persistence, ar, kalman or ar-fb-rls (default:"
                   " ar-fb-rls, the recommended predictor; its earlier name 'recommended' is"
                   " still taken, with a note)")
    q.add_argument("--refit", type=float, default=600.0,
                   help="with --rolling: re-train every REFIT seconds [s] (default 600)")
    q.add_argument("--rig", type=Path, help="your rig (TOML): on a synthetic sea, its vessel,"
                   " MRU noise and period")
    q.add_argument("--out", type=out_folder, help="also write forecast.csv, fig4.png and"
                   " predict.json into this folder (--rolling: predict.json); they replace"
                   " the previous predict run's files there as a whole"
                   " (.heavecomp-run-predict.json lists them)")
    q.add_argument("--json", action="store_true")
    r.set_defaults(func=_reproduce)
    i.set_defaults(func=_init)
    s.set_defaults(func=_simulate)
    c.set_defaults(func=_compare)
    b.set_defaults(func=_bench)
    m.set_defaults(func=_readme)
    q.set_defaults(func=_predict)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``heavecomp`` console script."""
    args = _build_parser().parse_args(argv)
    rc = run_guarded(args.func, args)
    if argv is None:  # the process's own command line: an interrupted one ends now
        from heavecomp._interrupt import exit_if_interrupted

        exit_if_interrupted()
    return rc


# --- simulate -------------------------------------------------------------
def _rig(args: argparse.Namespace):
    """The rig of ``--rig`` (the built-in one without it)."""
    from heavecomp.rig import Rig, load_rig

    if getattr(args, "rig", None) is None:
        return Rig.default()
    rig = load_rig(require_input_path("--rig", args.rig, example="rig.toml",
                                      hint=f"write one with `heavecomp init {args.rig}`"))
    if not getattr(args, "_rig_warned", False):  # once per command, on stderr
        for w in rig.warnings():
            print(f"heavecomp: warning: --rig {args.rig}: {w}", file=sys.stderr)
        args._rig_warned = True
    return rig


def _init(args: argparse.Namespace) -> int:
    from heavecomp._files import write_text_atomic
    from heavecomp.rig import Rig

    path = require_output_path("init", args.file, folder=False, example="rig.toml")
    if path.exists() and not args.force:
        raise HeavecompInputError(f"{path} exists; give --force to overwrite it")
    try:
        write_text_atomic(path, Rig.default().to_toml())
    except OSError as exc:
        raise HeavecompInputError(f"cannot write {path}: {exc.strerror or exc}") from None
    print(f"wrote the default rig to {path}; edit it and pass --rig {path}")
    return 0


def _simulate(args: argparse.Namespace) -> int:
    from heavecomp._validation import require_choice
    from heavecomp.scenarios import AHC_BENCH, Scenario, bench_tp
    from heavecomp.sea import SeaState
    from heavecomp.simulation import simulate

    rig = _rig(args)
    controller = rig.controller.name if args.controller is None else args.controller
    require_choice("--controller", controller, CONTROLLERS)
    controller = rig.controller.spec(controller)  # the preset with the rig's settings
    if args.motion is not None:
        if args.hs is not None or args.tp is not None or args.hours is not None:
            raise HeavecompInputError("--motion replaces the synthetic sea: leave out --hs,"
                                      " --tp and --hours")
        return _simulate_record(args, rig, controller)
    if args.hs is None:
        raise HeavecompInputError("give --hs [m] (a synthetic sea) or --motion FILE (a record)")
    hs = _check_range("--hs", args.hs, HS_MIN, HS_MAX, "m", lo_open=False)
    tp = bench_tp(hs) if args.tp is None else _check_range("--tp", args.tp, *TP_RANGE, "s",
                                                            lo_open=False)
    _require_steepness(hs, tp, args.tp is None)
    heading = AHC_BENCH.heading if args.heading is None else math.radians(
        require_finite("--heading [deg]", args.heading))
    if args.spectrum == "pm" and args.gamma is not None:
        raise HeavecompInputError("--gamma is JONSWAP's; leave it out with --spectrum pm")
    gamma = AHC_BENCH.gamma if args.gamma is None else args.gamma
    if not (math.isfinite(gamma) and 1.0 <= gamma <= GAMMA_MAX):
        raise HeavecompInputError(f"--gamma must be in [1, {GAMMA_MAX:g}] (1 is"
                                  f" Pierson-Moskowitz), got {gamma:g}")
    spreading = None
    if args.spreading is not None:
        spreading = args.spreading
        if not (math.isfinite(spreading) and 0.0 < spreading <= 1000.0):
            raise HeavecompInputError(
                f"--spreading must be in (0, 1000] (the cos-2s exponent s), got {spreading}")
    sea = SeaState(hs=hs, tp=tp, gamma=gamma, heading=heading, spectrum=args.spectrum,
                   spreading=spreading)
    system = _run_system(args, rig)
    timeline = {}
    if args.hours is not None:
        hours = _check_range("--hours", args.hours, 0.0, HOURS_MAX, "h")
        timeline = {"t_end": AHC_BENCH.t_on + 3600.0 * hours}
    sc = Scenario(sea=sea, mode=args.mode, seed=args.seed, system=system,
                  operator_speed=args.operator_speed / 60.0, fault=_fault(args), **timeline)
    _require_run_memory(args, sc)
    _prepare_out(args)  # before the run, not after it
    if args.hours is not None:  # long run: piecewise, metrics streamed, flat memory
        from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

        from heavecomp._console import console as _console
        from heavecomp.simulation.stream import simulate_long

        con = _console(stderr=True)
        with Progress(TextColumn("simulated {task.completed:.0f} of {task.total:.0f} s"),
                      BarColumn(), TimeRemainingColumn(), console=con, transient=True,
                      disable=not con.is_terminal) as bar:  # a log file gets no blank line
            task = bar.add_task("run", total=sc.t_end)
            res = simulate_long(sc, controller,
                                progress=lambda t_s: bar.update(task, completed=t_s))
    else:
        res = simulate(sc, controller,
                       keep_traces=args.out is not None or sc.fault is not None)
    out = _run_summary(sc, res, rig, hs, tp, AHC_BENCH.version, {
        "heading_deg": math.degrees(sea.heading), "spectrum": sea.spectrum,
        "gamma": sea.gamma if sea.spectrum == "jonswap" else None,
        "spreading_s": sea.spreading})
    if sc.fault is not None:
        out["fault"] = _fault_report(sc, controller, res)
    heading = (f"{controller.name} {sc.mode} Hs={hs:g} m Tp={tp:g} s tau={sc.system.delay:g} s"
               f" seed={sc.seed}")
    rc = _print_run(args, out, heading, res.ar_order)
    if args.out is not None:
        _write_outputs(args, out, res, res.motion, sc)
    return rc


def _require_steepness(hs: float, tp: float, default_tp: bool) -> None:
    """A sea steeper than DNV-RP-C205 sec. 3.5.5 allows: one line naming the options."""
    from heavecomp.sea import require_steepness

    require_steepness(hs, tp, "--hs (with AHC-Bench's Tp for it; give --tp)" if default_tp
                      else "--hs/--tp")


def _fault(args: argparse.Namespace):
    """``--fault``: the MRU fault to inject (None without it)."""
    if args.fault is None:
        if args.fault_size is not None:
            raise HeavecompInputError("--fault-size needs --fault spike or --fault bias")
        return None
    from heavecomp.scenarios import SensorFault

    size = args.fault_size
    if size is None:
        size = 5.0 if args.fault == "spike" else 2.0
    return SensorFault(args.fault, args.fault_at, args.fault_for, size)  # (checks them)


def _fault_report(sc, controller, res) -> dict:
    """The ``fault`` object of ``simulate --json``: what the controller made of the fault."""
    import numpy as np

    from heavecomp.simulation.faults import fault_report
    from heavecomp.simulation.traces import FAULT

    out = {"faults": res.metrics.faults, "fault_fraction": res.metrics.fault_fraction}
    tr = res.traces
    if tr is None:  # a long run keeps no traces: the counts only
        return out
    motion = res.motion
    t = tr.t
    # the operator's travel as delivered (tau late), as the metrics take it
    late = t - sc.system.delay - sc.t_on
    op_y = res.metrics.operator_speed * np.maximum(late, 0.0)
    op_v = np.where(late >= 0.0, res.metrics.operator_speed, 0.0)
    disp = motion.z - (tr.y - op_y)
    comp = motion.vz - (tr.v - op_v) if sc.speed_mode else disp
    rep = fault_report(sc.fault, t, comp, tr.flags, FAULT,
                       displacement=disp if sc.speed_mode else None)
    return {**out, **rep, "residual_unit": "m/s" if sc.speed_mode else "m"}


#: The --hs range [m] and the --tp range [s] of a synthetic sea (simulate, predict): below
#: HS_MIN the sea is lost in any MRU's noise and the metrics are undefined.
HS_MIN = 0.01
HS_MAX = 30.0
TP_RANGE = (1.0, 40.0)
#: Largest --mru-noise [m] (a noise std above it hides any sea).
NOISE_MAX = 5.0
#: Largest JONSWAP --gamma [-].
GAMMA_MAX = 20.0
#: Longest --hours [h]: the scenario's longest timeline (1e7 s) less the training.
HOURS_MAX = (1e7 - 100.0) / 3600.0
#: Memory of one simulated sample [bytes]: traces, tip motion and the engine's arrays
#: (about 30 float64 arrays of the run's length; a streamed run holds one piece).
RUN_BYTES_PER_SAMPLE = 256
#: Memory of one sample of a `predict` synthetic record [bytes] (its tip motion, the
#: 10 Hz block means and the AR's regressors; measured peak about 120-220 B).
PREDICT_BYTES_PER_SAMPLE = 256


def _require_run_memory(args: argparse.Namespace, sc) -> None:
    """Refuse a run whose arrays cannot fit in the available memory (before the run)."""
    from heavecomp._budget import require_memory

    if args.hours is not None:  # simulate_long holds one piece (600 s) at a time
        import inspect

        from heavecomp.simulation.stream import simulate_long

        chunk = float(inspect.signature(simulate_long).parameters["chunk_s"].default)
        n = int(min(chunk, sc.t_end) / sc.system.dt) + 1
        what, detail = f"--hours {args.hours:g}", f"{n:,} samples of one streamed piece"
    else:
        n = int(sc.t_end / sc.system.dt) + 1
        what, detail = f"a run of {sc.t_end:g} s", f"{n:,} samples of traces"
    require_memory(what, n * RUN_BYTES_PER_SAMPLE, detail,
                   "use a rig with a longer loop.period or a shorter --hours")


def _prepare_out(args: argparse.Namespace) -> None:
    """``--out``: the folder made and checked before the run, so that no result is lost."""
    if args.out is None:
        return
    if args.format == "parquet":
        _require_pyarrow()
    from heavecomp.outputs import prepare_folder

    prepare_folder(args.out)


def _require_pyarrow() -> None:
    """One line, before any work, if Parquet output is asked for without pyarrow."""
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        raise HeavecompInputError(
            "--format parquet needs pyarrow: pip install 'heavecomp[io]', or give --format csv"
        ) from None


def _write_outputs(args: argparse.Namespace, out: dict, res, motion, sc) -> None:
    """``--out DIR``: the run's files (heavecomp.outputs), listed on stderr."""
    from heavecomp.outputs import write_run

    with _staged(args.out, "simulate", args) as stage:
        written = write_run(stage, _json_safe(out), res.traces, motion, sc, args.format)
    paths = [args.out / p.relative_to(stage) for p in written]
    note = "" if res.traces is not None else " (a long run keeps no time series)"
    print(f"wrote {', '.join(str(p) for p in paths)}{note}", file=sys.stderr)


def _run_summary(sc, res, rig, hs: float, tp: float, benchmark: str | None,
                 extra: dict) -> dict:
    """The JSON object of one run (``simulate --json``): what ran, every figure, the rig."""
    vessel = sc.system.vessel
    g = res.gains
    exceeded = sc.system.winch.exceeded(res.metrics.max_pressure, res.metrics.max_speed)
    for w in exceeded:  # the run's own: said now, after it (the others were, before it)
        print(f"heavecomp: warning: {w}", file=sys.stderr)
    record = [f"--motion: {w}" for w in extra.get("motion_warnings", ())]
    rig_warnings = [f"--rig: {w}" for w in rig.warnings()]
    return {
        "mode": sc.mode, "hs_m": hs, "tp_s": tp, "delay_s": sc.system.delay, **extra,
        "mru_noise_m": sc.system.mru.noise_std, "mru_latency_s": sc.system.mru.latency,
        "mru": sc.system.mru.report(1.0 / sc.system.dt),
        "mru_heave_error_m": res.metrics.mru_heave_error,
        "controller": res.controller, "fallback": res.fallback, "seed": sc.seed,
        "t_end_s": sc.t_end, "plant": sc.system.plant_kind, **res.metrics.report(),
        "ar_order": res.ar_order, "kp": g.kp, "ti_s": g.ti if math.isfinite(g.ti) else None,
        "td_s": g.td, "vessel": "default" if vessel is None else vessel.name,
        "benchmark": benchmark, "heavecomp_version": res.version, "rig": rig.summary(),
        "warnings": [*rig_warnings, *record, *exceeded],
    }


def _run_system(args: argparse.Namespace, rig):
    """The rig's :class:`heavecomp.system.System` with the command line's overrides, checked."""
    system = rig.system()
    if args.seed < 0:
        raise HeavecompInputError(f"--seed must be >= 0, got {args.seed}")
    changes: dict = {}
    if args.rao_csv is not None:
        from dataclasses import replace

        from heavecomp.vessel import load_rao_csv

        path = require_input_path("--rao-csv", args.rao_csv)
        changes["vessel"] = replace(system.crane_vessel(), name=str(path),
                                    raos=load_rao_csv(path))
    if args.delay is not None:
        changes["delay"] = _check_range("--delay", args.delay, 0.0, 5.0, "s", lo_open=False)
    if args.mru_noise is not None:
        changes["noise_std"] = _check_range("--mru-noise", args.mru_noise, 0.0, NOISE_MAX, "m",
                                            lo_open=False)
    if args.mru_latency is not None:
        changes["mru_latency"] = _check_range("--mru-latency", args.mru_latency, 0.0, 2.0, "s",
                                              lo_open=False)
    if args.plant is not None:
        changes["plant_kind"] = args.plant
    for option, key in (("mru_model", "mru_model"), ("mru_accuracy", "mru_accuracy")):
        if getattr(args, option, None) is not None:
            changes[key] = getattr(args, option)
    max_speed = system.winch.spec.max_speed * 60.0
    if not abs(require_finite("--operator-speed", args.operator_speed)) <= max_speed:
        raise HeavecompInputError(
            f"--operator-speed must be within +-{max_speed:g} m/min (the winch's top speed),"
            f" got {args.operator_speed:g} m/min")
    return system.with_(**changes) if changes else system


def _json_safe(obj: object) -> object:
    """NaN and infinities as null: valid JSON (:func:`heavecomp._files.json_safe`)."""
    from heavecomp._files import json_safe

    return json_safe(obj)


def _print_run(args: argparse.Namespace, out: dict, heading: str, ar_order: int) -> int:
    """A run's figures: one JSON object (--json) or lines for a person.

    The lines lead with what the load does in metres (the residual's heights beside the
    uncompensated tip's), then Pc or Hc by name, then the rest (issue 19, item 8)."""
    if args.json:
        print(json.dumps(_json_safe(out), allow_nan=False))
        return 0
    print(f"{heading}:")
    for line in _residual_lines(out):
        print(f"  {line}")
    for line in _accuracy_lines(out):
        print(f"  {line}")
    for k in ("residual_drift_m", "rms_efficiency_pct", "max_stroke_m", "max_speed_m_per_min",
              "max_pressure_bar", "relief_fraction", "end_stop_fraction",
              "spool_saturation_fraction", "speed_limit_fraction", "stroke_guard_fraction",
              "limit_fraction"):
        print(f"  {k} = {out[k]:.4g}")
    ti = "inf" if out["ti_s"] is None else f"{out['ti_s']:.4g} s"
    print(f"  PID (tuned by 4.2): K_P = {out['kp']:.4g}, T_I = {ti}, T_D = {out['td_s']:.4g} s")
    if ar_order:
        print(f"  AR order (AIC, eq. 27) = {ar_order}")
    if out.get("fallback"):
        print(f"  fallback: {out['fallback']}")
    for note in out.get("motion_notes", ()):
        print(f"  record: {note}")
    for w in out.get("warnings", ()):
        print(f"  warning: {w}")
    return 0


def _residual_lines(out: dict) -> list[str]:
    """The load's residual motion in metres beside the tip's: heights, then amplitudes."""
    rows = (("load (hook) residual", out["residual_significant_height_m"],
             out["residual_max_height_m"]),
            ("crane tip, uncompensated", out["tip_significant_m"], out["tip_max_height_m"]))
    return [
        f"{'motion [m], crest to trough':<28} {'significant height':>18} {'largest height':>15}",
        *(f"  {name:<26} {sig:>12.3f} (4 std) {big:>15.3f}" for name, sig, big in rows),
        f"residual amplitudes: significant {out['residual_significant_amplitude_m']:.3f} m"
        f" (2 std), largest {out['residual_max_amplitude_m']:.3f} m (max |residual|)",
    ]


def _accuracy_lines(out: dict) -> list[str]:
    """Pc or Hc by name, the information limit beside it; speed mode adds the position
    residual (Hc scores the winch's speed; the load's displacement is what a lift sees)."""
    speed = out["mode"] == "speed"
    name = "Hc (speed accuracy, eq. 29)" if speed else "Pc (displacement accuracy, eq. 30)"
    info = out["information_limit_pct"]
    limit = "" if not math.isfinite(info) else f" (information limit {info:.2f} %)"
    lines = [f"{name} = {out['accuracy_pct']:.2f} %{limit}"]
    if speed:
        lines.append(f"  position residual beside Hc: significant height"
                     f" {out['residual_significant_height_m']:.3f} m (4 std), largest height"
                     f" {out['residual_max_height_m']:.3f} m")
    return lines


def _simulate_record(args: argparse.Namespace, rig, controller: Any) -> int:
    """``simulate --motion FILE``: a measured record through the closed loop."""
    from heavecomp._budget import require_memory
    from heavecomp.scenarios import AHC_BENCH, Scenario
    from heavecomp.sea import SeaState
    from heavecomp.simulation import simulate
    from heavecomp.simulation.measured import record_motion

    system = _run_system(args, rig)
    if system.mru.model == "inertial":
        raise HeavecompInputError(
            "an inertial MRU needs the motion before a record to start its heave filter"
            " (its warm-up): run a measured record with --mru-model white or ideal")
    scale = _motion_scale(args)
    record = _read_record("--motion", args.motion, args.motion_time_column, args.motion_column,
                          "--motion-time-column/--motion-column")
    record, warnings = _screen_record("--motion", record, scale=scale,
                                      column_option="--motion-column",
                                      scale_option="--motion-scale")
    n = int(record.duration_s / system.dt) + 1  # at most: the whole record
    require_memory(f"--motion {args.motion}", n * RUN_BYTES_PER_SAMPLE,
                   f"a run of up to {record.duration_s:g} s, {n:,} samples of traces",
                   "give a shorter record (split the file)")
    mm = record_motion(record, system.dt, system.mru.white_noise, system.delay, args.seed,
                       kind=args.motion_kind, scale=scale, latency=system.mru.latency,
                       screen=False)
    t_on, t_metric = AHC_BENCH.t_on, AHC_BENCH.t_metric
    if mm.duration < t_metric + 60.0:
        where = f" ({mm.stretch})" if mm.stretch else ""
        raise HeavecompInputError(
            f"--motion: {args.motion}: {mm.duration:.0f} s of record usable{where}; a run"
            f" needs at least {t_metric + 60.0:.0f} s ({t_on:g} s of training, metrics from"
            f" {t_metric:g} s): give a longer record")
    _warn("--motion", warnings)
    hs, tp = mm.sea_estimate()
    sea = SeaState(hs=hs, tp=tp)  # nominal: what the record measures (not used to synthesise)
    sc = Scenario(sea=sea, mode=args.mode, seed=args.seed, system=system, t_end=mm.duration,
                  operator_speed=args.operator_speed / 60.0)
    _prepare_out(args)
    res = simulate(sc, controller, motion=mm.motion, keep_traces=args.out is not None)
    out = _run_summary(sc, res, rig, hs, tp, None, {
        "motion_file": str(args.motion), "motion_rate_hz": mm.rate_hz,
        "motion_kind": args.motion_kind, "motion_scale": args.motion_scale,
        "motion_method": mm.method, "motion_notes": list(mm.notes),
        "motion_warnings": list(warnings)})
    heading = (f"{controller.name} {sc.mode} on {args.motion} ({mm.duration:.0f} s, Hs {hs:.2f} m,"
               f" Tp {tp:.1f} s) tau={sc.system.delay:g} s seed={sc.seed}")
    rc = _print_run(args, out, heading, res.ar_order)
    if args.out is not None:
        _write_outputs(args, out, res, mm.motion, sc)
    return rc


# --- predict --------------------------------------------------------------
def _check_range(option: str, value: float, lo: float, hi: float, unit: str,
                 lo_open: bool = True) -> float:
    """``value`` of ``option`` finite and in its range, or one line in the user's unit."""
    ok = math.isfinite(value) and (value > lo if lo_open else value >= lo) and value <= hi
    if not ok:
        bracket = "(" if lo_open else "["
        raise HeavecompInputError(f"{option} must be in {bracket}{lo:g}, {hi:g}] {unit},"
                                  f" got {value:g} {unit}")
    return float(value)


def _require_samples(train: float, horizon: float, period: float, what: str) -> None:
    """--train of at least 4 samples and --horizon of at least one, at ``period`` [s]."""
    if train < 4 * period:
        raise HeavecompInputError(f"--train must be at least 4 sample periods {what}"
                                  f" ({4 * period:g} s), got {train:g} s")
    if horizon < period:
        raise HeavecompInputError(f"--horizon must be at least one sample period {what}"
                                  f" ({period:g} s), got {horizon:g} s")


def _read_record(option: str, path: Path, time_column: str, heave_column: str,
                 column_options: str = "--time-column/--heave-column"):
    """``read_record``, its one-line error prefixed with the option that named the file
    (``column_options``: the command's options that name a CSV's columns)."""
    from heavecomp.io import read_record

    path = require_input_path(option, path, hint="give the path of a heave record")
    try:
        return read_record(path, time_column, heave_column, column_options=column_options)
    except HeavecompInputError as exc:
        raise HeavecompInputError(f"{option}: {exc}") from None


def _scaled(record, scale: float):
    """``predict --input``'s record times ``--motion-scale`` (itself when it is 1)."""
    if scale == 1.0:
        return record
    from heavecomp.io import HeaveRecord

    return HeaveRecord(record.t, record.z * scale, record.dt, record.source,
                       (*record.notes, f"heave scaled by --motion-scale {scale:g}"),
                       n_infinite=record.n_infinite)


def _motion_scale(args: argparse.Namespace) -> float:
    """``--motion-scale``, finite and not 0."""
    scale = require_finite("--motion-scale", args.motion_scale)
    if scale == 0.0:
        raise HeavecompInputError("--motion-scale must not be 0")
    return scale


def _screen_record(option: str, record, **kw: Any):
    """``screen_record`` (the plausibility gate and the checks every record gets), its
    one-line refusal prefixed with ``option``: ``(record, warnings)``."""
    from heavecomp.simulation.measured import screen_record

    try:
        return screen_record(record, **kw)
    except HeavecompInputError as exc:
        raise HeavecompInputError(f"{option}: {exc}") from None


def _warn(option: str, warnings) -> None:
    """Each of a record's warnings as one line on stderr (after every refusal check)."""
    for w in warnings:
        print(f"heavecomp: warning: {option}: {w}", file=sys.stderr)


def _predict(args: argparse.Namespace) -> int:
    from heavecomp.experiments import predict_series, prediction_case
    from heavecomp.scenarios import AHC_BENCH, bench_tp
    from heavecomp.sea import SeaState

    _check_range("--train", args.train, 0.0, 1e5, "s")
    if args.horizon is not None:
        _check_range("--horizon", args.horizon, 0.0, 3600.0, "s")
    if args.seed < 0:
        raise HeavecompInputError(f"--seed must be a whole number >= 0, got {args.seed}")
    if args.hs is not None:
        _check_range("--hs", args.hs, HS_MIN, HS_MAX, "m", lo_open=False)
    if args.tp is not None:
        _check_range("--tp", args.tp, *TP_RANGE, "s", lo_open=False)
    if args.rolling:
        _check_range("--refit", args.refit, 1.0, 1e7, "s", lo_open=False)
    if args.out is not None:
        from heavecomp.outputs import prepare_folder

        prepare_folder(args.out)  # before the work: nothing computed is lost to a bad folder
    if args.rolling:
        return _predict_rolling(args)
    horizon = 15.0 if args.horizon is None else args.horizon
    train = args.train
    if args.input is not None:
        if args.hs is not None or args.tp is not None:
            raise HeavecompInputError("give either --input FILE or --hs/--tp, not both")
        rec = _read_record("--input", args.input, args.time_column, args.heave_column)
        rec, warnings = _screen_record("--input", _scaled(rec, _motion_scale(args)),
                                       column_option="--heave-column",
                                       scale_option="--motion-scale")
        segs = rec.segments(train + horizon)
        if not segs:
            raise HeavecompInputError(
                f"--input: {args.input}: no clean run of train + horizon ="
                f" {train + horizon:.1f} s ({rec.gaps} gap(s) of NaN/missing samples or time"
                f" jumps; longest clean run {rec.longest_segment_s():.1f} s); shorten --train"
                " or --horizon"
            )
        _require_samples(train, horizon, rec.dt, "of --input")
        _warn("--input", warnings)
        a, b = segs[0]
        z = rec.z[a:b]
        case = predict_series(z, z, rec.dt, train, horizon, label=str(args.input))
        source = {"input": str(args.input), "sample_period_s": rec.dt, "gaps": rec.gaps,
                  "segment_start_s": float(rec.t[a] - rec.t[0]),
                  "segment_end_s": float(rec.t[b - 1] - rec.t[0] + rec.dt),
                  "record_s": float(rec.duration_s + rec.dt), "notes": list(rec.notes),
                  "warnings": list(warnings)}
    else:
        if args.hs is None:
            raise HeavecompInputError("give --hs (and optionally --tp) or --input FILE")
        from heavecomp._budget import require_memory

        hs = args.hs
        tp = bench_tp(hs) if args.tp is None else args.tp
        _require_steepness(hs, tp, args.tp is None)
        sea = SeaState(hs=hs, tp=tp, heading=AHC_BENCH.heading)
        rig_dt = float(_rig(args).system().dt)
        _require_samples(train, horizon, 10 * rig_dt, "of the 10-sample block means")
        n = int((train + horizon) / rig_dt) + 1
        require_memory(f"--train {train:g} --horizon {horizon:g}", n * PREDICT_BYTES_PER_SAMPLE,
                       f"{n:,} samples of synthetic motion at {1 / rig_dt:g} Hz",
                       "give a shorter --train or --horizon")
        case = prediction_case(sea, args.seed, args.train, horizon,
                               label=f"Hs={hs:g} m Tp={tp:g} s seed {args.seed}",
                               system=_rig(args).system())
        source = {"hs_m": hs, "tp_s": tp, "seed": args.seed, "sample_period_s": case.dt}
    out = {
        **source, "train_s": args.train, "horizon_s": horizon, "order": case.order,
        "coefficients": [float(a) for a in case.coefficients], "error_pct": 100 * case.error,
    }
    if args.out is not None:
        from heavecomp.outputs import write_prediction

        with _staged(args.out, "predict", args) as stage:
            written = write_prediction(stage, _json_safe(out), case)
        paths = [args.out / p.relative_to(stage) for p in written]
        print(f"wrote {', '.join(str(p) for p in paths)}", file=sys.stderr)
    if args.json:
        print(json.dumps(_json_safe(out), allow_nan=False))
    else:
        where = ""
        if args.input is not None and out["gaps"]:
            where = (f" (first clean run long enough, {out['segment_start_s']:.1f} s to"
                     f" {out['segment_end_s']:.1f} s of the record's {out['record_s']:.0f} s;"
                     f" {out['gaps']} gap(s): missing samples or time jumps)")
        print(f"{case.label}{where}: AR({case.order}) trained on {args.train:g} s, "
              f"{horizon:g} s forecast error {out['error_pct']:.2f} %"
              " (sum|forecast-true| / sum|true|)")
    return 0


def _predict_rolling(args: argparse.Namespace) -> int:
    """``predict --rolling``: the chosen predictor, persistence and AR on one record."""
    from heavecomp._validation import require_choice
    from heavecomp.predict.rolling import (
        DEFAULT_PREDICTOR,
        PREDICTORS,
        RENAMED_PREDICTORS,
        make_predictor,
        rolling_forecast,
    )

    if args.input is None:
        raise HeavecompInputError("--rolling needs --input FILE (a measured heave record)")
    if args.hs is not None or args.tp is not None:
        raise HeavecompInputError("give either --input FILE or --hs/--tp, not both")
    name = RENAMED_PREDICTORS.get(args.predictor, args.predictor)  # an earlier name, for now
    name = require_choice("--predictor", name, PREDICTORS)
    horizon = 1.0 if args.horizon is None else args.horizon  # checked by _predict
    train, refit = args.train, args.refit
    make_predictor(name)  # fails early, with one line, if it is not available
    rec = _read_record("--input", args.input, args.time_column, args.heave_column)
    rec, warnings = _screen_record("--input", _scaled(rec, _motion_scale(args)),
                                   column_option="--heave-column", scale_option="--motion-scale")
    if horizon < 0.5 * rec.dt:
        raise HeavecompInputError(f"--horizon must be at least half a sample period of --input"
                                  f" ({0.5 * rec.dt:g} s), got {horizon:g} s")
    names = [name] + [n for n in ("persistence", "ar") if n != name]
    results = {n: rolling_forecast(rec, n, horizon, train, refit) for n in names}
    _warn("--input", warnings)
    if name != args.predictor:  # after every refusal check, as the warnings
        print(f"heavecomp: note: --predictor {args.predictor} is now called {name}; the old"
              " name will go", file=sys.stderr)
    chosen = results[name]
    out: dict[str, object] = {
        "input": str(args.input), **chosen.as_dict(),
        "predictor": name, "recommended": DEFAULT_PREDICTOR,
        "sample_rate_hz": rec.sample_rate_hz, "record_samples": len(rec),
    }
    for n in ("persistence", "ar"):
        out[f"{n}_error_pct"] = results[n].error_pct
        out[f"{n}_rms_error_m"] = results[n].rms_error_m
    out["results"] = {n: r.as_dict() for n, r in results.items()}
    out["notes"] = list(rec.notes)
    out["warnings"] = list(warnings)
    if args.out is not None:
        from heavecomp.outputs import write_prediction

        with _staged(args.out, "predict", args) as stage:
            written = write_prediction(stage, _json_safe(out))
        paths = [args.out / p.relative_to(stage) for p in written]
        print(f"wrote {', '.join(str(p) for p in paths)}", file=sys.stderr)
    if args.json:
        print(json.dumps(_json_safe(out), allow_nan=False))
        return 0
    print(f"{args.input}: {rec.sample_rate_hz:.6g} Hz, {len(rec)} samples, {rec.gaps} gap(s);"
          f" horizon {horizon:g} s -> {chosen.steps} sample(s) = {chosen.horizon_used_s:.4g} s;"
          f" train {train:g} s, refit every {refit:g} s, {len(chosen.segments)} segment(s)")
    print(f"  {'predictor':<24} {'samples':>8} {'error_pct':>10} {'rms_error_m':>12}")
    for n, r in results.items():
        print(f"  {n:<24} {r.samples:>8d} {r.error_pct:>10.2f} {r.rms_error_m:>12.4f}")
    print("  error_pct = 100 sum|forecast - measured| / sum|measured| (Fig. 4 measure)")
    print("reader notes:")
    for note in rec.notes:
        print(f"  - {note}")
    return 0


# --- reproduce ------------------------------------------------------------
def _output_and_seeds(args: argparse.Namespace) -> tuple[Path, tuple[int, ...]]:
    """Validate --seeds and create --out: (output folder, AHC-Bench seeds to run)."""
    from heavecomp.scenarios import AHC_BENCH

    if not 1 <= args.seeds <= len(AHC_BENCH.seeds):
        raise HeavecompInputError(f"--seeds must be in 1..{len(AHC_BENCH.seeds)}, got {args.seeds}")
    from heavecomp.outputs import prepare_folder

    prepare_folder(args.out)
    return args.out, AHC_BENCH.seeds[: args.seeds]


def _staged(out: Path, command: str, args: argparse.Namespace, **meta: Any):
    """``command``'s files go to a staging folder in ``out`` and replace its previous run's
    files as a whole only when the command has finished (:mod:`heavecomp._staging`)."""
    from heavecomp._staging import staged_run

    options = {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()
               if k not in ("func", "command") and isinstance(v, (str, int, float, bool, Path,
                                                                  type(None)))}
    return staged_run(out, command, {"options": options, **meta})


def _reproduce(args: argparse.Namespace) -> int:
    rig = _rig(args)
    out, seeds = _output_and_seeds(args)
    with _staged(out, "reproduce", args, seeds=list(seeds)) as stage:
        n_runs, wall = _reproduce_into(stage, rig, seeds)
    print(f"{n_runs} runs in {wall:.1f} s; tables, summary.json and figures in {out}/")
    return 0


def _reproduce_into(out: Path, rig: Any, seeds: tuple[int, ...]) -> tuple[int, float]:
    """Run reproduce, its files written into ``out``: (runs, wall time [s])."""
    from rich.progress import Progress

    from heavecomp import experiments, reporting
    from heavecomp.scenarios import AHC_BENCH

    t0 = time.perf_counter()
    with Progress(transient=True) as bar:
        task = bar.add_task("AHC-Bench", total=None)

        def tick(done: int, total: int, label: str) -> None:
            bar.update(task, completed=done, total=total, description=label)

        rows = experiments.run_bench(
            seeds=seeds, controllers=REPRODUCE, progress=tick, workers=None,
            system=rig.system(),
        )
    wall = time.perf_counter() - t0
    summary = experiments.summarise(rows)
    cols = reporting.TABLE_COLUMNS
    reporting.write_csv(out / "table1.csv", reporting.paper_table(summary, "speed"), cols)
    reporting.write_csv(out / "table2.csv", reporting.paper_table(summary, "displacement"), cols)
    runs = [
        {"case": r.case.case, "mode": r.mode, "controller": r.controller, "seed": r.seed,
         **r.result.metrics.as_dict(), "ar_order": r.result.ar_order}
        for r in rows
    ]
    tuning = experiments.tuning_records(rig.system())
    reporting.write_json(out / "summary.json", {
        "benchmark": AHC_BENCH.version, "seeds": list(seeds), "wall_time_s": wall,
        "rig": rig.summary(), "tuning": tuning, "tables": summary, "runs": runs,
    })
    for t in tuning:
        ti = "inf" if t["ti_s"] is None else f"{t['ti_s']:.4g} s"
        print(f"PID tuned by 4.2 for {t['mode']} mode, {t['loop']}: K_P = {t['kp']:.4g},"
              f" T_I = {ti}, T_D = {t['td_s']:.4g} s")
    ctrls = REPRODUCE
    reporting.print_table(summary, "speed",
                          "Table 1: speed compensation accuracy Hc (eq. 29)", ctrls)
    reporting.print_table(summary, "displacement",
                          "Table 2: displacement compensation accuracy Pc (eq. 30)", ctrls)
    diagnosis = experiments.noise_diagnosis(rig.system())
    reporting.print_noise_diagnosis(diagnosis)
    reporting.write_csv(out / "diagnosis_noise.csv", diagnosis, list(diagnosis[0]))
    reporting.plot_paper_figures(experiments.paper_figures(rig.system()), out)
    return len(rows), wall


# --- compare --------------------------------------------------------------
def _compare(args: argparse.Namespace) -> int:
    rig = _rig(args)
    out, seeds = _output_and_seeds(args)
    with _staged(out, "compare", args, seeds=list(seeds)) as stage:
        n_runs, wall = _compare_into(stage, rig, seeds, args.quick)
    print(f"compare: {n_runs} bench runs + sweep + robustness in {wall:.1f} s; files in {out}/")
    return 0


def _compare_into(out: Path, rig: Any, seeds: tuple[int, ...], quick: bool
                  ) -> tuple[int, float]:
    """Run compare, its files written into ``out``: (bench runs, wall time [s])."""
    from rich.progress import Progress

    from heavecomp import experiments, reporting
    from heavecomp.scenarios import AHC_BENCH

    system = rig.system()
    ctrls = experiments.COMPARE_CONTROLLERS
    t0 = time.perf_counter()
    with Progress(transient=True) as bar:
        task = bar.add_task("compare", total=None)

        def tick(done: int, total: int, label: str) -> None:
            bar.update(task, completed=done, total=total, description=label)

        cases = AHC_BENCH.cases[1:4:2] if quick else AHC_BENCH.cases
        delays = (0.0, 0.5, 1.0) if quick else experiments.SWEEP_DELAYS
        rows = experiments.run_bench(
            seeds=seeds, controllers=ctrls, cases=cases, progress=tick, workers=None,
            system=system,
        )
        summary = experiments.summarise(rows)
        cols = reporting.TABLE_COLUMNS
        reporting.write_csv(out / "compare.csv", summary, ("mode", "case", *cols[:-2]))
        reporting.plot_compare_bars(summary, ctrls, out / "compare.png")
        sweep = experiments.delay_sweep(delays=delays, seeds=seeds, progress=tick,
                                        system=system)
        reporting.write_csv(out / "delay_sweep.csv", sweep, list(sweep[0]))
        reporting.plot_delay_sweep(sweep, out / "delay_sweep.png")
        robust = experiments.robustness(cases=cases, progress=tick, system=system)
        reporting.write_csv(out / "robustness.csv", robust, list(robust[0]))
    wall = time.perf_counter() - t0
    for mode, title in (("speed", "Hc (eq. 29)"), ("displacement", "Pc (eq. 30)")):
        reporting.print_table(summary, mode, f"All controllers, {mode} mode, {title}", ctrls)
    reporting.print_delay_sweep(sweep, delays, ctrls)
    reporting.print_robustness(robust)
    return len(rows), wall


# --- readme ---------------------------------------------------------------
def _readme(args: argparse.Namespace) -> int:
    from heavecomp import readme

    require_input_path("--file", args.file, example="README.md")
    try:
        text = args.file.read_text(encoding="utf-8")
    except OSError as exc:
        raise HeavecompInputError(f"--file: cannot read {args.file}: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise HeavecompInputError(f"--file {args.file}: not a UTF-8 text file (byte"
                                  f" {exc.start})") from None
    require_input_path("--results", args.results, folder=True,
                       hint="give the folder that `heavecomp reproduce` wrote")
    new = readme.update(text, readme.blocks(args.results))
    if args.check:
        if new != text:
            print(f"{args.file} differs from {args.results}/: run 'heavecomp readme'",
                  file=sys.stderr)
            return 1
        print(f"{args.file} agrees with {args.results}/")
        return 0
    if new != text:
        from heavecomp._files import write_text_atomic

        write_text_atomic(args.file, new)
    print(f"{args.file}: generated blocks written from {args.results}/")
    return 0


# --- bench ----------------------------------------------------------------
def _bench(args: argparse.Namespace) -> int:
    import json

    from heavecomp.bench.suite import run_suite

    def say(name: str) -> None:
        if not args.json:
            print(f"bench: {name} ...", file=sys.stderr, flush=True)

    if args.results is not None:
        if args.quick or args.out is not None:
            raise HeavecompInputError("--results judges a bench.json already written: leave"
                                      " out --quick and --out")
        result = _read_bench_json(args.results)
        return _bench_report(args, result)
    if args.out is not None:  # before the suite: its minutes are not lost to a bad folder
        from heavecomp.outputs import prepare_folder

        prepare_folder(args.out)
    result = run_suite(quick=args.quick, progress=say)
    if args.out is not None:
        from heavecomp._files import write_text_atomic

        write_text_atomic(args.out / "bench.json",
                          json.dumps(_json_safe(result), indent=2, default=str))
    return _bench_report(args, result)


def _read_bench_json(path: Path) -> dict[str, Any]:
    """A ``bench.json`` (``bench --out``), or one line."""
    require_input_path("--results", path, example="bench.json")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise HeavecompInputError(f"cannot read --results {path}: {exc.strerror}") from None
    except ValueError as exc:
        raise HeavecompInputError(f"--results {path} is not JSON ({exc.msg}, line"
                                  f" {exc.lineno}); give a bench.json") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("details"), dict):
        raise HeavecompInputError(f"--results {path} is not a bench.json written by"
                                  " 'heavecomp bench --out'")
    return doc


def _bench_check(args: argparse.Namespace, result: dict[str, Any]) -> int:
    """``bench --check``: 1 and the failed targets (with the CPU) on stderr, else 0."""
    from heavecomp.bench.suite import cpu_model, evaluate_targets

    targets = evaluate_targets(result)
    failed = [t for t in targets if not t["met"]]
    cpu = result.get("cpu") or cpu_model()
    quick = " (--quick figures)" if result.get("quick") else ""
    if not failed:
        print(f"bench --check: all {len(targets)} targets met{quick} on {cpu}",
              file=sys.stderr if args.json else sys.stdout)
        return 0
    print(f"bench --check: {len(failed)} of {len(targets)} targets failed{quick} on {cpu}:",
          file=sys.stderr)
    for t in failed:
        v = t["value"]
        shown = "not measured" if v is None else (f"{v:.4g}" if isinstance(v, float) else str(v))
        print(f"  {t['key']}: {t['what']}: {shown}, target {t['target']}", file=sys.stderr)
    return 1


def _bench_report(args: argparse.Namespace, result: dict[str, Any]) -> int:
    """The bench's figures (a table, or JSON with --json), then --check's verdict."""
    from heavecomp.bench.suite import evaluate_targets

    result = {**result, "targets": evaluate_targets(result)}  # a file's judged afresh
    rc = _bench_check(args, result) if args.check else 0
    if args.json:
        print(json.dumps(_json_safe(result), default=str))
        return rc
    from rich.table import Table

    from heavecomp._console import console as _console
    from heavecomp.bench.suite import headline

    t = Table(title="heavecomp bench" + (" (--quick: NOT the target figures)"
                                         if result.get("quick") else ""))
    for col in ("figure", "value", "target", "met"):
        t.add_column(col, justify="left" if col == "figure" else "right")
    for row in headline(result):
        t.add_row(*row)
    _console().print(t)
    print(f"bench: all figures in {result['suite_wall_s']:.0f} s on {result['cpu']}; BLAS"
          f" threads: {result['blas_threads']}")
    return rc


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
