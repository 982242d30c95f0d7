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
                   operator_limited_fraction=1.0, operator_speed=0.2, mru_heave_error=0.03)
    d = m.as_dict()
    assert d["accuracy"] == 0.9 and d["max_pressure"] == 2e7 and len(d) == 20
    assert d["mru_heave_error"] == 0.03
    assert d["faults"] == 1 and d["operator_speed"] == 0.2
    r = m.report()  # engineering units: %, m/min, bar
    assert r["accuracy_pct"] == pytest.approx(90.0) and r["max_speed_m_per_min"] == 30.0
    assert r["max_pressure_bar"] == 200.0 and r["information_limit_pct"] == pytest.approx(95.0)
    assert r["operator_speed_m_per_min"] == pytest.approx(12.0) and r["faults"] == 1
    assert r["fault_fraction"] == 0.004 and r["operator_limited_fraction"] == 1.0


def test_running_mean_extreme_by_hand() -> None:
    from heavecomp.metrics import running_mean_extreme

    x = np.array([0.0, 3.0, -1.0, 4.0, 0.0])
    # windows of 2: 1.5, 1.0, 1.5, 2.0 -> 2.0; of 5: 6/5; longer than x: 0
    assert running_mean_extreme(x, 2) == pytest.approx(2.0, rel=1e-15)
    assert running_mean_extreme(x, 5) == pytest.approx(1.2, rel=1e-15)
    assert running_mean_extreme(x, 6) == 0.0
    assert running_mean_extreme(-x, 1) == pytest.approx(4.0, rel=1e-15)
