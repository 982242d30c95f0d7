"""The ``live`` subcommand: run the AHC controller in real time over UDP.

``add_parser(subparsers)`` registers it on the ``heavecomp`` parser and
``run(args)`` runs it; :func:`main` is the same as a stand-alone program
(``python -m heavecomp.live``). Only the standard library is imported here, and
building the parser adds only the controller registry (:mod:`heavecomp.controllers`,
no numerics), so that it stays fast.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

__all__ = ["add_parser", "run", "main"]

DEFAULT_PORTS = (5601, 5602, 5603)  # MRU, winch feedback, commands


def _host(text: str) -> str:
    """An IP address for --host: never '' (which would silently bind every interface)."""
    import ipaddress

    try:
        return str(ipaddress.ip_address(text.strip()))
    except ValueError:
        from heavecomp._validation import HeavecompInputError

        raise HeavecompInputError(
            f"--host: {text!r} is not an IP address (e.g. 127.0.0.1; 0.0.0.0 for all"
            " interfaces)") from None


def _source(option: str, text: str) -> tuple[str, int | None]:
    """HOST[:PORT] of --mru-source/--winch-source: an IP address and a port (None: any)."""
    from heavecomp._validation import HeavecompInputError

    host, sep, port = text.strip().rpartition(":")
    if not sep:
        host, port = text.strip(), ""
    try:
        ip = _host(host)
    except HeavecompInputError:
        raise HeavecompInputError(f"{option}: {text!r} is not HOST[:PORT] with HOST an IP"
                                  " address (e.g. 192.168.1.20:5000)") from None
    if not port:
        return ip, None
    if not port.isdigit() or not 1 <= int(port) <= 65535:
        raise HeavecompInputError(f"{option}: port {port!r} of {text!r} is not 1..65535")
    return ip, int(port)


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``live`` on ``subparsers`` (the ``heavecomp`` parser's) and return it."""
    from heavecomp.controllers import DEFAULT_CONTROLLER, LIVE_CONTROLLERS, names

    p = subparsers.add_parser(
        "live", help="run the controller in real time over UDP (--simulate: with a simulated"
        " vessel and winch on the same machine)",
        description="Run the AHC controller in real time: MRU samples and winch feedback in"
        " over UDP, spool commands out; see docs/live.md.",
    )
    p.add_argument("--simulate", action="store_true",
                   help="run a simulated vessel + winch on the other side (another process)")
    p.add_argument("--duration", type=float,
                   help="stop after S seconds [s] (default: run until Ctrl-C)")
    p.add_argument("--controller", default=DEFAULT_CONTROLLER,
                   help=f"controller: one of {', '.join(LIVE_CONTROLLERS)} (default"
                   f" {DEFAULT_CONTROLLER}; {' and '.join(names('simulation-only'))} need the"
                   " true future or spectrum and cannot run live)")
    p.add_argument("--mode", choices=("displacement", "speed"), default="displacement")
    p.add_argument("--delay", type=float,
                   help="loop dead time the controller is designed for (and simulated) [s]"
                   " (default: the rig's, 0.5)")
    p.add_argument("--train", type=float, default=20.0,
                   help="MRU training time before compensation engages [s] (default 20)")
    p.add_argument("--host", default="127.0.0.1",
                   help="IP address to bind and send to (default 127.0.0.1; all interfaces"
                   " only when 0.0.0.0 is written)")
    p.add_argument("--mru-source", metavar="HOST[:PORT]",
                   help="accept MRU datagrams only from this sender (others are dropped and"
                   " counted as foreign; default: any)")
    p.add_argument("--winch-source", metavar="HOST[:PORT]",
                   help="accept winch feedback only from this sender (default: any)")
    p.add_argument("--mru-port", type=int, default=DEFAULT_PORTS[0],
                   help=f"UDP port the MRU datagrams arrive on (default {DEFAULT_PORTS[0]})")
    p.add_argument("--winch-port", type=int, default=DEFAULT_PORTS[1],
                   help=f"UDP port the winch feedback arrives on (default {DEFAULT_PORTS[1]})")
    p.add_argument("--command-port", type=int, default=DEFAULT_PORTS[2],
                   help=f"UDP port of the winch the commands go to (default {DEFAULT_PORTS[2]})")
    p.add_argument("--format", dest="fmt", choices=("heavecomp", "tss1"), default="heavecomp",
                   help="MRU datagram format (default heavecomp)")
    p.add_argument("--tss1-ok-status", default="UGHF",
                   help="TSS1 status codes whose data are used (default UGHF; NovAtel: F)")
    p.add_argument("--hold-time", type=float, default=0.2,
                   help="inputs lost: hold the last command this long [s] (default 0.2)")
    p.add_argument("--ramp-time", type=float, default=2.0,
                   help="then ramp to the holding spool over this time [s] (default 2)")
    p.add_argument("--retrain", type=float,
                   help="after a loss longer than --hold-time: train a fresh controller on"
                   " this much fresh MRU data before compensating again [s] (default: --train)")
    sim = p.add_argument_group("simulated sea and faults (with --simulate)")
    sim.add_argument("--sea", default=None,
                     help="AHC-Bench sea state S1..S6 (default S4 unless --hs is given)")
    sim.add_argument("--hs", type=float, help="significant wave height [m]")
    sim.add_argument("--tp", type=float, help="peak period [s] (default: AHC-Bench Tp for Hs)")
    sim.add_argument("--seed", type=int, default=0, help="sea, noise and fault seed")
    sim.add_argument("--drop", type=float, default=0.0, help="MRU datagrams dropped [-]")
    sim.add_argument("--duplicate", type=float, default=0.0, help="MRU datagrams sent twice [-]")
    sim.add_argument("--malformed", type=float, default=0.0,
                     help="MRU datagrams corrupted [-]")
    sim.add_argument("--reorder", type=float, default=0.0,
                     help="MRU datagrams delayed by one period [-]")
    sim.add_argument("--late", type=float, default=0.0,
                     help="MRU datagrams delayed by 0.1 s [-]")
    sim.add_argument("--bad-status", type=float, default=0.0,
                     help="MRU datagrams flagged not valid [-]")
    sim.add_argument("--outage", type=float, nargs=2, metavar=("START", "LENGTH"),
                     help="no MRU datagrams from START for LENGTH seconds [s]")
    sim.add_argument("--winch-fault", nargs="+", metavar="KIND START LENGTH [SIZE]",
                     help="winch-feedback fault: dropout, spike (y = SIZE, default 1000 m),"
                     " frozen or bias (y + SIZE, default 0.2 m), from START for LENGTH"
                     " seconds [s]")
    sim.add_argument("--mru-fault", nargs="+", metavar="KIND START LENGTH [SIZE]",
                     help="MRU fault: dropout, spike (heave = SIZE, default 1000 m), frozen"
                     " or bias (heave + SIZE, default 2 m), from START for LENGTH seconds [s]")
    sim.add_argument("--motion", type=Path,
                     help="replay a measured record (CSV, CDIP netCDF, Spotter) as the crane"
                     " tip's motion instead of a synthetic sea; the session ends with it")
    sim.add_argument("--motion-column", default="heave", help="heave column of a generic CSV")
    sim.add_argument("--motion-time-column", default="time", help="time column of a CSV")
    sim.add_argument("--motion-scale", type=float, default=1.0, help="factor on the record")
    sim.add_argument("--motion-kind", choices=("tip", "vessel"), default="tip",
                     help="the record is the crane tip's motion (default) or the vessel's heave")
    p.add_argument("--realtime", action="store_true",
                   help="run the loop(s) under SCHED_FIFO (Linux, needs root or CAP_SYS_NICE)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--verbose", action="store_true", help="log every state change (stderr)")
    p.add_argument("--rig", type=Path, help="your rig (TOML, see `heavecomp init`): the drive,"
                   " vessel, MRU noise and dead time of the simulated side and of the"
                   " controller's model")
    p.set_defaults(func=run)
    return p


def _scenario(args: argparse.Namespace):
    """The simulated scenario of ``--sea`` / ``--hs --tp``, ``--mode``, ``--seed``, ``--delay``."""
    from heavecomp._validation import HeavecompInputError, require_input_path
    from heavecomp.rig import Rig, load_rig
    from heavecomp.scenarios import AHC_BENCH, Scenario, bench_scenario, bench_tp
    from heavecomp.sea import SeaState, require_steepness

    if args.seed < 0:
        raise HeavecompInputError(f"--seed must be >= 0, got {args.seed}")
    rig = Rig.default() if args.rig is None else load_rig(
        require_input_path("--rig", args.rig, example="rig.toml"))
    system = rig.system()
    if args.delay is not None:
        system = system.with_(delay=_in_range("--delay", args.delay, 0.0, 5.0, "s"))
    if args.sea is not None and (args.hs is not None or args.tp is not None):
        raise HeavecompInputError("give either --sea S1..S6 or --hs/--tp, not both")
    if args.hs is None and args.tp is not None:
        raise HeavecompInputError("--tp needs --hs")
    if args.hs is not None:
        hs = _in_range("--hs", args.hs, 0.01, 30.0, "m")
        tp = bench_tp(hs) if args.tp is None else _in_range("--tp", args.tp, 1.0, 40.0, "s")
        require_steepness(hs, tp, "--hs (with AHC-Bench's Tp for it; give --tp)"
                          if args.tp is None else "--hs/--tp")
        sea = SeaState(hs=hs, tp=tp, heading=AHC_BENCH.heading)
        return Scenario(sea=sea, mode=args.mode, seed=args.seed, system=system)
    cases = {c.case: c for c in AHC_BENCH.cases}
    name = (args.sea or "S4").upper()
    if name not in cases:
        raise HeavecompInputError(f"unknown --sea {args.sea!r}; choose one of: {', '.join(cases)}")
    return bench_scenario(cases[name], args.mode, args.seed, system=system)


def _in_range(option: str, value: float, lo: float, hi: float, unit: str,
              lo_open: bool = False) -> float:
    """``value`` of ``option`` finite and in [lo, hi] (``(lo, hi]``), or one line naming it."""
    import math

    from heavecomp._validation import HeavecompInputError

    ok = math.isfinite(value) and (value > lo if lo_open else value >= lo) and value <= hi
    if not ok:
        raise HeavecompInputError(f"{option} must be in {'(' if lo_open else '['}{lo:g}, {hi:g}]"
                                  f"{' ' + unit if unit else ''}, got {value:g}"
                                  f"{' ' + unit if unit else ''}")
    return float(value)


def _check_options(args: argparse.Namespace) -> None:
    """Every number of the command line finite and in range, named as typed."""
    from heavecomp._validation import HeavecompInputError, quote

    _in_range("--delay", args.delay, 0.0, 5.0, "s")
    for opt, value in (("--train", args.train), ("--retrain", args.retrain)):
        if value is not None:
            _in_range(opt, value, 0.0, 1e5, "s")  # 0: engage at once (a model-free law)
    if args.duration is not None:
        _in_range("--duration", args.duration, 0.0, 1e7, "s", lo_open=True)
    from dataclasses import fields

    from heavecomp.live.runtime import LiveConfig

    stale = next(f.default for f in fields(LiveConfig) if f.name == "stale_after")
    _in_range("--hold-time", args.hold_time, stale, 10.0, "s")  # LiveConfig's own range
    _in_range("--ramp-time", args.ramp_time, 0.0, 3600.0, "s")
    for name in ("drop", "duplicate", "malformed", "reorder", "late", "bad_status"):
        _in_range("--" + name.replace("_", "-"), getattr(args, name), 0.0, 1.0, "")
    if args.outage is not None:
        _in_range("--outage START", args.outage[0], 0.0, 1e7, "s")
        _in_range("--outage LENGTH", args.outage[1], 0.0, 1e7, "s", lo_open=True)
    if args.motion_scale is not None:
        _in_range("--motion-scale", args.motion_scale, 0.0, 1e6, "", lo_open=True)
    if not (args.tss1_ok_status.isascii() and args.tss1_ok_status.isalpha()):
        raise HeavecompInputError(f"--tss1-ok-status must be TSS1 status letters (e.g. UGHF),"
                                  f" got {quote(args.tss1_ok_status)}")


def _timed_fault(option: str, words: list[str] | None, what: str):
    """(kind, start [s], length [s], size [m]) of ``--mru-fault``/``--winch-fault``, checked."""
    import math

    from heavecomp._validation import HeavecompInputError, quote, require_choice
    from heavecomp.live.simulator import FAULT_SIZES, WINCH_FAULTS

    if words is None:
        return None
    if not 3 <= len(words) <= 4:
        raise HeavecompInputError(f"{option} takes KIND START LENGTH [SIZE], got"
                                  f" {len(words)} value(s)")
    kind = words[0]
    require_choice(f"{option} kind", kind, WINCH_FAULTS)
    nums = []
    for name, text, unit in zip(("START", "LENGTH", "SIZE"), words[1:], ("s", "s", "m"),
                                strict=False):
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            raise HeavecompInputError(f"{option}: {name} must be a finite number [{unit}],"
                                      f" got {quote(text)}")
        nums.append(value)
    _in_range(f"{option} START", nums[0], 0.0, 1e7, "s")
    _in_range(f"{option} LENGTH", nums[1], 0.0, 1e7, "s", lo_open=True)
    size = nums[2] if len(nums) == 3 else FAULT_SIZES[what].get(kind, 0.0)
    if len(nums) == 3 and kind in ("dropout", "frozen"):
        raise HeavecompInputError(f"{option}: a {kind} fault has no SIZE (give KIND START"
                                  " LENGTH)")
    _in_range(f"{option} SIZE", size, -1e6, 1e6, "m")
    return (kind, nums[0], nums[1], size)


def _configs(args: argparse.Namespace):
    from heavecomp._validation import HeavecompInputError, require_choice
    from heavecomp.live.runtime import LIVE_CONTROLLERS, LiveConfig, min_training
    from heavecomp.live.simulator import FaultConfig, SimConfig
    from heavecomp.live.sockets import check_port

    require_choice("--controller", args.controller, LIVE_CONTROLLERS)
    _check_options(args)
    ports = {}
    for name in ("mru_port", "winch_port", "command_port"):
        ports[name] = check_port("--" + name.replace("_", "-"), getattr(args, name))
    nonzero = [p for p in ports.values() if p]
    if len(set(nonzero)) != len(nonzero):
        raise HeavecompInputError(f"--mru-port, --winch-port and --command-port must differ,"
                                  f" got {ports['mru_port']}, {ports['winch_port']},"
                                  f" {ports['command_port']}")
    for opt, value in (("--train", args.train), ("--retrain", args.retrain)):
        if value is not None and value < min_training(args.controller):
            raise HeavecompInputError(
                f"{opt} must be >= {min_training(args.controller):g} s for {args.controller}"
                f" (its predictor needs the data), got {value:g}")
    faulty = any((args.drop, args.duplicate, args.malformed, args.reorder, args.late,
                  args.bad_status, args.outage, args.winch_fault, args.mru_fault))
    winch_fault = _timed_fault("--winch-fault", args.winch_fault, "winch")
    mru_fault = _timed_fault("--mru-fault", args.mru_fault, "mru")
    sources = {}
    for opt in ("mru_source", "winch_source"):
        text = getattr(args, opt)
        sources[opt] = None if text is None else _source("--" + opt.replace("_", "-"), text)
    if not args.simulate and (faulty or args.sea or args.hs is not None
                              or args.motion is not None):
        raise HeavecompInputError(
            "--sea, --hs/--tp, --motion and the fault options need --simulate")
    record, duration = None, args.duration
    if args.motion is not None:
        if args.sea is not None or args.hs is not None:
            raise HeavecompInputError("--motion replaces the synthetic sea: leave out --sea/--hs")
        from heavecomp._validation import require_input_path
        from heavecomp.io import read_record
        from heavecomp.live.simulator import RecordMotion
        from heavecomp.simulation.measured import record_motion

        require_input_path("--motion", args.motion, hint="give the path of a heave record")
        sy = _scenario(args).system
        mm = record_motion(read_record(args.motion, args.motion_time_column,
                                       args.motion_column), sy.dt, sy.mru.white_noise, sy.delay,
                           args.seed, kind=args.motion_kind, scale=args.motion_scale,
                           latency=sy.mru.latency)
        m = mm.motion
        record = RecordMotion(str(args.motion), m.z, m.vz, m.az, m.z_meas, mm.duration)
        duration = mm.duration if duration is None else min(duration, mm.duration)
    live = LiveConfig(
        mode=args.mode, fmt=args.fmt, train=args.train, duration=duration,
        hold_time=args.hold_time, ramp_time=args.ramp_time, retrain=args.retrain,
        stop_ramp=args.ramp_time, tss1_ok_status=args.tss1_ok_status, realtime=args.realtime,
        **sources,
    )
    sim = None
    if args.simulate:
        faults = FaultConfig(
            drop=args.drop, malformed=args.malformed, late=args.late, reorder=args.reorder,
            duplicate=args.duplicate, bad_status=args.bad_status,
            outage=None if args.outage is None else tuple(args.outage), winch=winch_fault,
            mru=mru_fault,
        )
        sim = SimConfig(_scenario(args), fmt=args.fmt, faults=faults, realtime=args.realtime,
                        record=record)
    return live, sim, ports


def run(args: argparse.Namespace) -> int:
    """Run ``heavecomp live``; bad input raises HeavecompInputError (one line, exit 2)."""
    from heavecomp._validation import HeavecompInputError, require_input_path
    from heavecomp.live.session import run_session
    from heavecomp.rig import Rig, load_rig

    args.host = _host(args.host)
    rig = Rig.default() if args.rig is None else load_rig(
        require_input_path("--rig", args.rig, example="rig.toml"))
    if args.delay is None:
        args.delay = rig.loop.dead_time
    if rig.loop.period != 0.01:
        raise HeavecompInputError(
            f"{args.rig}: loop.period: live runs at 100 Hz; must be 0.01 s, got"
            f" {rig.loop.period!r}")
    live, sim, ports = _configs(args)
    logger = logging.getLogger("heavecomp.live")
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("heavecomp live: %(levelname)s %(message)s"))
    logger.addHandler(handler)
    old_level = logger.level
    logger.setLevel(logging.INFO if args.verbose else logging.WARNING)
    logger.propagate = False
    try:
        def banner(socks) -> None:
            if args.json:
                return
            until = f"for {args.duration:g} s" if args.duration else "until Ctrl-C"
            print(f"heavecomp live: {args.controller}, {args.mode} mode, {args.fmt} MRU format;"
                  f" MRU on {socks.mru_addr[0]}:{socks.mru_addr[1]}, winch feedback on port"
                  f" {socks.winch_addr[1]}, commands to port {socks.command_addr[1]};"
                  f" training {args.train:g} s, running {until}"
                  + (" with a simulated vessel and winch" if sim else ""), file=sys.stderr)

        settings = {"seed": args.seed} if sim else {}
        if sim is not None:
            if sim.record is None:
                settings.update({"hs_m": sim.scenario.sea.hs, "tp_s": sim.scenario.sea.tp})
            else:
                settings.update({"motion_file": sim.record.path})
        res = run_session(rig.controller.spec(args.controller), live, sim, host=args.host,
                          system=rig.system().with_(delay=args.delay), settings=settings,
                          on_start=banner, **ports)
    finally:
        logger.removeHandler(handler)
        logger.setLevel(old_level)
        logger.propagate = True
    out = res.live.summary.as_dict()
    if res.simulator is not None:
        out["simulator"] = res.simulator
    if args.json:
        from heavecomp._files import json_safe

        print(json.dumps(json_safe(out), default=float, allow_nan=False))
    else:
        _print_summary(out)
    return 0


def _fmt_stats(d: dict, unit: str) -> str:
    if not d.get("count"):
        return "-"
    return f"median {d['median']:.3g}, p99 {d['p99']:.3g}, max {d['max']:.3g} {unit}"


def _print_summary(out: dict) -> None:
    """The summary as a table on stdout."""
    from rich.table import Table

    from heavecomp._console import console as _console

    t = Table(title=f"heavecomp live: {out['controller']} ({out['stop_reason']}, "
              f"{out['wall_s']:.1f} s)")
    t.add_column("quantity")
    t.add_column("value")
    sf = out["safety"]
    cmd = out["commands"]
    rt = out["settings"].get("realtime", "normal priority")
    rows = [
        ("scheduling", f"loop: {rt}" + ("" if out.get("simulator") is None else
                                         f"; simulator: {out['simulator'].get('realtime', '-')}")),
        ("periods run / skipped", f"{out['periods']} / {out['skipped_periods']}"),
        ("deadline misses", str(out["deadline_misses"])),
        ("jitter |start - scheduled|", _fmt_stats(out["jitter_us"], "us")),
        ("controller step() time", _fmt_stats(out["step_us"], "us")),
        ("period work time", _fmt_stats(out["work_us"], "us")),
        ("MRU sample age at use", _fmt_stats(out["mru_age_ms"], "ms")),
        ("engaged at / engage took", "never" if out["engaged_at_s"] is None else
         f"{out['engaged_at_s']:.2f} s / {out['engage_ms']:.0f} ms (background)"),
    ]
    for what in ("mru", "winch"):
        s = out[what]
        rows.append((f"{what} datagrams", ", ".join(f"{k} {v}" for k, v in s.items())))
    rows += [
        ("commands", f"sent {cmd['sent']}, send errors {cmd['send_errors']}, clipped"
         f" {cmd['clipped']}, non-finite replaced {cmd['nonfinite_replaced']}; range"
         f" [{cmd['u_min_sent']:.4f}, {cmd['u_max_sent']:.4f}] within"
         f" [{cmd['u_min']:.4f}, {cmd['u_max']:.4f}]"),
        ("safety", f"hold {sf['hold']}, ramp {sf['ramp']}, safe {sf['safe']}, retrains"
         f" {sf['retrains']}, resumes {sf['resumes']}, controller faults"
         f" {sf['controller_faults']}"
         + (f" ({sf['fault_reason']})" if sf["fault_reason"] else "")
         + f", MRU sample reused {sf['mru_reused']}"
         + f", implausible MRU samples refused {sf.get('implausible_mru', 0)}"
         + f", MRU offsets {sf.get('mru_offsets', 0)} ({sf.get('mru_biased', 0)} samples"
         " not used)"
         + f", implausible winch samples refused {sf.get('implausible_winch', 0)}"
         + f", training restarts {sf.get('training_restarts', 0)}"
         + f", fault recoveries {sf.get('fault_recoveries', 0)}"),
        ("periods per mode", ", ".join(f"{k} {v}" for k, v in sf["mode_periods"].items() if v)),
    ]
    sim = out.get("simulator")
    if sim is not None:
        if "error" in sim:
            rows.append(("simulator", f"ERROR: {sim['error']}"))
        else:
            acc = sim["accuracy_pct"]
            win = sim["metric_window_s"]
            rows += [
                ("simulated sea", f"Hs {sim['hs_m']:g} m, Tp {sim['tp_s']:g} s, seed"
                 f" {sim['seed']}, tau {sim['delay_s']:g} s"),
                ("compensation accuracy", sim["note"] if acc is None else
                 f"{sim['accuracy_name']} = {acc:.2f} % (RMS efficiency"
                 f" {sim['rms_efficiency_pct']:.2f} %) over {win[0]:.1f}..{win[1]:.1f} s"),
                ("simulator timing", f"deadline misses {sim['deadline_misses']}, skipped"
                 f" {sim['skipped_periods']}, jitter {_fmt_stats(sim['jitter_us'], 'us')}"),
                ("loop latency (sample to command)", _fmt_stats(sim["loop_latency_ms"], "ms")),
                ("faults injected", ", ".join(f"{k} {v}" for k, v in
                                              sim["mru_injected"].items())),
                ("commands at the winch", ", ".join(
                    f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                    for k, v in sim["commands"].items())),
            ]
    for a, b in rows:
        t.add_row(a, b)
    _console().print(t)


def main(argv: list[str] | None = None) -> int:
    """``python -m heavecomp.live``: ``heavecomp live`` (same parser, same error handling)."""
    from heavecomp._entry import Parser, run_guarded

    p = Parser(prog="python -m heavecomp.live")
    add_parser(p.add_subparsers(dest="command", required=True, parser_class=Parser))
    args = p.parse_args(["live", *(sys.argv[1:] if argv is None else argv)])
    return run_guarded(args.func, args)
