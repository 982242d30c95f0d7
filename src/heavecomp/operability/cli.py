"""``heavecomp operability``: the command line of an operability study.

Parsing and the handler sit together here (``heavecomp.cli`` only mounts the
sub-command); the work is :mod:`heavecomp.operability.study` (spectral screening,
verdicts), :mod:`heavecomp.operability.campaign` (time-domain runs on Dask, the Parquet
dataset) and :mod:`heavecomp.operability.report` (report.html). Nothing heavy is
imported until the command runs.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

__all__ = ["add_parser", "run"]

#: Most time-domain --seeds per combination.
MAX_SEEDS = 1000
#: Memory of one time-domain run's task and result row [bytes], plus its rig text.
RUN_ROW_BYTES = 4096


def add_parser(sub: Any) -> None:
    """Add the ``operability`` sub-command to ``sub`` (an argparse sub-parsers object)."""
    from heavecomp._entry import out_folder
    from heavecomp.controllers import names

    study = ",".join(names("study"))
    o = sub.add_parser(
        "operability",
        help="which sea states of a scatter diagram the rig and controllers can work in,"
        " and for what share of the time")
    o.add_argument("--rig", type=Path, help="your rig (TOML, see `heavecomp init`)")
    o.add_argument("--scatter", type=Path,
                   help="scatter diagram CSV (Hs x Tp or Tz; matrix or long form; default:"
                   " the shipped North Atlantic table of IACS Rec. 34)")
    o.add_argument("--headings", default=None,
                   help="wave headings [deg], comma separated (default: 0,30,...,330)")
    o.add_argument("--controllers", default=study,
                   help=f"controllers, comma separated, of {', '.join(names())}"
                   f" (default: {study})")
    o.add_argument("--mode", choices=("displacement", "speed"), default="displacement")
    o.add_argument("--seeds", type=int, default=1,
                   help="time-domain seeds per combination (default 1)")
    o.add_argument("--duration", type=float, default=700.0,
                   help="simulated time of a time-domain run [s] (default 700: AHC-Bench's)")
    o.add_argument("--criteria", type=Path,
                   help="criteria TOML (default: the documented defaults; see"
                   " heavecomp.operability.Criteria)")
    o.add_argument("--method", choices=("spectral", "time", "both"), default="spectral",
                   help="spectral screening (default), full simulations, or both: screen,"
                   " then simulate the cells near a criterion's limit and a sample")
    o.add_argument("--out", type=out_folder, default=Path("operability"), help="output folder")
    o.add_argument("--workers", type=int, help="local Dask workers (default: the cores)")
    o.add_argument("--scheduler", help="an existing Dask scheduler, e.g. tcp://host:8786")
    o.add_argument("--resume", action="store_true",
                   help="continue a study in --out: batches already on disk are reused")
    o.add_argument("--json", action="store_true", help="print one JSON summary object")
    o.set_defaults(func=run)


def _list(text: str, what: str) -> list[str]:
    from heavecomp._validation import HeavecompInputError

    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items:
        raise HeavecompInputError(f"--{what}: give a comma-separated list, got {text!r}")
    return items


def _headings(text: str | None) -> tuple[float, ...]:
    from heavecomp._validation import HeavecompInputError
    from heavecomp.operability.study import DEFAULT_HEADINGS

    if text is None:
        return DEFAULT_HEADINGS
    out = []
    for item in _list(text, "headings"):
        try:
            h = float(item)
        except ValueError:
            raise HeavecompInputError(
                f"--headings: {item!r} is not a number of degrees (e.g. 0,90,180)") from None
        if not math.isfinite(h):
            raise HeavecompInputError(f"--headings: {item!r} deg is not finite")
        out.append(h % 360.0)
    if len(set(out)) != len(out):
        raise HeavecompInputError(f"--headings: a heading is given twice ({text})")
    return tuple(out)


def run(args: argparse.Namespace) -> int:
    """The handler: check everything, then screen, simulate, judge, write, print."""
    import json
    import time

    from heavecomp._validation import (
        HeavecompInputError,
        require_choice,
        require_input_path,
        require_output_path,
    )
    from heavecomp.controllers import CONTROLLERS
    from heavecomp.operability.criteria import Criteria, load_criteria
    from heavecomp.operability.identity import study_identity
    from heavecomp.operability.scatter import read_scatter_csv, shipped_scatter
    from heavecomp.operability.study import (
        Study,
        judge,
        residual_series,
        select_for_time,
        spectral_rows,
    )
    from heavecomp.outputs import prepare_folder
    from heavecomp.rig import Rig, load_rig

    t0 = time.perf_counter()
    controllers = tuple(_list(args.controllers, "controllers"))
    for c in controllers:
        require_choice("--controllers", c, CONTROLLERS)
    headings = _headings(args.headings)
    if args.workers is not None and args.scheduler is not None:
        raise HeavecompInputError("give --workers (a local cluster) or --scheduler (an"
                                  " existing one), not both")
    if args.workers is not None and not 1 <= args.workers <= 256:
        raise HeavecompInputError(f"--workers must be 1..256, got {args.workers}")
    if not (isinstance(args.duration, float) and math.isfinite(args.duration)
            and args.duration >= 180.0):
        raise HeavecompInputError(f"--duration must be >= 180 s (100 s of training, metrics"
                                  f" from 120 s), got {args.duration:g} s")
    if not 0 <= args.seeds <= MAX_SEEDS:
        raise HeavecompInputError(f"--seeds must be in 0..{MAX_SEEDS} (time-domain seeds per"
                                  f" combination), got {args.seeds}")
    out = require_output_path("--out", args.out)
    examples = {"rig": "rig.toml", "criteria": "criteria.toml", "scatter": "scatter.csv"}
    for option, example in examples.items():  # every path checked before any is read
        if getattr(args, option) is not None:
            require_input_path(f"--{option}", getattr(args, option), example=example)
    rig, rig_toml = Rig.default(), ""
    if args.rig is not None:  # one clear line now if it is bad; the runs get its values
        rig = load_rig(args.rig)  # as TOML (run_ids change with values, not comments)
        rig_toml = rig.to_toml()
    criteria = Criteria() if args.criteria is None else load_criteria(args.criteria)
    diagram = shipped_scatter() if args.scatter is None else read_scatter_csv(args.scatter)
    in_tp = diagram.to_tp()
    study = Study(scatter=in_tp, controllers=controllers, headings_deg=headings,
                  mode=args.mode, seeds=args.seeds, duration=args.duration,
                  criteria=criteria, method=args.method, rig_toml=rig_toml,
                  period_note=in_tp.period_note())
    identity = study_identity(study, rig, rig_name="" if args.rig is None else str(args.rig),
                              criteria_name="" if args.criteria is None else str(args.criteria))
    study = replace(study, study_id=identity.id)  # in every row it writes
    if study.method != "spectral":  # the task list and the result rows, held in memory
        from heavecomp._budget import require_memory

        n_runs = len(in_tp.probability.nonzero()[0]) * len(headings) * len(controllers) \
            * args.seeds
        require_memory(f"--seeds {args.seeds} on {n_runs // max(args.seeds, 1):,} combinations",
                       n_runs * (RUN_ROW_BYTES + len(rig_toml)),
                       f"{n_runs:,} time-domain runs", "give fewer --seeds, --headings or"
                       " --controllers, or a smaller --scatter")
    prepare_folder(out)
    runs = out / "runs"
    if study.method != "spectral" and not args.resume and runs.is_dir() and any(runs.iterdir()):
        raise HeavecompInputError(f"{runs} exists; pass --resume to continue it or choose"
                                  " another --out")
    if study.method != "spectral" and args.resume:  # before any work: the same study?
        from heavecomp.operability.campaign import check_resume

        check_resume(out, identity)

    t1 = time.perf_counter()
    spectral = spectral_rows(study)
    t2 = time.perf_counter()
    combos = []
    if study.method == "time":
        combos = study.combinations()
    elif study.method == "both":
        combos = select_for_time(study, spectral)
    time_rows: list[dict[str, Any]] = []
    reused = 0
    if combos:
        time_rows, reused = _campaign(study.tasks(combos), out, args, identity)
    t3 = time.perf_counter()
    result = judge(study, spectral, time_rows)
    result.reused_runs = reused
    if time_rows:  # a few residual series for the report (a spectral study has none)
        result.series = residual_series(study, result)
    t4 = time.perf_counter()
    result.wall_s = t4 - t0
    _write(result, out, spectral)
    summary = result.summary()
    summary["stages_s"] = {"checks": t1 - t0, "spectral": t2 - t1, "time_domain": t3 - t2,
                           "verdicts_and_series": t4 - t3,
                           "outputs": time.perf_counter() - t4}
    summary["out"] = str(out)
    if args.json:
        print(json.dumps(summary, allow_nan=False, default=float))
    else:
        _print(result, summary, out)
    return 0


def _campaign(tasks: list, out: Path, args: argparse.Namespace, identity: Any
              ) -> tuple[list, int]:
    """The time-domain runs of study ``identity`` through the campaign engine, with a
    progress bar."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from heavecomp._console import console
    from heavecomp.operability.campaign import run_campaign

    with Progress(TextColumn("{task.completed:.0f}/{task.total:.0f} runs"), BarColumn(),
                  TextColumn("{task.fields[rate]:.1f} runs/s"), TimeRemainingColumn(),
                  console=console(stderr=True), transient=True) as bar:
        job = bar.add_task("runs", total=len(tasks), rate=0.0)

        def progress(done: int, total: int, rate: float, eta: float) -> None:
            bar.update(job, completed=done, total=total, rate=rate)

        res = run_campaign(tasks, out, workers=args.workers, scheduler=args.scheduler,
                           resume=args.resume, progress=progress, study=identity)
    return list(res.rows), int(res.reused_runs)


def _write(result: Any, out: Path, spectral: list) -> None:
    """cells.csv, spectral.csv, summary.json and report.html (with figures/) in ``out``."""
    from dataclasses import asdict

    from heavecomp.operability.study import ROW_FIELDS
    from heavecomp.reporting import write_csv, write_json

    write_csv(out / "spectral.csv", spectral, ROW_FIELDS)
    cells = [{"study_id": result.study_id, **asdict(c)} for c in result.cells]
    if cells:
        write_csv(out / "cells.csv", cells, list(cells[0]))
    write_json(out / "summary.json", {**result.summary(), "disagreements_list":
                                      result.disagreements})
    from heavecomp.operability.report import write_report

    write_report(result, out)


def _print(result: Any, summary: dict, out: Path) -> None:
    from rich.table import Table

    from heavecomp._console import console

    t = Table(title=f"Operability [%], {result.mode} mode, {len(result.headings_deg)}"
              f" headings ({result.method})")
    t.add_column("controller")
    t.add_column("overall", justify="right")
    for h in result.headings_deg:
        t.add_column(f"{h:g} deg", justify="right")
    for c in result.controllers:
        t.add_row(c, f"{result.operability_pct[c]:.1f}",
                  *(f"{result.per_heading_pct[c][float(h)]:.1f}" for h in result.headings_deg))
    console().print(t)
    print(f"operability: {summary['combinations']} combinations of {summary['cells']} cells,"
          f" {summary['runs']} time-domain runs ({summary['reused_runs']} reused),"
          f" {len(result.disagreements)} disagreements, in {summary['wall_s']:.1f} s;"
          f" study {result.study_id}; report in {out / 'report.html'}")
