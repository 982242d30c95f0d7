"""Measured motion through the closed loop (heavecomp.simulation.measured, simulate --motion)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from heavecomp._validation import HeavecompInputError
from heavecomp.cli import main
from heavecomp.io import HeaveRecord
from heavecomp.scenarios import AHC_BENCH, bench_scenario
from heavecomp.simulation import simulate
from heavecomp.simulation.measured import record_motion, screen_record
from heavecomp.simulation.signals import tip_motion

T_END = 400.0


def _synthetic(mode: str = "displacement"):
    sc = bench_scenario(AHC_BENCH.cases[3], mode, 0, t_end=T_END)
    n = int(round(T_END / sc.system.dt)) + 1
    return sc, tip_motion(sc.sea, 0, sc.system.dt, n, 0.0, sc.system.delay, None)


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
    dt = sc.system.dt
    rec = HeaveRecord(t=np.arange(0, m.z.size, step) * dt, z=m.z[::step], dt=step * dt)
    mm = record_motion(rec, sc.system.dt, sc.system.mru.noise_std, sc.system.delay, sc.seed)
    n = mm.motion.z.size
    sc_r = sc.with_(t_end=(n - 1) * sc.system.dt)
    # the replayed motion itself: within 1 % of the motion's range, in the band that matters
    np.testing.assert_allclose(mm.motion.z, m.z[:n], atol=0.01 * np.ptp(m.z))
    for ctrl in ("pid-smith-ar", "recommended", "oracle"):
        direct = simulate(sc_r, ctrl).metrics.accuracy
        replay = simulate(sc_r, ctrl, motion=mm.motion).metrics
        assert abs(100 * (replay.accuracy - direct)) < 0.5, ctrl
        assert np.isnan(replay.information_limit)  # no true spectrum for a record


def test_simulate_motion_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sc, m = _synthetic()
    path = _write_csv(tmp_path / "rec.csv", np.arange(0, m.z.size, 40) * sc.system.dt, m.z[::40])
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
    path = _write_csv(tmp_path / "rec.csv", np.arange(0, m.z.size, 40) * sc.system.dt, m.z[::40])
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
    n = int(round(sc.t_end / sc.system.dt)) + 1
    m = tip_motion(sc.sea, 0, sc.system.dt, n, 0.0, sc.system.delay, None)
    rec = HeaveRecord(t=np.arange(0, n, 78) * sc.system.dt, z=m.z[::78], dt=78 * sc.system.dt)
    mm = record_motion(rec, sc.system.dt, 0.0, sc.system.delay, 0)
    sc = sc.with_(t_end=mm.duration)
    for ctrl in ("pid", "pid-smith", "pid-smith-ar", "pid-smith-ar-ff", "kalman",
                 "ar-ff-robust", "recommended", "oracle"):
        met = simulate(sc, ctrl, motion=mm.motion).metrics
        floor = 0.30 if ctrl in ("pid", "pid-smith") else 0.90
        assert met.accuracy > floor, (ctrl, met.accuracy)
        assert met.peak_residual < (0.8 if floor == 0.30 else 0.15), (ctrl, met.peak_residual)


# --- issue 17: time gaps, the plausibility gate, sampling -----------------------
def _sea(t: np.ndarray) -> np.ndarray:
    """A small irregular sea [m] (Hs about 1.8 m, periods 5-10 s)."""
    return (0.5 * np.sin(2 * np.pi * t / 8.0) + 0.3 * np.sin(2 * np.pi * t / 5.3 + 1.0)
            + 0.2 * np.sin(2 * np.pi * t / 9.7 + 2.0))


@pytest.mark.parametrize(("lost", "bridged"), [(slice(600, 700), False), (slice(600, 603), True)])
def test_a_time_jump_is_a_gap_exactly_like_missing_samples(lost: slice, bridged: bool) -> None:
    # the same samples left out of the file (a jump in its times) or kept as NaN: the same
    # motion, sample for sample; 50 s are too long to bridge, 1.5 s are bridged
    dt = 0.5
    t = np.arange(2000) * dt
    z = _sea(t)
    nan = z.copy()
    nan[lost] = np.nan
    keep = np.ones(t.size, dtype=bool)
    keep[lost] = False
    by_nan = record_motion(HeaveRecord(t, nan, dt), 0.01, 0.0, 0.5, 0)
    by_jump = record_motion(HeaveRecord(t[keep], z[keep], dt), 0.01, 0.0, 0.5, 0)
    np.testing.assert_array_equal(by_jump.motion.z, by_nan.motion.z)
    assert by_jump.duration == by_nan.duration
    notes = " ".join(by_jump.notes)
    if bridged:
        assert by_jump.duration == pytest.approx((t.size - 1) * dt)
        assert "bridged" in notes and not by_jump.stretch
    else:  # the longest stretch: samples 700..1999, 650 s, from 350 s to 1000 s
        assert by_jump.duration == pytest.approx((2000 - 700 - 1) * dt)
        assert "a time jump of 50.5 s" in notes and "350.0 s to 1000.0 s" in notes
        assert "350.0 s to 1000.0 s" in by_jump.stretch


def _spiky_record(tmp_path: Path, spike: float | None) -> Path:
    t = np.arange(0, 400.0, 0.1)
    z = _sea(t)
    if spike is not None:
        z[2000] = spike  # at 200.0 s
    return _write_csv(tmp_path / ("spike.csv" if spike else "clean.csv"), t, z)


def test_a_spike_is_removed_counted_and_located() -> None:
    t = np.arange(0, 400.0, 0.1)
    clean = HeaveRecord(t, _sea(t), 0.1, "clean")
    z = _sea(t)
    z[2000] = 500.0  # one corrupt sample, 500 m
    mm = record_motion(HeaveRecord(t, z, 0.1, "spiky"), 0.01, 0.0, 0.5, 0)
    ref = record_motion(clean, 0.01, 0.0, 0.5, 0)
    (line,) = mm.warnings
    assert "1 heave sample(s) implausible" in line and "at 200.0 s" in line
    assert not ref.warnings
    # bridged by linear interpolation over 0.2 s: Hs within 0.1 % of the clean record's
    # (before the gate: Hs 22 m from a 2 m sea, and 26 000 bar in the run)
    assert mm.sea_estimate()[0] == pytest.approx(ref.sea_estimate()[0], rel=1e-3)
    assert np.max(np.abs(mm.motion.z)) < 1.2 * np.max(np.abs(ref.motion.z))
    assert any("1 implausible sample(s) set to NaN" in n for n in mm.notes)


def test_simulate_motion_with_a_spike_warns_and_runs_the_clean_sea(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _spiky_record(tmp_path, 500.0)
    assert main(["simulate", "--motion", str(path), "--mode", "speed", "--json"]) == 0
    cap = capsys.readouterr()
    out = json.loads(cap.out)
    (warning,) = [ln for ln in cap.err.splitlines() if ln.strip()]
    assert warning.startswith("heavecomp: warning: --motion: ") and "implausible" in warning
    assert out["motion_warnings"] and "implausible" in out["motion_warnings"][0]
    assert out["hs_m"] == pytest.approx(4 * np.std(_sea(np.arange(0, 400.0, 0.1))), rel=0.01)
    assert out["max_pressure_bar"] < 1000.0  # 26 305 bar before the gate


@pytest.mark.parametrize(("every", "refused"), [(16, True), (33, False)])  # 6.2 %, 3.0 %
def test_more_than_five_percent_implausible_is_refused(every: int, refused: bool) -> None:
    t = np.arange(0, 300.0, 0.1)
    z = np.where(np.arange(t.size) % every == 5, 100.0, _sea(t))
    rec = HeaveRecord(t, z, 0.1, "many.csv")
    if refused:
        with pytest.raises(HeavecompInputError, match=r"many.csv: \d+ of 3000 .*implausible"
                           r".*5 %.*--motion-scale"):
            screen_record(rec, scale_option="--motion-scale")
    else:
        out = screen_record(rec)
        assert np.count_nonzero(np.isnan(out.record.z)) == np.count_nonzero(z == 100.0)
        assert "more place(s)" in out.warnings[0]


def test_a_flat_record_is_refused_and_a_still_one_warned() -> None:
    t = np.arange(0, 300.0, 0.1)
    with pytest.raises(HeavecompInputError, match="zeros.csv: the record is flat.*--heave-column"):
        screen_record(HeaveRecord(t, 0 * t, 0.1, "zeros.csv"), column_option="--heave-column")
    # a sea in km read as metres: Hs 0.0018 m
    (line,) = screen_record(HeaveRecord(t, _sea(t) / 1000, 0.1, "km.csv")).warnings
    assert "km.csv: its Hs (4 std) is only 0.0018 m" in line and "metres" in line


def test_an_offset_is_warned_with_its_duration() -> None:
    t = np.arange(0, 400.0, 0.1)
    z = _sea(t)
    z[2000:] += 3.0  # the record carries a 3 m offset from 200 s
    out = screen_record(HeaveRecord(t, z, 0.1, "offset.csv"))
    offset = [w for w in out.warnings if "carry an offset" in w]
    assert len(offset) == 1 and " s of the record carry an offset" in offset[0]
    seconds = float(offset[0].split("offset.csv: ")[1].split(" s of")[0])
    assert 150.0 < seconds <= 200.0  # the gate needs a few seconds to class it


def test_infinite_values_are_missing_samples_and_warned() -> None:
    t = np.arange(0, 300.0, 0.1)
    z = _sea(t)
    nan, inf = z.copy(), z.copy()
    nan[[100, 1000]] = np.nan
    inf[[100, 1000]] = [np.inf, -np.inf]
    rec = HeaveRecord(t, inf, 0.1, "inf.csv")
    assert rec.n_infinite == 2
    mm_inf = record_motion(rec, 0.01, 0.0, 0.5, 0)
    mm_nan = record_motion(HeaveRecord(t, nan, 0.1, "nan.csv"), 0.01, 0.0, 0.5, 0)
    np.testing.assert_array_equal(mm_inf.motion.z, mm_nan.motion.z)
    assert any("2 heave value(s) are infinite" in w for w in mm_inf.warnings)
    assert not mm_nan.warnings


def test_predict_input_with_inf_says_so(tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    t = np.arange(0, 400.0, 0.1)
    z = _sea(t)
    z[[50, 3000]] = np.inf
    path = _write_csv(tmp_path / "inf.csv", t, z)
    assert main(["predict", "--input", str(path), "--json"]) == 0
    cap = capsys.readouterr()
    out = json.loads(cap.out)
    assert "2 heave value(s) are infinite" in cap.err
    assert any("2 infinite heave cell(s)" in n for n in out["notes"])
    assert out["gaps"] == 2 and out["warnings"]
    assert out["segment_start_s"] == pytest.approx(5.1)  # after the first one


def test_predict_input_reports_the_stretch_after_a_time_jump(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    t = np.r_[np.arange(0, 150.0, 0.1), np.arange(650.0, 800.0, 0.1)]
    path = _write_csv(tmp_path / "jump.csv", t, _sea(t))
    assert main(["predict", "--input", str(path)]) == 0
    line = capsys.readouterr().out
    assert "0.0 s to 150.0 s of the record's 800 s; 1 gap(s)" in line


def test_simulate_motion_after_a_time_jump_uses_the_longest_stretch(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # 800 s with a 100 s jump: 400 s before it, 300 s after; the run takes the first 400 s
    # (before issue 17 the two were spliced into a 699.5 s run)
    t = np.r_[np.arange(0, 400.0, 0.5), np.arange(500.0, 800.0, 0.5)]
    path = _write_csv(tmp_path / "jump.csv", t, _sea(t))
    assert main(["simulate", "--motion", str(path), "--mode", "speed", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["t_end_s"] == pytest.approx(399.5, abs=0.01)
    notes = " ".join(out["motion_notes"])
    assert "a time jump of 100.5 s" in notes and "0.0 s to 400.0 s of the record's 800 s" in notes


@pytest.mark.parametrize(("rate", "needle"), [
    (0.2, "too slowly for its waves"),  # an 8 s sea sampled every 5 s: aliased
    (1.28, "below 2 Hz"),  # a buoy's rate: resolved, warned of the rate only
    (0.8, "would be aliased"),  # a 5-10 s sea at 0.8 Hz: its own spectrum looks clean,
    (10.0, None),               # but 2-5 s waves could hide in it: never "little is lost"
])
def test_a_record_sampled_too_slowly_is_warned(rate: float, needle: str | None) -> None:
    t = np.arange(0, 3000.0, 1.0 / rate)
    out = screen_record(HeaveRecord(t, _sea(t), 1.0 / rate, "r.csv"))
    if needle is None:
        assert out.warnings == ()
    else:
        (line,) = [w for w in out.warnings if "sampled at" in w]  # (0.2 Hz: an offset too)
        assert needle in line and f"{rate / 2:g} Hz" in line
    if rate == 1.28:
        assert "little wave motion is lost" in line
    if rate == 0.8:
        assert "little wave motion is lost" not in line
    np.testing.assert_array_equal(out.record.z, _sea(t))  # a warning changes nothing
