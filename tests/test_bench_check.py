"""``heavecomp bench --check``: exit 1 naming the failed targets and the CPU, 0 if all met.

The targets are judged by a pure function of the bench's results dict
(:func:`heavecomp.bench.suite.evaluate_targets`); the suite itself is not run here.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from heavecomp.bench import suite
from heavecomp.bench.suite import TARGETS, evaluate_targets, failed_targets
from heavecomp.cli import main


def _passing() -> dict[str, Any]:
    """A results dict that meets every target (values well inside each)."""
    out: dict[str, Any] = {"quick": False, "bench_runs": 300, "cpu": "Test CPU 9000, 2 cores",
                           "details": {"campaign": {"runs": 40, "measured_runs": 2000}}}
    for key, op, target, _unit, _what in TARGETS:
        out[key] = {"<": lambda t: t / 2, "<=": lambda t: t, ">=": lambda t: t * 2,
                    "==": lambda t: t}[op](target)
    return out


def test_every_target_met() -> None:
    targets = evaluate_targets(_passing())
    assert [t["key"] for t in targets] == [k for k, *_ in TARGETS]
    assert all(t["met"] for t in targets)
    assert failed_targets(_passing()) == []
    wall = targets[0]
    assert wall["target"] == "< 5 s" and wall["what"] == "AHC-Bench (300 runs), wall time"


@pytest.mark.parametrize(("key", "value"), [
    ("bench_wall_s", 5.0),  # the bound itself fails a strict "<"
    ("bench_wall_s", 6.3),
    ("ratio_vs_python_control", 149.9),
    ("step_median_us", 5.001),  # "<=": the bound itself passes (test_every_target_met)
    ("same_order_as_statsmodels", False),
    ("campaign_overhead_pct", None),  # not measured (NaN in bench.json is null)
    ("step_p99_us", "fast"),  # a hand-edited file
])
def test_one_failed_target(key: str, value: object) -> None:
    result = {**_passing(), key: value}
    assert [t["key"] for t in failed_targets(result)] == [key]


def test_a_missing_figure_fails() -> None:
    result = _passing()
    del result["spectral_study_s"]
    assert [t["key"] for t in failed_targets(result)] == ["spectral_study_s"]


def _write(tmp_path: Path, result: dict[str, Any]) -> Path:
    path = tmp_path / "bench.json"
    path.write_text(json.dumps(result), encoding="utf-8")
    return path


def test_check_of_a_results_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ok = _write(tmp_path, _passing())
    assert main(["bench", "--check", "--json", "--results", str(ok)]) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)["bench_runs"] == 300
    assert f"all {len(TARGETS)} targets met" in cap.err and "Test CPU 9000" in cap.err

    bad = _write(tmp_path, {**_passing(), "bench_wall_s": 6.3, "step_median_us": 25.0})
    assert main(["bench", "--check", "--json", "--results", str(bad)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert f"2 of {len(TARGETS)} targets failed" in err[0] and "Test CPU 9000, 2 cores" in err[0]
    assert len(err) == 3
    assert err[1].strip().startswith("bench_wall_s:") and "6.3" in err[1] and "< 5 s" in err[1]
    assert err[2].strip().startswith("step_median_us:")
    # without --check the same file is shown, exit 0
    assert main(["bench", "--json", "--results", str(bad)]) == 0


def test_check_after_the_suite(monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                               capsys: pytest.CaptureFixture[str]) -> None:
    """The exit-code path after a (stand-in) suite run, bench.json written first."""
    monkeypatch.setattr(suite, "run_suite",
                        lambda quick=False, progress=None: {**_passing(), "bench_wall_s": 7.0})
    assert main(["bench", "--check", "--json", "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "bench_wall_s" in err and "Test CPU 9000" in err
    assert json.loads((tmp_path / "bench.json").read_text())["bench_wall_s"] == 7.0


@pytest.mark.parametrize("content", ["not json", "[1, 2]", '{"bench_wall_s": 1}'])
def test_a_bad_results_file_is_one_line(tmp_path: Path, content: str,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "bench.json"
    path.write_text(content, encoding="utf-8")
    assert main(["bench", "--check", "--results", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--results" in err[0]
