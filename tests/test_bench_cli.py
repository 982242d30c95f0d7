"""``heavecomp bench --quick``: every figure is produced (timings are not asserted here)."""

from __future__ import annotations

import json
import math

from heavecomp.cli import main

KEYS = ("bench_wall_s", "ratio_vs_python_control", "max_abs_diff_vs_python_control",
        "ratio_vs_statsmodels", "same_order_as_statsmodels", "step_median_us", "step_p99_us",
        "peak_memory_mb_24h", "spectral_study_s", "spectral_cells_per_s",
        "campaign_runs_per_s_1", "campaign_runs_per_s_2", "campaign_overhead_pct",
        "campaign_extrapolated_10k_s", "robust_design_s")  # fmt: skip


def test_bench_quick_json_has_every_figure(capsys, tmp_path) -> None:
    assert main(["bench", "--quick", "--json", "--out", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in KEYS:
        assert key in out, key
    assert out["quick"] is True
    for key in KEYS:
        if key != "same_order_as_statsmodels":
            assert math.isfinite(out[key]) and out[key] > 0, key
    # the comparisons are of the same work: outputs equal to rounding, same AR order
    assert out["max_abs_diff_vs_python_control"] < 1e-9
    assert out["same_order_as_statsmodels"] is True
    assert out["details"]["statsmodels"]["max_abs_coef_diff"] < 1e-9
    assert out["step_p99_us"] >= out["step_median_us"]
    assert {t["key"] for t in out["targets"]} == set(KEYS) - {
        "max_abs_diff_vs_python_control", "spectral_cells_per_s", "campaign_runs_per_s_1",
        "campaign_runs_per_s_2", "campaign_extrapolated_10k_s"}
    assert json.loads((tmp_path / "bench.json").read_text())["bench_runs"] == out["bench_runs"]


def test_bench_without_the_extra_says_so_before_running(monkeypatch, capsys) -> None:
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "control" else real(name, *a))
    assert main(["bench", "--quick"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "python-control" in err[0] and "heavecomp[bench]" in err[0]
