"""The rig file (heavecomp.rig): defaults equal the built-in system, values reach the run,
and every bad file gets one line with its key path and exit status 2."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest

from heavecomp.cli import main
from heavecomp.hydraulics import HydraulicWinch
from heavecomp.rig import Rig, load_rig, parse_rig
from heavecomp.scenarios import AHC_BENCH
from heavecomp.system import System
from heavecomp.vessel import CraneVessel


def test_default_rig_round_trips_and_is_the_built_in_system() -> None:
    rig = Rig.default()
    back = parse_rig(tomllib.loads(rig.to_toml()))
    assert back == rig
    system = back.system()
    assert system.winch == HydraulicWinch()
    assert system.vessel is None  # the built-in barge, not a copy of it
    assert system == System()  # the default rig is AHC-Bench v2's system


def _json(capsys: pytest.CaptureFixture[str], argv: list[str]) -> dict:
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_simulate_with_the_default_file_equals_the_run_without(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rig = tmp_path / "r.toml"
    assert main(["init", str(rig)]) == 0
    capsys.readouterr()
    run = ["simulate", "--mode", "displacement", "--hs", "2", "--json"]
    with_rig = _json(capsys, [*run, "--rig", str(rig)])
    without = _json(capsys, run)
    assert with_rig.pop("rig")["source"] == str(rig)
    assert without.pop("rig")["source"] == "built-in"
    assert with_rig == without  # every number, exactly


def test_a_users_rig_reaches_the_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rig = tmp_path / "mine.toml"
    rig.write_text("[vessel]\ntip_position = [-30.0, 18.0, 40.0]\n"
                   "[winch]\nn_motors = 8\nload_mass = 150000.0\n"
                   "[mru]\nnoise_std = 0.01\n", encoding="utf-8")
    r = load_rig(rig)
    assert r.crane_vessel().tip_position == (-30.0, 18.0, 40.0)
    assert r.winch.hydraulic_winch().load_mass == 150000.0
    run = ["simulate", "--mode", "displacement", "--hs", "2", "--json"]
    mine = _json(capsys, [*run, "--rig", str(rig)])
    assert mine["rig"]["vessel"]["tip_position"] == [-30.0, 18.0, 40.0]
    assert mine["rig"]["winch"]["load_mass"] == 150000.0
    assert mine["rig"]["winch"]["n_motors"] == 8
    assert mine["mru_noise_m"] == 0.01
    base = _json(capsys, run)
    # a lighter load holds at a lower pressure; another tip, another motion and limit
    assert mine["information_limit_pct"] != base["information_limit_pct"]
    assert mine["accuracy_pct"] != base["accuracy_pct"]


def test_command_line_options_override_the_rig(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rig = tmp_path / "r.toml"
    rig.write_text('[controller]\nname = "pid"\n[loop]\ndead_time = 0.3\n', encoding="utf-8")
    out = _json(capsys, ["simulate", "--mode", "speed", "--hs", "1", "--rig", str(rig),
                         "--json", "--mru-noise", "0", "--heading", "180", "--spectrum", "pm"])
    assert out["controller"] == "pid" and out["delay_s"] == 0.3
    assert out["mru_noise_m"] == 0.0 and out["heading_deg"] == pytest.approx(180.0)
    assert out["spectrum"] == "pm" and out["gamma"] is None
    out = _json(capsys, ["simulate", "--mode", "speed", "--hs", "1", "--rig", str(rig),
                         "--json", "--controller", "pid-smith", "--delay", "0.5"])
    assert out["controller"] == "pid-smith" and out["delay_s"] == 0.5


BAD_RIGS = [
    ("[winch]\nn_motors = 0\n", "winch.n_motors: must be a whole number 1..64, got 0"),
    ("[winch]\nn_motors = 2.5\n", "winch.n_motors: must be a whole number 1..64"),
    ("[winch]\nn_motors = 100000000000000000000000\n",
     "winch.n_motors: must be a whole number 1..64, got 100000000000000000000000"),
    ("[winch]\nstroke = 1" + "0" * 400 + "\n", "winch.stroke: must be in [0.1, 50] m, got 1000"),
    ("[winch]\nn_motrs = 8\n", "winch.n_motrs: unknown key; did you mean 'n_motors'?"),
    ("[wench]\nn_motors = 8\n", "unknown section [wench]; did you mean 'winch'?"),
    ("[winch]\nload_mass = -5.0\n", "winch.load_mass: must be in [1, 5e+07] kg, got -5.0"),
    ('[winch]\nsupply_pressure = "350 m"\n', "winch.supply_pressure: '350 m' is not a"
     ' pressure; expected a pressure: a number in Pa or a string such as "350 bar"'),
    ('[winch]\nsupply_pressure = "350 bra"\n', "winch.supply_pressure: unknown unit in"),
    ('[winch]\nsupply_pressure = "2000 bar"\n', "winch.supply_pressure: must be in [100000,"
     " 1e+08] Pa, got '2000 bar' (2e8 Pa)"),
    # issue 19.7: a plain number in a unit slip, for the key the user wrote
    ("[winch]\nsupply_pressure = 350\n", 'winch.supply_pressure: 350 Pa is under 1 bar,'
     ' implausible (a plain number is in Pa): did you mean "350 bar" (3.5e7 Pa)?'),
    ("[winch]\nsupply_pressure = 350\nrelief_pressure = 380\n", 'winch.supply_pressure: 350'
     ' Pa is under 1 bar, implausible (a plain number is in Pa): did you mean "350 bar"'),
    ("[winch]\nrelief_pressure = 380\n", 'did you mean "380 bar" (3.8e7 Pa)?'),
    ("[winch]\nload_mass = 100\n", 'winch.load_mass: 100 kg is under 1 t, implausible (a plain'
     ' number is in kg): did you mean "100 t" (1e5 kg)?'),
    ("[winch]\nrated_load = 200\n", 'winch.rated_load: 200 kg is under 1 t'),
    ("[winch]\nmax_speed = 62.5\n", 'winch.max_speed: 62.5 m/s is over 10 m/s, implausible (a'
     ' plain number is in m/s): did you mean "62.5 m/min" (1.042 m/s)?'),
    ("[winch]\nmotor_displacement = 355\n", 'did you mean "355 ml/rev" (5.65e-5 m^3/rad)?'),
    ("[winch]\nmax_motor_speed = 2000\n", 'did you mean "2000 rpm" (209.4 rad/s)?'),
    ("[winch]\nchamber_volume = 4\n", 'did you mean "4 l" (0.004 m^3)?'),
    ('[winch]\nmotor_displacement = "355 ml"\n', "winch.motor_displacement: '355 ml' names no"
     ' angle; expected m^3/rad: give it per revolution or radian, e.g. "355 ml/rev"'),
    ('[winch]\nload_mass = "heavy"\n', "winch.load_mass: unknown unit in 'heavy'"),
    ("[winch]\nrelief_pressure = 3.0e7\n", "winch.relief_pressure: must be in"),
    ("[winch]\nload_mass = 1.9e6\n", "winch: load_mass 1.9e+06 kg needs 2066 bar to hoist"),
    ("[vessel]\ntip_position = [1.0, 2.0]\n", "vessel.tip_position: must be [x, y, z] in m"),
    ("[vessel]\ntip_position = [1e300, 0, 45]\n", "vessel.tip_position: must be [x, y, z] in m"
     " with x in [-500, 500], y in [-500, 500], z in [-50, 500], got [1e+300, 0, 45]"),
    ('[vessel]\nraos = "nowhere.csv"\n', "nowhere.csv"),
    ('[vessel]\nraos = "capytain"\n', 'vessel.raos: must be "default", "parametric", "capytaine"'
     " or the path of a RAO CSV, got 'capytain' (no such file); did you mean 'capytaine'?"),
    ('[vessel]\nraos = "parametric"\nheave_period = 0.0\n',
     "vessel.heave_period: must be in [2, 60] s, got 0.0"),
    ('[vessel]\nraos = "parametric"\nheave_period = 1e-9\n',
     "vessel.heave_period: must be in [2, 60] s, got 1e-09"),
    ('[vessel]\nraos = "parametric"\nroll_damping = "low"\n',
     "vessel.roll_damping: must be a finite number"),
    ('[vessel]\nraos = "parametric"\ndecay_depth = -1.0\n',
     "vessel.decay_depth: must be in [0, 250] m, got -1.0"),
    ('[vessel]\nraos = "parametric"\nheave_periode = 9.0\n',
     "vessel.heave_periode: unknown key; did you mean 'heave_period'?"),
    ("[vessel]\nheave_period = 9.0\n", 'vessel.heave_period: applies only with raos ='
     ' "parametric" (here raos = "default"), got 9.0 s; remove the key or keep its default 8.2 s'),
    ('[vessel]\nraos = "parametric"\nkg = 12.0\n', 'vessel.kg: applies only with raos ='
     ' "capytaine" (here raos = "parametric"), got 12.0 m'),
    ('[vessel]\nraos = "capytaine"\nkg = 30.0\n', "vessel.kg: must be < KB + BM_T = 17.22 m"
     " (a stable box, positive GM_T), got 30.0"),
    ('[vessel]\nraos = "capytaine"\npanel_size = 0.5\n',
     "vessel.panel_size: must give at most 8000 hull panels, got 0.5"),
    ('[vessel]\nraos = "capytaine"\nviscous_roll_damping = 2.0\n',
     "vessel.viscous_roll_damping: must be in [0, 1], got 2.0"),
    ("[mru]\nnoise_std = -0.01\n", "mru.noise_std: must be in [0, 5] m, got -0.01"),
    ("[mru]\nrate = 50.0\n", "mru.rate: must equal 1 / loop.period = 100 Hz"),
    ("[loop]\ndead_time = 9.0\n", "loop.dead_time: must be in [0, 5] s, got 9.0"),
    ('[loop]\nplant = "exact"\n', 'loop.plant: must be "orifice" or "linear"'),
    ("[loop]\nend_stop = 1\n", "loop.end_stop: must be true or false, got 1"),
    ('[controller]\nname = "best"\n', "controller.name: must be one of pid, "),
    ("[winch\n", "not valid TOML"),
]


@pytest.mark.parametrize(("text", "message"), BAD_RIGS)
def test_bad_rig_files_get_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, message: str
) -> None:
    rig = tmp_path / "bad.toml"
    rig.write_text(text, encoding="utf-8")
    assert main(["simulate", "--mode", "speed", "--hs", "2", "--rig", str(rig)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err
    assert message in err, err


def test_missing_rig_file_and_init_refusing_to_overwrite(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    missing = tmp_path / "none.toml"
    assert main(["simulate", "--mode", "speed", "--hs", "2", "--rig", str(missing)]) == 2
    assert f"heavecomp init {missing}" in capsys.readouterr().err
    assert main(["simulate", "--mode", "speed", "--hs", "2", "--rig", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err
    rig = tmp_path / "r.toml"
    assert main(["init", str(rig)]) == 0
    assert main(["init", str(rig)]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["init", str(rig), "--force"]) == 0
    assert main(["init", str(tmp_path / "no" / "such" / "r.toml")]) == 2
    assert "cannot write" in capsys.readouterr().err


def test_every_key_of_the_written_file_carries_its_unit(tmp_path: Path) -> None:
    text = Rig.default().to_toml()
    keys = [ln for ln in text.splitlines() if ln and not ln.startswith(("#", "["))]
    assert len(keys) == 51  # [vessel] 18: raos, tip, 7 parametric and 9 capytaine keys;
    # [mru] 5: noise_std, rate, latency, model, accuracy
    assert all("  # [" in ln for ln in keys)


def test_every_number_has_a_physical_range_written_by_init(tmp_path: Path) -> None:
    from dataclasses import fields

    from heavecomp.rig import _SECTION_TYPES, _allowed

    lines = Rig.default().to_toml().splitlines()
    example = load_rig(Path(__file__).parents[1] / "examples" / "rig-150t.toml")
    for sec, cls in _SECTION_TYPES.items():
        for f in fields(cls):
            md = f.metadata
            if md["check"] not in ("range", "count", "point"):
                assert md["check"] in ("text", "plant", "controller", "bool", "choice"), f.name
                continue
            line = next(ln for ln in lines if ln.startswith(f"{f.name} = "))
            assert line.endswith(f"; {_allowed(md)}"), line  # the range in the comment
            for rig in (Rig.default(), example):  # both well inside their ranges
                value = getattr(getattr(rig, sec), f.name)
                lo, hi = md["lo"], md["hi"]
                if md["check"] == "point":
                    assert all(a <= x <= b for x, a, b in zip(value, lo, hi, strict=True))
                else:
                    assert lo <= value <= hi, (sec, f.name, value)


def test_rig_changes_the_benchmark_runs() -> None:
    from heavecomp.experiments import run_bench

    rig = parse_rig({"winch": {"load_mass": 150000.0}, "mru": {"noise_std": 0.01}})
    kw = {"seeds": (0,), "controllers": ("pid-smith",), "modes": ("displacement",),
          "cases": AHC_BENCH.cases[3:4]}
    base = run_bench(**kw)[0].result
    mine = run_bench(**kw, system=rig.system())[0].result
    sy = mine.scenario.system
    assert sy.winch.load_mass == 150000.0 and sy.mru.noise_std == 0.01
    assert mine.metrics.accuracy != base.metrics.accuracy
    assert CraneVessel.default().tip_position == (-40.0, 22.0, 45.0)


def test_predict_and_live_take_the_rig(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import argparse

    from heavecomp.live import cli as live_cli

    rig = Path(__file__).parents[1] / "examples" / "rig-150t.toml"
    base = _json(capsys, ["predict", "--hs", "2", "--json"])
    mine = _json(capsys, ["predict", "--hs", "2", "--json", "--rig", str(rig)])
    assert mine["error_pct"] != base["error_pct"]  # another tip, another MRU noise
    p = argparse.ArgumentParser()
    live_cli.add_parser(p.add_subparsers(dest="command"))
    args = p.parse_args(["live", "--simulate", "--rig", str(rig), "--delay", "0.4"])
    args.delay = 0.4
    sc = live_cli._scenario(args)
    sy = sc.system
    assert sy.winch.load_mass == 150000.0 and sy.mru.noise_std == 0.01 and sy.delay == 0.4
    assert sc.system.vessel.tip_position == (-30.0, 18.0, 40.0)


def test_python_m_heavecomp_live_does_not_import_the_main_cli() -> None:
    import subprocess
    import sys

    code = ("import sys\nfrom heavecomp.live import cli\ntry:\n    rc = cli.main(['--bogus'])\n"
            "except SystemExit as exc:\n    rc = exc.code\n"
            "print(rc, 'heavecomp.cli' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=False)
    assert out.stdout.split() == ["2", "False"], out
    assert out.stderr.count("\n") == 1 and "unrecognized arguments: --bogus" in out.stderr
