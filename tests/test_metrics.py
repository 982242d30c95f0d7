"""Tests of heavecomp.metrics: eq. (29)-(30) and the RMS efficiency."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from heavecomp._validation import HeavecompInputError
from heavecomp.metrics import RunMetrics, compensation_accuracy, rms_efficiency

REF = np.sin(0.7 * np.arange(500) * 0.1) + 0.3 * np.cos(1.3 * np.arange(500) * 0.1)


def test_accuracy_perfect_zero_and_double() -> None:
    assert compensation_accuracy(REF, REF) == 1.0
    assert compensation_accuracy(np.zeros_like(REF), REF) == 0.0
    # |2r - r| = |r|: as bad as no compensation (rounding only)
    assert compensation_accuracy(2.0 * REF, REF) == pytest.approx(0.0, abs=1e-14)
    # the opposite motion doubles the error
    assert compensation_accuracy(-REF, REF) == pytest.approx(-1.0, abs=1e-14)


def test_accuracy_known_example_0_9161() -> None:
    # sum |ref| = 1 + 1 + 2 + 2 = 6; sum |out - ref| = 0.5034 -> 1 - 0.5034/6 = 0.9161
    ref = np.array([1.0, -1.0, 2.0, -2.0])
    out = ref + np.array([0.3, -0.2034, 0.0, 0.0])
    assert compensation_accuracy(out, ref) == pytest.approx(0.9161, abs=1e-12)


def test_accuracy_is_the_formula() -> None:
    rng = np.random.default_rng(21)
    out = REF + 0.1 * rng.standard_normal(REF.size)
    expected = 1.0 - np.sum(np.abs(out - REF)) / np.sum(np.abs(REF))
    assert compensation_accuracy(out, REF) == pytest.approx(expected, rel=1e-14)
    assert compensation_accuracy(list(out), list(REF)) == pytest.approx(expected, rel=1e-14)


def test_rms_efficiency_closed_forms() -> None:
    assert rms_efficiency(REF, REF) == 1.0
    assert rms_efficiency(np.zeros_like(REF), REF) == 0.0
    # out = (1 + a) ref: RMS(a ref)/RMS(ref) = |a|
    for a in (-0.3, 0.05, 0.5):
        assert rms_efficiency((1.0 + a) * REF, REF) == pytest.approx(1.0 - abs(a), rel=1e-13)
    # a pure sine over whole periods: RMS = amplitude / sqrt(2); error of constant 0.1:
    t = np.linspace(0.0, 2.0 * np.pi, 1000, endpoint=False)
    ref = np.sin(t)
    assert rms_efficiency(ref + 0.1, ref) == pytest.approx(1.0 - 0.1 * math.sqrt(2.0), rel=1e-12)


@pytest.mark.parametrize("fn", [compensation_accuracy, rms_efficiency])
def test_shape_mismatch_and_zero_reference_raise(fn) -> None:
    with pytest.raises(HeavecompInputError, match="same"):
        fn(np.zeros(3), np.ones(4))
    with pytest.raises(HeavecompInputError, match="1-D"):
        fn(np.zeros((2, 2)), np.ones((2, 2)))
    with pytest.raises(HeavecompInputError):
        fn(np.zeros(0), np.zeros(0))
    with pytest.raises(HeavecompInputError, match="zero"):
        fn(np.ones(5), np.zeros(5))


_finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)


@settings(max_examples=80, deadline=None)
@given(
    data=arrays(np.float64, st.integers(1, 50).map(lambda n: (2, n)), elements=_finite),
    c=st.floats(1e-3, 1e3),
)
def test_scale_invariance(data: np.ndarray, c: float) -> None:
    out, ref = data
    assume(np.sum(np.abs(ref)) > 1e-6 and np.sqrt(np.mean(ref**2)) > 1e-6)
    for fn in (compensation_accuracy, rms_efficiency):
        a = fn(out, ref)
        b = fn(c * out, c * ref)
        # both are ratios of sums homogeneous of degree 1: scaling changes only rounding;
        # the 1 - ratio form turns relative rounding of the ratio into absolute error
        assert b == pytest.approx(a, rel=1e-9, abs=1e-9 * max(1.0, abs(1.0 - a)))


def test_run_metrics_as_dict_and_report_units() -> None:
    m = RunMetrics(accuracy=0.9, rms_efficiency=0.91, peak_residual=0.1,
                   residual_significant=0.08, residual_drift=0.01, max_stroke=1.0,
                   max_speed=0.5, max_pressure=2e7, relief_fraction=0.01,
                   end_stop_fraction=0.0, spool_saturation_fraction=0.0,
                   speed_limit_fraction=0.02, stroke_guard_fraction=0.0, limit_fraction=0.03,
                   information_limit=0.95, fault_fraction=0.004, faults=1,
                   operator_limited_fraction=1.0, operator_speed=0.2, mru_heave_error=0.03,
                   residual_max_height=0.18, tip_significant=2.1, tip_max_height=3.9)
    d = m.as_dict()
    assert d["accuracy"] == 0.9 and d["max_pressure"] == 2e7 and len(d) == 23
    assert d["mru_heave_error"] == 0.03
    assert d["faults"] == 1 and d["operator_speed"] == 0.2
    r = m.report()  # engineering units: %, m/min, bar
    assert r["accuracy_pct"] == pytest.approx(90.0) and r["max_speed_m_per_min"] == 30.0
    assert r["max_pressure_bar"] == 200.0 and r["information_limit_pct"] == pytest.approx(95.0)
    assert r["operator_speed_m_per_min"] == pytest.approx(12.0) and r["faults"] == 1
    assert r["fault_fraction"] == 0.004 and r["operator_limited_fraction"] == 1.0
    # like-for-like pairs: heights (4 std, largest crest to trough), amplitudes (2 std,
    # max |residual|); the old keys keep their meaning
    assert r["residual_significant_height_m"] == r["residual_significant_m"] == 0.08
    assert r["residual_max_height_m"] == 0.18
    assert r["residual_significant_amplitude_m"] == pytest.approx(0.04, rel=1e-15)
    assert r["residual_max_amplitude_m"] == r["peak_residual_m"] == 0.1
    assert r["tip_significant_m"] == 2.1 and r["tip_max_height_m"] == 3.9


def test_running_mean_extreme_by_hand() -> None:
    from heavecomp.metrics import running_mean_extreme

    x = np.array([0.0, 3.0, -1.0, 4.0, 0.0])
    # windows of 2: 1.5, 1.0, 1.5, 2.0 -> 2.0; of 5: 6/5; longer than x: 0
    assert running_mean_extreme(x, 2) == pytest.approx(2.0, rel=1e-15)
    assert running_mean_extreme(x, 5) == pytest.approx(1.2, rel=1e-15)
    assert running_mean_extreme(x, 6) == 0.0
    assert running_mean_extreme(-x, 1) == pytest.approx(4.0, rel=1e-15)


# --- residual heights and amplitudes ----------------------------------------------------
def _plain_max_height(x: np.ndarray) -> float:
    """Largest max - min between zero up-crossings (ends included), one sample at a time."""
    best, hi, lo = 0.0, -math.inf, math.inf
    for i, v in enumerate(x):
        if i > 0 and x[i - 1] < 0.0 <= v:
            best = max(best, hi - lo)
            hi, lo = -math.inf, math.inf
        hi, lo = max(hi, v), min(lo, v)
    return max(best, hi - lo)


def _figures(x: np.ndarray) -> dict[str, float]:
    """The run's residual figures of record ``x`` as :class:`MetricSums` forms them."""
    from heavecomp.metrics import max_crossing_height

    std = float(np.std(x))
    return {"sig_height": 4 * std, "max_height": max_crossing_height(x),
            "sig_amplitude": 2 * std, "max_amplitude": float(np.max(np.abs(x)))}


def test_sinusoid_heights_and_amplitudes_closed_form() -> None:
    # A sin(2 pi t / T) over 20 whole periods at 100 Hz; phase 0.3 rad so no sample sits
    # on a crest: the sampled crest misses A by at most A (1 - cos(pi dt / T)) = 3e-5 A
    a, period, dt = 1.7, 10.0, 0.01
    t = np.arange(0, 20 * period, dt)
    f = _figures(a * np.sin(2 * np.pi * t / period + 0.3))
    tol = a * (1 - math.cos(math.pi * dt / period)) * 2 + 1e-12
    assert f["sig_amplitude"] == pytest.approx(math.sqrt(2) * a, rel=1e-12)  # whole periods
    assert f["sig_height"] == pytest.approx(2 * math.sqrt(2) * a, rel=1e-12)
    assert f["max_amplitude"] == pytest.approx(a, abs=tol)
    assert f["max_height"] == pytest.approx(2 * a, abs=2 * tol)
    assert f["max_height"] <= 2 * a and f["max_amplitude"] <= a


def test_two_sines_by_direct_computation() -> None:
    # a1 sin(w t) + a2 sin(3 w t): std sqrt((a1^2 + a2^2) / 2); the extremes solve
    # x'(t) = 0, found here on a 1e6-point grid of one period (the record repeats it)
    a1, a2, period, dt = 1.0, 0.4, 8.0, 0.01
    t = np.arange(0, 25 * period, dt)
    x = a1 * np.sin(2 * np.pi * t / period) + a2 * np.sin(6 * np.pi * t / period + 0.5)
    fine = np.linspace(0, period, 1_000_001)
    xf = a1 * np.sin(2 * np.pi * fine / period) + a2 * np.sin(6 * np.pi * fine / period + 0.5)
    f = _figures(x)
    std = math.sqrt((a1**2 + a2**2) / 2)
    assert f["sig_height"] == pytest.approx(4 * std, rel=1e-9)
    assert f["sig_amplitude"] == pytest.approx(2 * std, rel=1e-9)
    # sampling at dt = T / 800 misses an extreme by at most |x''| (dt/2)^2 / 2 <= 2e-4
    assert f["max_amplitude"] == pytest.approx(np.max(np.abs(xf)), abs=2e-4)
    # it crosses zero upwards once a period: one wave is max - min of a period
    assert f["max_height"] == pytest.approx(np.max(xf) - np.min(xf), abs=4e-4)


def test_random_record_against_plain_numpy_and_in_pieces() -> None:
    from heavecomp.metrics import CrossingHeight

    rng = np.random.default_rng(19)
    x = np.convolve(rng.standard_normal(20_000), np.ones(25) / 5.0, mode="same") + 0.05
    whole = _plain_max_height(x)
    f = _figures(x)
    assert f["max_height"] == whole  # max and min only: no rounding to differ by
    assert f["sig_height"] == pytest.approx(4 * math.sqrt(np.mean((x - x.mean()) ** 2)),
                                            rel=1e-12)
    assert f["max_amplitude"] == float(np.abs(x).max())
    # fed in pieces (cuts on a crossing, at 0 and 1 sample, ragged): the same number
    for cuts in ([0, 1, 2, 3], [5000, 5001], list(range(0, 20_000, 377)), [19_999]):
        h = CrossingHeight()
        for piece in np.split(x, cuts):
            h.add(piece)
        assert h.value == whole, cuts
    up = int(np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))[3]) + 1  # a crossing's own sample
    h = CrossingHeight()
    h.add(x[:up])
    h.add(x[up:])
    assert h.value == whole


def test_crossing_height_without_a_crossing_is_the_range() -> None:
    from heavecomp.metrics import max_crossing_height

    assert max_crossing_height(np.array([0.5, 2.0, 1.0])) == 1.5
    assert max_crossing_height(np.array([-1.0, 0.0, -3.0])) == 3.0  # one crossing, two ends
    assert max_crossing_height(np.zeros(0)) == 0.0


def test_new_figures_of_a_run_streamed_in_pieces_equal_the_whole_run() -> None:
    # simulate_long folds pieces of 41.7 s into MetricSums: the largest heights are
    # max/min (exact), the tip's 4 std a sum (rounding, ~1e-15 relative)
    from heavecomp.scenarios import AHC_BENCH, bench_scenario
    from heavecomp.simulation import simulate
    from heavecomp.simulation.stream import simulate_long

    sc = bench_scenario(AHC_BENCH.cases[3], "displacement", 2, t_end=260.0)
    res = simulate(sc, "pid-smith-ar", keep_traces=True)
    a, b = res.metrics, simulate_long(sc, "pid-smith-ar", chunk_s=41.7).metrics
    for key in ("residual_max_height", "tip_significant", "tip_max_height",
                "residual_significant", "peak_residual"):
        assert getattr(b, key) == pytest.approx(getattr(a, key), rel=1e-10), key
    # and the whole run's figures are those of its saved series, computed plainly
    k0 = int(round(sc.t_metric / sc.system.dt))
    z = res.motion.z[k0:]
    r = z - res.traces.y[k0:]
    assert a.tip_significant == pytest.approx(4 * np.std(z), rel=1e-10)
    assert a.tip_max_height == _plain_max_height(z)
    assert a.residual_max_height == pytest.approx(_plain_max_height(r), rel=1e-12)
    assert a.residual_max_amplitude == pytest.approx(np.max(np.abs(r)), rel=1e-12)
    assert 0 < a.residual_max_height < a.tip_max_height
