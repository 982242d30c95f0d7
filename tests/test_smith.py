"""Tests of heavecomp.control.smith: the Smith predictor of section 4.3.

The defining property (eq. (13)): with a perfect internal model the loop is
closed around the delay-free model, so the closed-loop output is the delay-free
loop's output delayed by tau, Y/R = G_c G e^{-tau s} / (1 + G_c G).
"""

from __future__ import annotations

import numpy as np
import pytest

from heavecomp.control.pid import PID, PIDGains
from heavecomp.control.smith import SmithPredictor
from heavecomp.delay import DeadTime, DelayLine
from heavecomp.hydraulics import GRAVITY, HydraulicWinch
from heavecomp.plant import DiscreteDrive

W = HydraulicWinch()
DT = 0.01
WIDE = 1e9  # command limits that never bind: the loops stay linear

# Gains of the order tune_pid chooses for the delay-free loops (fixed here so that this
# test does not depend on the tuning): both give a settled delay-free step response.
GAINS = {
    False: PIDGains(kp=10.0, ti=4.0, td=0.01),  # displacement [spool per m]
    True: PIDGains(kp=0.1, ti=0.011),  # speed [spool per m/s]
}
STEP = {False: 0.1, True: 0.1}  # 0.1 m, 0.1 m/s


def _smith_loop(delay: float, speed: bool, n: int):
    drive = DiscreteDrive.build(W, DeadTime(delay, DT))
    smith = SmithPredictor(drive, speed)  # perfect model: the plant itself
    pid = PID(GAINS[speed], DT, -WIDE, WIDE)
    pid.reset(W.hold_spool)
    line = DelayLine(drive.dead_time, initial=W.hold_spool)
    x = drive.x_hold.copy()
    y, u_seq, corr, pred = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    for k in range(n):
        y[k] = drive.output(x, speed)
        corr[k], pred[k] = smith.correction, smith.predicted_output
        u = pid.step(STEP[speed] - (y[k] + smith.correction))
        u_seq[k] = u
        smith.update(u)
        first, second = line.push(u)
        x = drive.step(x, first, second, GRAVITY)
    return y, u_seq, corr, pred


def _free_loop(speed: bool, n: int):
    drive = DiscreteDrive.build(W, DeadTime(0.0, DT))
    pid = PID(GAINS[speed], DT, -WIDE, WIDE)
    pid.reset(W.hold_spool)
    x = drive.x_hold.copy()
    xs, y, u_seq = np.empty((n, 4)), np.empty(n), np.empty(n)
    for k in range(n):
        xs[k] = x
        y[k] = drive.output(x, speed)
        u = pid.step(STEP[speed] - y[k])
        u_seq[k] = u
        x = drive.step(x, u, u, GRAVITY)
    return y, u_seq, xs


@pytest.mark.parametrize("speed", [False, True], ids=["displacement", "speed"])
def test_perfect_model_smith_loop_is_the_delay_free_loop_delayed(speed: bool) -> None:
    delay, n = 0.5, 1500
    m = DeadTime(delay, DT).whole
    assert m == 50
    y_s, u_s, _, _ = _smith_loop(delay, speed, n)
    y_f, u_f, _ = _free_loop(speed, n)
    # the delay-free loop settles on the step: the comparison is of a real response
    assert abs(y_f[-1] - STEP[speed]) < 1e-3 * STEP[speed]
    assert np.max(np.abs(y_f)) > 0.5 * STEP[speed]
    # exact in exact arithmetic; both sides are ~1e3 floating operations on states
    # of order 1e7 (pressure), 1e-9 absolute on outputs of order 0.1 leaves a wide margin
    np.testing.assert_allclose(y_s[m:], y_f[: n - m], rtol=0, atol=1e-9)
    np.testing.assert_allclose(y_s[:m], 0.0, rtol=0, atol=1e-9)  # nothing moves before tau
    # and the controller sees exactly the delay-free loop: the same commands, undelayed
    np.testing.assert_allclose(u_s, u_f, rtol=0, atol=1e-9)


@pytest.mark.parametrize("speed", [False, True], ids=["displacement", "speed"])
def test_non_integer_delay_exact_delayed_response(speed: bool) -> None:
    """tau = 0.505 s = 50.5 samples: the plant output at t_k is the delay-free loop's
    continuous-time output at t_k - tau, which lies between its samples.

    It is computed exactly (no interpolation): advance the delay-free state at
    t_{k-m-1} under its command u[k-m-1] for (1 - f) dt. The Smith correction is
    the exact difference between the undelayed and the delayed model outputs.
    """
    delay, n = 0.505, 1550
    dead = DeadTime(delay, DT)
    m, f = dead.whole, dead.fraction
    assert (m, f) == (50, pytest.approx(0.5, abs=1e-9))
    y_s, u_s, corr, pred = _smith_loop(delay, speed, n)
    y_f, u_f, x_f = _free_loop(speed, n)
    drive = DiscreteDrive.build(W, dead)  # phi_b/gam_b: ZOH over (1 - f) dt
    c = drive.c_vel if speed else drive.c_pos
    y_exact = np.array(
        [
            c @ (drive.phi_b @ x_f[k - m - 1] + drive.gam_b @ np.array([u_f[k - m - 1], GRAVITY]))
            for k in range(m + 1, n)
        ]
    )
    np.testing.assert_allclose(y_s[m + 1 :], y_exact, rtol=0, atol=1e-9)
    # the commands are the delay-free loop's: the split model equals the one-step model
    # up to rounding in expm(f dt) expm((1-f) dt) vs expm(dt)
    np.testing.assert_allclose(u_s, u_f, rtol=0, atol=1e-9)
    # the correction is exactly G u - G e^{-tau s} u: with a perfect model the delayed
    # copy is the plant, so y + correction = the undelayed model output = y_free
    np.testing.assert_allclose(corr, pred - y_s, rtol=0, atol=1e-12)
    np.testing.assert_allclose(y_s + corr, y_f, rtol=0, atol=1e-9)
    # linear interpolation of the delay-free samples at t - tau (half-way between two
    # samples) is off by about dt^2/8 |y''| <= max|second difference|/8: allow twice that.
    # (Early in the step |y''| is large, ~0.4 % of the step here; later it is ~0.)
    t = np.arange(n) * DT
    y_interp = np.interp(t[m + 1 :] - delay, t, y_f)
    bound = 2.0 * np.max(np.abs(np.diff(y_f, 2))) / 8.0
    assert np.max(np.abs(y_s[m + 1 :] - y_interp)) < bound
    assert np.max(np.abs(y_s[-200:] - y_interp[-200:])) < 1e-3 * STEP[speed]
    # and the loop is stable: it settles on the step
    assert abs(y_s[-1] - STEP[speed]) < 1e-3 * STEP[speed]


def test_correction_is_zero_at_rest_and_reset() -> None:
    drive = DiscreteDrive.build(W, DeadTime(0.5, DT))
    smith = SmithPredictor(drive, speed=False)
    assert smith.correction == 0.0
    for _ in range(10):
        smith.update(W.hold_spool)  # holding command: the model stays at rest
    assert abs(smith.correction) < 1e-12
    for _ in range(20):
        smith.update(W.hold_spool + 0.2)
    assert smith.correction > 0.0  # undelayed copy moves first (pays out: y > 0)
    smith.reset()
    assert smith.correction == 0.0
    np.testing.assert_array_equal(smith.x_fast, drive.x_hold)


def test_correction_vanishes_once_the_model_settles_to_a_constant_speed() -> None:
    # speed mode: after a constant command both copies reach the same speed
    drive = DiscreteDrive.build(W, DeadTime(0.5, DT))
    smith = SmithPredictor(drive, speed=True)
    for _ in range(300):
        smith.update(W.hold_spool + 0.1)
    assert abs(smith.correction) < 1e-9
    # displacement mode: the correction is the travel during the dead time, v * tau
    smith_y = SmithPredictor(drive, speed=False)
    for _ in range(300):
        smith_y.update(W.hold_spool + 0.1)
    v = drive.output(smith_y.x_fast, True)
    assert smith_y.correction == pytest.approx(v * 0.5, rel=1e-6)
