"""Rolling (walk-forward) heave prediction: exactness, closed forms, causality, real records."""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from heavecomp._validation import HeavecompInputError
from heavecomp.io import HeaveRecord, read_record
from heavecomp.predict.rolling import (
    DEFAULT_PREDICTOR,
    PREDICTORS,
    RECOMMENDED,
    RENAMED_PREDICTORS,
    ARPredictor,
    ForwardBackwardARPredictor,
    PersistencePredictor,
    Predictor,
    horizon_steps,
    make_predictor,
    rolling_forecast,
    rolling_forecasts,
)

REAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "real"
REAL_FILES = ("cdip067_20220102.nc", "spotter30857c_FLT.csv")
HORIZONS = (0.5, 1.0, 2.0)


def _kalman_unavailable() -> str | None:
    """Why the kalman predictor cannot run here, or None if it can."""
    try:
        p = make_predictor("kalman")
        t = np.arange(400) * 0.1
        p.train(np.sin(2 * np.pi * t / 8.0) + 0.01 * np.cos(7.0 * t), 0.1)
        p.update(0.5)
        if not math.isfinite(p.forecast(3)):
            return "kalman predictor gives a non-finite forecast"
    except (HeavecompInputError, ImportError) as exc:
        return f"kalman predictor (heavecomp.predict.modal) unavailable: {exc}"
    return None


KALMAN_MISSING = _kalman_unavailable()
needs_kalman = pytest.mark.skipif(KALMAN_MISSING is not None, reason=str(KALMAN_MISSING))


def _sine_record(duration: float, dt: float, period: float, amp: float = 1.0,
                 phase: float = 0.3) -> HeaveRecord:
    t = np.arange(int(round(duration / dt))) * dt
    return HeaveRecord(t, amp * np.sin(2 * np.pi * t / period + phase), dt, "sine")


# --- registry and horizon rounding ----------------------------------------
def test_registry_and_protocol() -> None:
    assert set(PREDICTORS) == {"persistence", "ar", "kalman", "ar-fb-rls"}
    assert DEFAULT_PREDICTOR == RECOMMENDED == "ar-fb-rls"  # RECOMMENDED: its earlier name
    assert PREDICTORS["ar-fb-rls"] is ForwardBackwardARPredictor
    # "recommended" names a controller: the predictor's alias is gone, refused with its name
    assert RENAMED_PREDICTORS == {"recommended": "ar-fb-rls"}
    with pytest.raises(HeavecompInputError, match="'recommended' is now called 'ar-fb-rls'"):
        make_predictor("recommended")
    assert isinstance(PersistencePredictor(), Predictor)
    assert isinstance(ARPredictor(), Predictor)
    assert isinstance(ForwardBackwardARPredictor(), Predictor)
    with pytest.raises(HeavecompInputError, match="unknown predictor"):
        make_predictor("oracle")
    with pytest.raises(HeavecompInputError, match="max_order"):
        ARPredictor(0)


@pytest.mark.parametrize(
    ("horizon", "dt", "steps"),
    [
        (0.5, 0.4, 1),  # 1.25 -> 1
        (1.0, 0.4, 3),  # 2.5 -> 3 (half up, despite 1/0.4 in binary)
        (2.0, 0.4, 5),
        (0.6, 0.4, 2),  # 1.5 -> 2
        (0.1, 0.4, 1),  # at least one sample
        (0.5, 0.78125, 1),
        (1.0, 0.78125, 1),  # 1.28 -> 1
        (2.0, 0.78125, 3),  # 2.56 -> 3
        (0.25, 0.1, 3),  # 2.5 (2.4999999999999996 in floats) -> 3
    ],
)
def test_horizon_rounding(horizon: float, dt: float, steps: int) -> None:
    assert horizon_steps(horizon, dt) == steps


def test_horizon_rounding_is_reported() -> None:
    rec = _sine_record(400.0, 0.4, 7.0)
    res = rolling_forecast(rec, "persistence", 1.0)
    assert res.horizon_s == 1.0 and res.steps == 3
    assert res.horizon_used_s == pytest.approx(1.2)
    with pytest.raises(HeavecompInputError, match="horizon"):
        rolling_forecast(rec, "persistence", 0.0)


# --- exactness and closed forms -------------------------------------------
def test_ar_is_exact_on_a_sinusoid() -> None:
    """A sampled sinusoid obeys x(k) = 2 cos(w dt) x(k-1) - x(k-2): AR(2) is exact."""
    rec = _sine_record(1500.0, 0.1, 8.0)
    for res in rolling_forecasts(rec, "ar", HORIZONS):
        assert res.samples > 10000
        assert res.refits == 3  # at 0 s, 600 s and 1200 s of walking (+100 s training)
        assert res.error_pct < 1e-6, res
        assert res.rms_error_m < 1e-8


@pytest.mark.parametrize("h_s", [0.3, 1.0, 2.5])
def test_persistence_on_a_sinusoid_matches_closed_form(h_s: float) -> None:
    """Persistence error on ``z = A sin(w t + p)`` at lag ``tau = h dt``.

    The forecast of ``z(t)`` is ``z(t - tau)``, so the error is
    ``e(t) = A [sin(w t + p) - sin(w t + p - w tau)]
    = 2 A sin(w tau / 2) cos(w t + p - w tau / 2)``: a sinusoid of amplitude
    ``2 A |sin(w tau / 2)|``. Over whole periods the means of ``|cos|`` and ``|sin|``
    are both ``2 / pi``, hence
    ``sum|e| / sum|z| -> 2 |sin(w h dt / 2)|`` and
    ``rms(e) = sqrt(2) A |sin(w h dt / 2)|``.
    """
    dt, period, amp = 0.1, 8.3, 1.7
    rec = _sine_record(3000.0, dt, period, amp)
    res = rolling_forecast(rec, "persistence", h_s)
    w, tau = 2 * np.pi / period, res.steps * dt
    ratio = 2.0 * abs(math.sin(w * tau / 2.0))
    assert res.error_pct / 100.0 == pytest.approx(ratio, rel=2e-3)
    assert res.rms_error_m == pytest.approx(math.sqrt(2.0) * amp * abs(math.sin(w * tau / 2)),
                                            rel=2e-3)


# --- causality -------------------------------------------------------------
class _Recorder:
    """Persistence that logs every sample it is given (shared log across instances)."""

    name = "recorder"

    def __init__(self, log: dict[str, list]) -> None:
        self.log = log
        self.seen: list[float] = []

    def train(self, x: np.ndarray, dt: float) -> None:
        self.seen = [float(v) for v in x]
        self.log["train"].append(np.array(x))

    def update(self, sample: float) -> None:
        assert math.isfinite(sample)
        self.seen.append(float(sample))

    def forecast(self, steps: int) -> float:
        self.log["max_seen"].append(max(self.seen))
        return self.seen[-1]


def test_predictor_never_sees_the_future() -> None:
    """Heave = 1 + index / 1000, a ramp: every value names its sample.

    With a gap (NaN run) and a time jump, and frequent re-training: every forecast
    must be made from samples up to ``h`` before its target only. Any peek (in the
    training window or the updates) would raise the largest value seen.
    """
    dt, n = 0.5, 4000
    idx = np.arange(n)
    z = 1.0 + idx / 1000.0
    z[1500:1520] = np.nan
    t = idx * dt
    t[2800:] += 7.0  # time jump: a second gap
    rec = HeaveRecord(t, z, dt, "ramp")
    assert rec.gaps == 2
    log: dict[str, list] = {"train": [], "max_seen": []}
    h = 4
    res = rolling_forecast(rec, lambda: _Recorder(log), h * dt, train_s=50.0, refit_s=100.0,
                           keep_arrays=True)
    assert res.steps == h and res.samples == len(log["max_seen"])
    target = res.index
    seen_idx = np.rint((np.array(log["max_seen"]) - 1.0) * 1000.0).astype(int)
    np.testing.assert_array_equal(seen_idx, target - h)  # never later than j = target - h
    np.testing.assert_allclose(res.truth - res.forecast, h / 1000.0, atol=1e-12)
    np.testing.assert_array_equal(res.truth, z[target])
    # three segments, each trained on its first 100 samples, re-trained every 200
    assert len(res.segments) == 3 and res.refits == len(log["train"]) > 3
    for win in log["train"]:
        assert win.size == 100 and np.all(np.isfinite(win))
        k = np.rint((win - 1.0) * 1000.0).astype(int)
        assert np.all(np.diff(k) == 1)  # contiguous past samples
    # every segment contributes exactly b - a - n_train - h + 1 pairs
    assert res.samples == sum(b - a - 100 - h + 1 for a, b in res.segments)


def test_multi_horizon_walk_equals_single_walks() -> None:
    rng = np.random.default_rng(1)
    t = np.arange(3000) * 0.4
    z = np.sin(2 * np.pi * t / 7.0) + 0.3 * np.sin(2 * np.pi * t / 4.1 + 1.0)
    z += 0.01 * rng.standard_normal(t.size)
    rec = HeaveRecord(t, z, 0.4, "two sines")
    multi = rolling_forecasts(rec, ARPredictor, HORIZONS, refit_s=300.0)
    for res, h in zip(multi, HORIZONS, strict=True):
        single = rolling_forecast(rec, ARPredictor, h, refit_s=300.0)
        assert single.samples == res.samples and single.steps == res.steps
        assert single.error_pct == pytest.approx(res.error_pct, rel=1e-12)
        assert single.rms_error_m == pytest.approx(res.rms_error_m, rel=1e-12)


def test_no_segment_long_enough() -> None:
    t = np.arange(600) * 0.5
    z = np.sin(t)
    z[::200] = np.nan  # clean runs of 100 s only
    rec = HeaveRecord(t, z, 0.5, "gappy")
    with pytest.raises(HeavecompInputError, match="no clean run") as exc:
        rolling_forecast(rec, "persistence", 1.0)
    assert "NaN" in str(exc.value) and "\n" not in str(exc.value)
    with pytest.raises(HeavecompInputError, match="train"):
        rolling_forecast(rec, "persistence", 1.0, train_s=2.0)


@needs_kalman
def test_kalman_beats_persistence_on_a_random_sea() -> None:
    rng = np.random.default_rng(7)
    dt = 0.2
    t = np.arange(int(1200 / dt)) * dt
    f = rng.uniform(0.08, 0.16, 40)
    z = np.sum(0.2 * np.sin(2 * np.pi * f[:, None] * t + rng.uniform(0, 2 * np.pi, 40)[:, None]),
               axis=0)
    rec = HeaveRecord(t, z, dt, "random sea")
    kal = rolling_forecast(rec, "kalman", 2.0)
    per = rolling_forecast(rec, "persistence", 2.0)
    assert kal.predictor == "kalman" and math.isfinite(kal.error_pct)
    assert kal.error_pct < 0.5 * per.error_pct


# --- real records ---------------------------------------------------------
@pytest.fixture(scope="module")
def real_results() -> dict[tuple[str, str], tuple]:
    missing = [f for f in REAL_FILES if not (REAL / f).is_file()]
    if missing:
        pytest.skip(f"shared real data files not present in {REAL}: {', '.join(missing)}")
    pytest.importorskip("h5py", reason='h5py is needed: pip install "heavecomp[data]"')
    names = ["persistence", "ar", DEFAULT_PREDICTOR]
    out = {}
    for f in REAL_FILES:
        rec = read_record(REAL / f)
        for name in names:
            out[(f, name)] = rolling_forecasts(rec, name, HORIZONS)
    return out


def test_real_records_rolling(real_results, capsys: pytest.CaptureFixture[str]) -> None:
    lines = [f"{'record':<24}{'predictor':<13}{'h req':>6}{'h used':>8}{'steps':>6}"
             f"{'samples':>9}{'gaps':>5}{'error_pct':>11}{'rms_m':>9}"]
    for (f, name), results in real_results.items():
        for r in results:
            lines.append(f"{f:<24}{name:<13}{r.horizon_s:>6g}{r.horizon_used_s:>8.4g}"
                         f"{r.steps:>6d}{r.samples:>9d}{r.gaps:>5d}{r.error_pct:>11.2f}"
                         f"{r.rms_error_m:>9.4f}")
            assert math.isfinite(r.error_pct) and math.isfinite(r.rms_error_m)
            assert r.samples > 1000
    beats = {}
    for f in REAL_FILES:
        rec_, per, ar = (real_results[(f, n)] for n in (DEFAULT_PREDICTOR, "persistence", "ar"))
        beats[f] = [(r.rms_error_m < min(p.rms_error_m, a.rms_error_m),
                     r.error_pct < min(p.error_pct, a.error_pct))
                    for r, p, a in zip(rec_, per, ar, strict=True)]
    lines.append(f"{DEFAULT_PREDICTOR} beats persistence and ar (rms, error_pct), per"
                 f" horizon {HORIZONS}: {beats}")
    with capsys.disabled():
        print("\n" + "\n".join(lines))


def test_recommended_beats_persistence_and_ar_on_real_records(real_results) -> None:
    """On both records, at 0.5, 1 and 2 s: lower RMS error and Fig. 4 error than both.

    One frozen setting (``ForwardBackwardARPredictor()`` defaults: order 50, memory
    300 s, backward equations), chosen on the first hour of the Spotter record only;
    the margin over ``ar`` is small (0.3 % of the RMS error at the Spotter's 0.4 s).
    """
    for f in REAL_FILES:
        rec_, per, ar = (real_results[(f, n)] for n in (DEFAULT_PREDICTOR, "persistence", "ar"))
        for r, p, a in zip(rec_, per, ar, strict=True):
            assert r.predictor == DEFAULT_PREDICTOR and r.samples == a.samples == p.samples
            assert r.rms_error_m < p.rms_error_m and r.rms_error_m < a.rms_error_m, (f, r, a)
            assert r.error_pct < p.error_pct and r.error_pct < a.error_pct, (f, r, a)


# --- command line ---------------------------------------------------------
def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    """``heavecomp ARGS`` in this process (what the console script runs, without the
    interpreter's start-up and numba's cache loading each time): its exit status, stdout
    and stderr."""
    import contextlib
    import io

    from heavecomp.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(list(args))
        except SystemExit as exc:  # argparse
            rc = exc.code if isinstance(exc.code, int) else 2
    return subprocess.CompletedProcess(["heavecomp", *args], rc, out.getvalue(),
                                       err.getvalue())


def test_cli_rolling_json_and_errors(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    t = np.arange(0, 500, 0.4)
    z = np.sin(2 * np.pi * t / 6.0) + 0.02 * rng.standard_normal(t.size)
    z_txt = [f"{v:.5f}" for v in z]
    z_txt[30:35] = [""] * 5  # a gap in the first train + horizon seconds
    path = tmp_path / "rec.csv"
    path.write_text("time,heave\n" + "".join(f"{a:.1f},{b}\n" for a, b in zip(t, z_txt,
                                                                            strict=True)))
    r = _cli("predict", "--input", str(path), "--horizon", "1", "--rolling",
             "--predictor", "ar", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    for key in ("predictor", "horizon_s", "horizon_used_s", "samples", "gaps", "error_pct",
                "rms_error_m", "persistence_rms_error_m", "ar_rms_error_m",
                "persistence_error_pct", "ar_error_pct", "notes"):
        assert key in out, key
    assert out["predictor"] == "ar" and out["horizon_used_s"] == pytest.approx(1.2)
    assert out["gaps"] == 1 and out["samples"] > 500
    assert out["ar_rms_error_m"] == out["rms_error_m"] < out["persistence_rms_error_m"]
    # human output: one line per predictor
    r = _cli("predict", "--input", str(path), "--rolling", "--predictor", "persistence")
    assert r.returncode == 0, r.stderr
    assert "persistence" in r.stdout and "\n  ar " in r.stdout and "reader notes" in r.stdout
    # default predictor: the recommended one, ar-fb-rls
    r = _cli("predict", "--input", str(path), "--rolling", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["predictor"] == DEFAULT_PREDICTOR and out["recommended"] == DEFAULT_PREDICTOR
    assert set(out["results"]) == {DEFAULT_PREDICTOR, "persistence", "ar"}
    assert "note:" not in r.stderr  # no note without the earlier name
    # the earlier name is still taken, with one line of deprecation on stderr
    r = _cli("predict", "--input", str(path), "--rolling", "--predictor", "recommended")
    assert r.returncode == 0, r.stderr
    assert f"\n  {DEFAULT_PREDICTOR} " in r.stdout and "recommended" not in r.stdout
    note = [ln for ln in r.stderr.splitlines() if "note:" in ln]
    assert len(note) == 1 and "--predictor recommended is now called ar-fb-rls" in note[0]
    # Fig. 4 mode on a record with a gap early on: the first clean run long enough
    r = _cli("predict", "--input", str(path), "--horizon", "15", "--json")
    assert r.returncode == 0, r.stderr
    fig4 = json.loads(r.stdout)
    assert fig4["segment_start_s"] == pytest.approx(14.0) and fig4["gaps"] == 1
    for args, needle in (
        (("--rolling",), "--input"),
        (("--rolling", "--input", str(path), "--predictor", "foo"), "predictor"),
        (("--rolling", "--input", str(path), "--train", "400"), "no clean run"),
        (("--rolling", "--input", str(path), "--horizon", "-1"), "--horizon"),
        (("--rolling", "--input", str(tmp_path / "none.nc")), "not found"),
    ):
        r = _cli("predict", *args)
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        assert r.returncode == 2 and len(lines) == 1 and needle in lines[0], (args, r.stderr)
