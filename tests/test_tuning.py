"""Tests of heavecomp.control.tuning: the section-4.2 trial-and-error procedure."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heavecomp.control.build import tuned  # lru-cached tune_pid, shared with other tests
from heavecomp.control.pid import PIDGains
from heavecomp.control.tuning import decay_ratio, step_response
from heavecomp.delay import DeadTime
from heavecomp.hydraulics import HydraulicWinch
from heavecomp.plant import DiscreteDrive

W = HydraulicWinch()
DELAY, DT = 0.5, 0.01
DRIVE = DiscreteDrive.build(W, DeadTime(DELAY, DT))
LOOPS = [(speed, wd) for speed in (False, True) for wd in (True, False)]
IDS = ["displacement-pid", "displacement-smith", "speed-pid", "speed-smith"]


def _report(speed: bool, with_delay: bool):
    # tuned(..., smith) == tune_pid(drive, speed, with_delay=not smith)
    return tuned(W, DELAY, DT, speed, not with_delay)


def _horizon(with_delay: bool) -> float:
    """The step-response length tune_pid uses in step 1: 40 x the slowest time scale."""
    tau = DELAY if with_delay else 0.0
    return 40.0 * max(tau, 2.0 * math.pi / W.natural_frequency, 20 * DT)


# --------------------------------------------------------------------------- decay_ratio


def test_decay_ratio_of_a_damped_cosine() -> None:
    # y = 1 - e^{-a t} cos(w t): the overshoots above 1 are at t = (2j+1) pi/w and
    # decay by e^{-2 pi a / w} per period
    a, w, dt = 0.4, 3.0, 1e-3
    t = np.arange(0.0, 30.0, dt)
    y = 1.0 - np.exp(-a * t) * np.cos(w * t)
    expected = math.exp(2.0 * math.pi * a / w)
    # sampled peaks are within dt of the true ones: relative error ~ (w dt)^2 ~ 1e-5
    assert decay_ratio(y, 1.0) == pytest.approx(expected, rel=1e-4)
    assert decay_ratio(y) == pytest.approx(expected, rel=1e-3)  # final from the tail


def test_decay_ratio_edge_cases() -> None:
    t = np.arange(0.0, 10.0, 0.01)
    assert decay_ratio(1.0 - np.exp(-t), 1.0) == math.inf  # no overshoot
    y = np.exp(0.1 * t) * np.sin(3 * t)
    y[-1] = np.inf
    assert decay_ratio(y) == 0.0  # diverged


# --------------------------------------------------------------------------- tune_pid


@pytest.mark.parametrize(("speed", "with_delay"), LOOPS, ids=IDS)
def test_tuned_gains_finite_positive(speed: bool, with_delay: bool) -> None:
    r = _report(speed, with_delay)
    g = r.gains
    assert math.isfinite(g.kp) and g.kp > 0
    assert g.ti > 0 and (math.isfinite(g.ti) or g.ti == math.inf)
    assert math.isfinite(g.td) and g.td >= 0
    assert math.isfinite(r.kp_proportional_only) and r.kp_proportional_only > 0
    assert g.kp == pytest.approx(0.85 * r.kp_proportional_only, rel=1e-12)  # step 2's -15 %


@pytest.mark.parametrize(("speed", "with_delay"), LOOPS, ids=IDS)
def test_step1_gain_gives_ten_to_one_decay(speed: bool, with_delay: bool) -> None:
    r = _report(speed, with_delay)
    kp = r.kp_proportional_only
    y_lo = step_response(DRIVE, PIDGains(kp=kp), speed, with_delay, _horizon(with_delay))
    y_hi = step_response(DRIVE, PIDGains(kp=kp * 1.002), speed, with_delay, _horizon(with_delay))
    # the bisection stops at hi/lo < 1.001 with decay(lo) >= 10 > decay(hi): K_P is the
    # largest gain with a 10:1 (or better) decay, to 0.2 %
    assert decay_ratio(y_lo, smooth=r.smoothing) >= 10.0
    assert decay_ratio(y_hi, smooth=r.smoothing) < 10.0
    # where the ratio is finite on both sides it is continuous: 10:1 within 2 %
    d = decay_ratio(y_lo, smooth=r.smoothing)
    if math.isfinite(d):
        assert d == pytest.approx(10.0, rel=0.02)


@pytest.mark.parametrize(("speed", "with_delay"), LOOPS, ids=IDS)
def test_final_loop_is_stable(speed: bool, with_delay: bool) -> None:
    r = _report(speed, with_delay)
    y = step_response(DRIVE, r.gains, speed, with_delay, 5.0 * _horizon(with_delay))
    assert np.all(np.isfinite(y))
    tail = y[-len(y) // 20 :]
    assert np.max(np.abs(tail - 1.0)) < 0.02  # converged to the unit reference within 2 %
    # and the step-2 criteria the procedure promises
    assert r.overshoot <= 0.30 + 1e-12
    assert r.decay_ratio >= 4.0


def test_delay_forces_a_much_lower_gain_in_displacement_mode() -> None:
    with_delay = _report(False, True).gains.kp
    smith = _report(False, False).gains.kp
    assert with_delay < smith / 5.0  # ~1.15 vs ~11: the dead time costs an order of magnitude


@pytest.mark.parametrize(("speed", "with_delay"), LOOPS, ids=IDS)
def test_log_mentions_each_step(speed: bool, with_delay: bool) -> None:
    log = _report(speed, with_delay).log
    text = "\n".join(log)
    for step in ("step 1", "step 2", "step 3"):
        assert step in text
    assert log[0].startswith("step 1")
    assert "K_P" in text and "T_I" in text and "T_D" in text


@pytest.mark.parametrize("speed", [False, True], ids=["displacement", "speed"])
def test_smith_gains_destabilise_the_loop_with_delay(speed: bool) -> None:
    """The paper's point: gains that suit the delay-free loop (inside a Smith predictor)
    make the plain PID loop around the dead time unstable."""
    g = _report(speed, False).gains
    y = step_response(DRIVE, g, speed, True, 60.0)
    diverged = not np.all(np.isfinite(y))
    if not diverged:
        first, last = np.max(np.abs(y[: len(y) // 4] - 1)), np.max(np.abs(y[-len(y) // 4 :] - 1))
        diverged = last > 10.0 * first
    assert diverged or decay_ratio(y) == 0.0
    # while the same gains settle the delay-free loop they were tuned for
    y0 = step_response(DRIVE, g, speed, False, 20.0)
    assert abs(y0[-1] - 1.0) < 0.02


@pytest.mark.parametrize(
    "speed",
    [False, True],
    ids=["displacement", "speed"],
)
def test_step1_oscillation_is_the_loop_oscillation(speed: bool) -> None:
    # A P-only loop around a dead time tau oscillates at a frequency where the delay
    # alone gives at most -180 degrees: period >= 2 tau. A shorter "period" is not a
    # loop oscillation.
    r = _report(speed, True)
    assert r.oscillation_period >= 2.0 * DELAY


@pytest.mark.parametrize(("speed", "with_delay"), LOOPS, ids=IDS)
def test_compiled_step_response_equals_the_readable_loop(speed: bool, with_delay: bool) -> None:
    # same arithmetic in a different order of summation: agreement to rounding, scaled by
    # the response size (<= a few units); 1e-9 leaves room for the 4000-step accumulation
    g = PIDGains(kp=0.3 if speed else 1.0, ti=2.0, td=0.05)
    fast = step_response(DRIVE, g, speed, with_delay, 10.0)
    slow = step_response(DRIVE, g, speed, with_delay, 10.0, fast=False)
    finite = np.isfinite(slow)
    assert np.array_equal(finite, np.isfinite(fast))
    np.testing.assert_allclose(fast[finite], slow[finite], rtol=0, atol=1e-9)
