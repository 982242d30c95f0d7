"""Measured motion through the closed loop (heavecomp.simulation.measured, simulate --motion)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from heavecomp.cli import main
from heavecomp.io import HeaveRecord
from heavecomp.scenarios import AHC_BENCH, bench_scenario
from heavecomp.simulation import simulate
from heavecomp.simulation.measured import record_motion
from heavecomp.simulation.signals import tip_motion

T_END = 400.0


def _synthetic(mode: str = "displacement"):
    sc = bench_scenario(AHC_BENCH.cases[3], mode, 0, t_end=T_END)
    n = int(round(T_END / sc.dt)) + 1
    return sc, tip_motion(sc.sea, 0, sc.dt, n, 0.0, sc.delay, None)


def _write_csv(path: Path, t: np.ndarray, z: np.ndarray) -> Path:
    np.savetxt(path, np.column_stack([t, z]), delimiter=",", header="time,heave", comments="")
    return path


@pytest.mark.parametrize("step", [78, 10])  # 1.28 Hz (a CDIP buoy's rate) and 10 Hz
def test_a_synthetic_sea_replayed_from_a_record_gives_the_same_figures(step: int) -> None:
    # the record is the synthetic crane-tip motion sampled every `step` samples; replayed
    # (resampled band-limited, same MRU noise stream) it must give the synthetic run's
    # accuracy. Measured differences <= 0.23 points over these cases and the 700 s runs;
    # the record loses the sea's content above its Nyquist frequency (0.64 Hz at 1.28 Hz)
    sc, m = _synthetic()
    rec = HeaveRecord(t=np.arange(0, m.z.size, step) * sc.dt, z=m.z[::step], dt=step * sc.dt)
    mm = record_motion(rec, sc.dt, sc.noise_std, sc.delay, sc.seed)
    n = mm.motion.z.size
    sc_r = sc.with_(t_end=(n - 1) * sc.dt)
    # the replayed motion itself: within 1 % of the motion's range, in the band that matters
    np.testing.assert_allclose(mm.motion.z, m.z[:n], atol=0.01 * np.ptp(m.z))
    for ctrl in ("pid-smith-ar", "recommended", "oracle"):
        direct = simulate(sc_r, ctrl).metrics.accuracy
        replay = simulate(sc_r, ctrl, motion=mm.motion).metrics
        assert abs(100 * (replay.accuracy - direct)) < 0.5, ctrl
        assert np.isnan(replay.information_limit)  # no true spectrum for a record


def test_simulate_motion_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sc, m = _synthetic()
    path = _write_csv(tmp_path / "rec.csv", np.arange(0, m.z.size, 40) * sc.dt, m.z[::40])
    assert main(["simulate", "--motion", str(path), "--mode", "speed", "--json",
                 "--controller", "recommended", "--mru-noise", "0.01"]) == 0
    out = json.loads(capsys.readouterr().out)  # valid JSON: no NaN in it
    assert out["motion_file"] == str(path)
    assert out["motion_rate_hz"] == pytest.approx(2.5)
    assert "resample_poly" in out["motion_method"]
    assert out["information_limit_pct"] is None
    assert out["mru_noise_m"] == 0.01 and out["t_end_s"] == pytest.approx(T_END, abs=0.5)
    assert 80.0 < out["accuracy_pct"] < 100.0
    assert out["hs_m"] == pytest.approx(4 * np.std(m.z), rel=0.05)


def test_long_gaps_keep_the_longest_stretch() -> None:
    dt = 0.5
    t = np.arange(2000) * dt
    z = np.sin(0.8 * t)
    z[300:360] = np.nan  # 30 s: too long to bridge
    z[1000:1002] = np.nan  # 1 s: bridged
    mm = record_motion(HeaveRecord(t=t, z=z, dt=dt), 0.01, 0.0, 0.5, 0)
    assert mm.duration == pytest.approx((2000 - 360 - 1) * dt, abs=0.02)
    assert any("longest stretch" in n for n in mm.notes)
    assert any("bridged" in n for n in mm.notes)


@pytest.mark.parametrize(("argv", "message"), [
    (["--controller", "wiener"], "true spectrum"),
    (["--hs", "2"], "leave out --hs"),
    (["--motion-scale", "0"], "--motion-scale must not be 0"),
])
def test_bad_motion_runs_get_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                      argv: list[str], message: str) -> None:
    sc, m = _synthetic()
    path = _write_csv(tmp_path / "rec.csv", np.arange(0, m.z.size, 40) * sc.dt, m.z[::40])
    assert main(["simulate", "--motion", str(path), "--mode", "speed", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_a_short_record_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    t = np.arange(0, 100.0, 0.5)
    path = _write_csv(tmp_path / "short.csv", t, np.sin(t))
    assert main(["simulate", "--motion", str(path), "--mode", "speed"]) == 2
    assert "a run needs at least 180 s" in capsys.readouterr().err


@pytest.mark.parametrize("mode", ["displacement", "speed"])
def test_no_controller_diverges_on_a_clean_band_limited_record_over_an_hour(mode: str) -> None:
    # issue 9 item 8: a noise-free record resampled from 1.28 Hz (band-limited: the AR's
    # normal matrix is near singular above 0.64 Hz) for 1 h. Measured (S4, seed 0):
    # predictors 91.7-99.6 %, pid / pid-smith 33-62 % (their lag, as with noise)
    sc = bench_scenario(AHC_BENCH.cases[3], mode, 0, t_end=3700.0, noise_std=0.0)
    n = int(round(sc.t_end / sc.dt)) + 1
    m = tip_motion(sc.sea, 0, sc.dt, n, 0.0, sc.delay, None)
    rec = HeaveRecord(t=np.arange(0, n, 78) * sc.dt, z=m.z[::78], dt=78 * sc.dt)
    mm = record_motion(rec, sc.dt, 0.0, sc.delay, 0)
    sc = sc.with_(t_end=mm.duration)
    for ctrl in ("pid", "pid-smith", "pid-smith-ar", "pid-smith-ar-ff", "kalman",
                 "ar-ff-robust", "recommended", "oracle"):
        met = simulate(sc, ctrl, motion=mm.motion).metrics
        floor = 0.30 if ctrl in ("pid", "pid-smith") else 0.90
        assert met.accuracy > floor, (ctrl, met.accuracy)
        assert met.peak_residual < (0.8 if floor == 0.30 else 0.15), (ctrl, met.peak_residual)
