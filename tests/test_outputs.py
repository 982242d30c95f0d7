"""simulate --out: the time series (Parquet or CSV), run.json and run.png, written atomically."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from heavecomp.cli import main

RUN = ["simulate", "--mode", "displacement", "--hs", "2", "--controller", "pid-smith"]


def test_csv_and_parquet_time_series(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pq = pytest.importorskip("pyarrow.parquet")
    assert main([*RUN, "--json", "--out", str(tmp_path / "a"), "--format", "csv"]) == 0
    printed = json.loads(capsys.readouterr().out)  # stdout holds only the JSON object
    assert main([*RUN, "--out", str(tmp_path / "b")]) == 0
    capsys.readouterr()
    saved = json.loads((tmp_path / "a" / "run.json").read_text())
    assert saved == printed
    data = np.genfromtxt(tmp_path / "a" / "timeseries.csv", delimiter=",", names=True)
    table = pq.read_table(tmp_path / "b" / "timeseries.parquet")
    assert table.num_rows == data.shape[0] == 70001
    for name in ("t_s", "tip_z_m", "hook_y_m", "residual_m", "command"):
        np.testing.assert_allclose(table.column(name).to_numpy(), data[name], rtol=1e-9,
                                   atol=1e-12)
    # no operator travel: the residual is tip minus hook; metrics from the saved series
    np.testing.assert_allclose(data["residual_m"], data["tip_z_m"] - data["hook_y_m"],
                               atol=1e-9)
    w = (data["t_s"] >= 120.0 - 1e-9)
    pc = 1 - np.sum(np.abs(data["hook_y_m"][w] - data["tip_z_m"][w])) / np.sum(
        np.abs(data["tip_z_m"][w]))
    # the CSV keeps 10 significant digits: the accuracy recomputed from it agrees to 1e-6
    assert 100 * pc == pytest.approx(printed["accuracy_pct"], abs=1e-6)
    assert (tmp_path / "b" / "run.png").stat().st_size > 10_000
    assert not [p for p in os.listdir(tmp_path / "b") if p.endswith(".tmp")]


def test_out_into_an_unwritable_place_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert main([*RUN, "--out", str(blocker / "sub"), "--format", "csv", "--json"]) == 2
    cap = capsys.readouterr()
    assert cap.err.count("\n") == 1 and "cannot create output folder" in cap.err
    assert cap.out == ""  # refused before the run: nothing computed, nothing lost


def test_predict_out_writes_the_forecast_and_the_figure(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["predict", "--hs", "2", "--json", "--out", str(tmp_path / "p")]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert json.loads((tmp_path / "p" / "predict.json").read_text()) == printed
    data = np.genfromtxt(tmp_path / "p" / "forecast.csv", delimiter=",", names=True)
    fc = ~np.isnan(data["forecast_m"])
    assert np.count_nonzero(fc) == int(round(15.0 / 0.1))  # 15 s at the 10 Hz AR rate
    err = np.sum(np.abs(data["forecast_m"][fc] - data["truth_m"][fc])) / np.sum(
        np.abs(data["truth_m"][fc]))
    assert 100 * err == pytest.approx(printed["error_pct"], rel=1e-6)  # 10 digits kept
    assert (tmp_path / "p" / "fig4.png").stat().st_size > 10_000


def test_run_png_title_leads_with_metres_and_names_what_ran() -> None:
    from heavecomp.outputs import _figure_title

    base = {"mode": "speed", "controller": "recommended", "accuracy_pct": 95.5, "seed": 0,
            "residual_significant_height_m": 0.17, "residual_max_height_m": 0.2,
            "tip_significant_m": 1.145, "hs_m": 2.0, "tp_s": 8.0, "spectrum": "jonswap",
            "rig": {"source": "/x/rig-150t.toml"}, "benchmark": None}
    first, second = _figure_title(base).splitlines()
    assert first.startswith("load residual: significant height 0.170 m, largest height 0.200 m")
    assert "uncompensated tip: significant height 1.145 m" in first
    assert first.endswith("Hc (speed accuracy) 95.50 %")
    assert second == ("speed mode, sea Hs 2 m, Tp 8 s (jonswap), controller recommended,"
                      " rig rig-150t.toml, seed 0")
    rec = _figure_title({**base, "mode": "displacement", "motion_file": "/d/basin.csv",
                         "hs_m": 1.234, "tp_s": 9.87}).splitlines()
    assert "Pc (displacement accuracy)" in rec[0]
    assert "record basin.csv (estimated Hs 1.23 m, Tp 9.9 s)" in rec[1]
