"""End-to-end tests of the command line (subprocesses, as a user runs it)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

CMD = [sys.executable, "-m", "heavecomp"]


def run(*args: str, timeout: float = 300.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*CMD, *args], capture_output=True, text=True, timeout=timeout)


def test_help_is_fast_and_light() -> None:
    r = run("--help")
    assert r.returncode == 0
    assert "reproduce" in r.stdout and "simulate" in r.stdout and "predict" in r.stdout
    # import heavecomp must not pull in the heavy stack
    code = (
        "import sys, heavecomp; "
        "print(sorted(m for m in ('numba', 'scipy', 'matplotlib', 'rich') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("simulate", "--mode", "speed", "--hs", "-1"), "--hs"),
        (("simulate", "--mode", "speed", "--hs", "nan"), "--hs"),
        (("simulate", "--mode", "speed", "--hs", "1", "--tp", "0"), "--tp"),
        (("simulate", "--mode", "speed", "--hs", "1", "--controller", "foo"), "controller"),
        (("simulate", "--mode", "foo", "--hs", "1"), "mode"),
        (("simulate", "--mode", "speed", "--hs", "1", "--delay", "-0.1"), "delay"),
        (("predict", "--input", "no/such/file.csv"), "not found"),
        (("predict",), "--hs"),
        (("reproduce", "--seeds", "0"), "--seeds"),
        (("simulate", "--mode", "speed", "--hs", "1", "--hours", "-1"), "--hours"),
        (("simulate", "--mode", "speed", "--hs", "1", "--hours", "1", "--controller",
          "wiener"), "wiener"),
    ],
)
def test_bad_input_one_line_exit_2(args: tuple[str, ...], needle: str) -> None:
    r = run(*args)
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert needle in lines[0]
    assert "Traceback" not in r.stderr


def test_predict_csv_with_nan_and_missing_column(tmp_path: Path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("time,heave\n0,0.1\n0.1,nan\n0.2,0.3\n0.3,0.1\n0.4,0.0\n")
    r = run("predict", "--input", str(bad))
    assert r.returncode == 2 and "NaN" in r.stderr and "Traceback" not in r.stderr
    r = run("predict", "--input", str(bad), "--heave-column", "z")
    assert r.returncode == 2 and "'z'" in r.stderr


def test_simulate_json() -> None:
    r = run("simulate", "--mode", "displacement", "--hs", "1.0", "--controller", "oracle", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    for key in (
        "mode", "hs_m", "tp_s", "delay_s", "controller", "seed", "accuracy_pct",
        "rms_efficiency_pct", "peak_residual_m", "max_stroke_m", "max_speed_m_per_min",
        "limit_fraction",
    ):
        assert key in out
    assert out["tp_s"] == pytest.approx(6.5)  # AHC-Bench Tp for Hs = 1.0 m
    assert out["mode"] == "displacement" and out["controller"] == "oracle"
    assert 50.0 < out["accuracy_pct"] <= 100.0
    assert out["max_speed_m_per_min"] > 0.0


def test_simulate_hours_streams_a_long_run() -> None:
    r = run("simulate", "--mode", "displacement", "--hs", "2.0", "--controller", "recommended",
            "--hours", "0.25", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["t_end_s"] == pytest.approx(100.0 + 900.0)
    assert 90.0 < out["accuracy_pct"] <= 100.0


def test_predict_synthetic_and_csv_agree_on_format(tmp_path: Path) -> None:
    r = run("predict", "--hs", "2.0", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["order"] == len(out["coefficients"]) and out["order"] >= 1
    assert 0.0 <= out["error_pct"] < 200.0
    # a clean sinusoid in a CSV file: AR(2) is exact, so the forecast error is tiny
    import numpy as np

    t = np.arange(0, 130, 0.1)
    path = tmp_path / "sine.csv"
    np.savetxt(path, np.c_[t, np.sin(2 * np.pi * t / 8.0)], delimiter=",",
               header="time,heave", comments="")
    r = run("predict", "--input", str(path), "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["error_pct"] < 1e-3


def test_reproduce_one_seed(tmp_path: Path) -> None:
    r = run("reproduce", "--seeds", "1", "--out", str(tmp_path), timeout=900)
    assert r.returncode == 0, r.stderr
    assert "Table 1" in r.stdout and "Table 2" in r.stdout
    import csv

    for name in ("table1.csv", "table2.csv"):
        rows = list(csv.DictReader((tmp_path / name).open()))
        assert len(rows) == 6 * 5  # the four AHC-Bench controllers and `recommended`
        assert {"hs_m", "tp_s", "controller", "mean_pct", "worst_pct", "paper_pct"} <= set(rows[0])
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert len(summary["runs"]) == 6 * 2 * 5
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert "fig4_prediction.png" in pngs and len(pngs) == 9


def test_compare_quick(tmp_path: Path) -> None:
    r = run("compare", "--quick", "--seeds", "1", "--out", str(tmp_path), timeout=900)
    assert r.returncode == 0, r.stderr
    import csv

    rows = list(csv.DictReader((tmp_path / "compare.csv").open()))
    ctrls = {row["controller"] for row in rows}
    assert {"pid", "pid-smith-ar", "recommended", "wiener", "oracle"} <= ctrls
    sweep = list(csv.DictReader((tmp_path / "delay_sweep.csv").open()))
    assert {float(row["delay_s"]) for row in sweep} == {0.0, 0.5, 1.0}
    robust = list(csv.DictReader((tmp_path / "robustness.csv").open()))
    variants = {row["variant"] for row in robust}
    assert {"nominal", "tau -30%", "tau +30%", "noise x2"} <= variants
    # the recommended controller stays stable under every model error of +-30 %
    assert all(row["stable"] == "True" for row in robust if row["controller"] == "recommended")
    for name in ("compare.png", "delay_sweep.png"):
        assert (tmp_path / name).stat().st_size > 10_000


@pytest.mark.parametrize("mode", ["displacement", "speed"])
def test_simulate_text_leads_with_metres(mode: str) -> None:
    # issue 19.8: the load's residual heights beside the tip's, then Pc or Hc by name;
    # speed mode puts the position residual beside Hc
    r = run("simulate", "--mode", mode, "--hs", "2", "--controller", "pid-smith-ar")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert "significant height" in lines[1] and "largest height" in lines[1]
    assert lines[2].split()[:3] == ["load", "(hook)", "residual"]
    assert lines[3].split()[:3] == ["crane", "tip,", "uncompensated"]
    assert "(2 std)" in lines[4] and "max |residual|" in lines[4]
    name = "Hc (speed accuracy" if mode == "speed" else "Pc (displacement accuracy"
    assert lines[5].strip().startswith(name)
    if mode == "speed":
        assert lines[6].strip().startswith("position residual beside Hc: significant height")
    out = json.loads(run("simulate", "--mode", mode, "--hs", "2", "--controller",
                         "pid-smith-ar", "--json").stdout)
    assert f"{out['residual_significant_height_m']:.3f}" in lines[2]
    assert f"{out['tip_max_height_m']:.3f}" in lines[3]
    # the new keys beside the old ones, like for like
    assert out["residual_significant_height_m"] == out["residual_significant_m"]
    assert out["residual_max_amplitude_m"] == out["peak_residual_m"]
    assert out["residual_significant_amplitude_m"] == pytest.approx(
        out["residual_significant_m"] / 2, rel=1e-15)
    assert out["residual_max_amplitude_m"] < out["residual_max_height_m"]
    assert out["tip_significant_m"] < out["tip_max_height_m"] < 2.5 * out["tip_significant_m"]
