"""Tests of heavecomp.delay: the dead time split into whole samples and a fraction."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from heavecomp._validation import HeavecompInputError
from heavecomp.delay import DeadTime, DelayLine
from heavecomp.hydraulics import GRAVITY, HydraulicWinch, state_space
from heavecomp.plant import DiscreteDrive


@pytest.mark.parametrize(
    ("delay", "dt", "whole", "fraction"),
    [
        (0.5, 0.01, 50, 0.0),
        (0.503, 0.01, 50, 0.3),
        (0.0, 0.01, 0, 0.0),
        (0.505, 0.01, 50, 0.5),
        (0.03, 0.01, 3, 0.0),  # 0.03/0.01 = 2.9999999999999996 in floating point
        (0.0049, 0.01, 0, 0.49),
    ],
)
def test_dead_time_whole_and_fraction(delay: float, dt: float, whole: int, fraction: float) -> None:
    d = DeadTime(delay, dt)
    assert d.whole == whole
    # the fraction is delay/dt - whole in floating point: 1e-9 covers the rounding
    assert d.fraction == pytest.approx(fraction, abs=1e-9)
    assert 0.0 <= d.fraction < 1.0
    assert (d.whole + d.fraction) * dt == pytest.approx(delay, abs=1e-12)


@pytest.mark.parametrize(
    ("delay", "dt", "field"),
    [(-0.1, 0.01, "delay"), (61.0, 0.01, "delay"), (math.nan, 0.01, "delay"),
     (0.5, 0.0, "dt"), (0.5, -0.01, "dt")],
)  # fmt: skip
def test_dead_time_validation(delay: float, dt: float, field: str) -> None:
    with pytest.raises(HeavecompInputError, match=field):
        DeadTime(delay, dt)


@pytest.mark.parametrize("delay", [0.0, 0.01, 0.03, 0.035, 0.5, 0.503])
def test_delay_line_returns_values_delayed_by_m_and_m_plus_1(delay: float) -> None:
    dt = 0.01
    dead = DeadTime(delay, dt)
    m = dead.whole
    initial = -7.0
    line = DelayLine(dead, initial=initial)
    u = np.random.default_rng(3).normal(size=120)

    def past(j: int) -> float:
        return initial if j < 0 else float(u[j])

    for k in range(len(u)):
        first, second = line.push(u[k])
        assert first == past(k - m - 1)
        assert second == past(k - m)


def test_delay_line_reset() -> None:
    line = DelayLine(DeadTime(0.02, 0.01), initial=1.0)
    for v in (5.0, 6.0, 7.0):
        line.push(v)
    line.reset(2.0)
    assert line.push(9.0) == (2.0, 2.0)
    assert line.push(9.5) == (2.0, 2.0)
    assert line.push(9.7) == (2.0, 9.0)


def _piecewise_solve(fun_of_u, x0, t_samples, breakpoints, u_of_t, rtol, atol):
    """Integrate dx/dt = fun_of_u(x, u) with a piecewise-constant u, one ivp per piece."""
    knots = np.unique(np.concatenate([t_samples, breakpoints]))
    knots = knots[(knots >= t_samples[0]) & (knots <= t_samples[-1])]
    out = {0: np.array(x0, dtype=float)}
    x = np.array(x0, dtype=float)
    sample_index = {round(t / (t_samples[1] - t_samples[0])): i for i, t in enumerate(t_samples)}
    for t0, t1 in zip(knots[:-1], knots[1:], strict=True):
        if t1 - t0 < 1e-15:
            continue
        u = u_of_t(0.5 * (t0 + t1))  # constant over the piece
        sol = solve_ivp(lambda _t, z, u=u: fun_of_u(z, u), (t0, t1), x, method="DOP853",
                        rtol=rtol, atol=atol)  # fmt: skip
        assert sol.success
        x = sol.y[:, -1]
        key = round(t1 / (t_samples[1] - t_samples[0]))
        if key in sample_index and abs(t_samples[sample_index[key]] - t1) < 1e-12:
            out[sample_index[key]] = x.copy()
    return np.array([out[i] for i in range(len(t_samples))])


@pytest.mark.parametrize("delay", [0.503, 0.037, 0.5])
def test_fractional_delay_step_equals_continuous_integration_first_order(delay: float) -> None:
    """The valve x_v is a first-order system T_v dx_v/dt = u(t - tau) - x_v.

    The drive's split zero-order-hold step must reproduce the continuous response to
    the delayed zero-order-held command at every sample, for a delay that is not a
    whole number of samples. solve_ivp at rtol 1e-12 on each constant piece is the
    truth; 1e-10 relative leaves two orders for its error.
    """
    dt, n = 0.01, 150
    w = HydraulicWinch()
    dead = DeadTime(delay, dt)
    drive = DiscreteDrive.build(w, dead)
    u = np.random.default_rng(5).uniform(-1.0, 1.0, size=n)
    u0 = 0.25  # command before t = 0
    line = DelayLine(dead, initial=u0)
    x = np.zeros(4)
    x[0] = u0  # valve settled at the old command
    xs = [x.copy()]
    for k in range(n - 1):
        first, second = line.push(u[k])
        x = drive.step(x, first, second, GRAVITY)
        xs.append(x)
    xv_discrete = np.array(xs)[:, 0]

    tv = w.valve_time_constant
    t = np.arange(n) * dt

    def u_act(tt: float) -> float:
        j = math.floor((tt - delay) / dt + 1e-12)
        return u0 if j < 0 else float(u[j])

    truth = _piecewise_solve(
        lambda z, uu: (uu - z) / tv, [u0], t, np.arange(n) * dt + delay, u_act,
        rtol=1e-12, atol=1e-15,
    )[:, 0]  # fmt: skip
    np.testing.assert_allclose(xv_discrete, truth, rtol=1e-10, atol=1e-12)
    # the delay is exercised: the undelayed zero-order-hold response is far off
    e = math.exp(-dt / tv)
    undelayed = [u0]
    for k in range(n - 1):
        undelayed.append(e * undelayed[-1] + (1.0 - e) * u[k])
    assert np.max(np.abs(np.array(undelayed) - truth)) > 0.1


def test_fractional_delay_step_equals_continuous_integration_full_drive() -> None:
    """Same check on all four states (valve, pressure, angle, speed), tau = 0.503 s."""
    dt, n, delay = 0.01, 120, 0.503
    w = HydraulicWinch()
    dead = DeadTime(delay, dt)
    drive = DiscreteDrive.build(w, dead)
    a, b = state_space(w)
    rng = np.random.default_rng(8)
    u = w.hold_spool + rng.uniform(-0.3, 0.3, size=n)
    line = DelayLine(dead, initial=w.hold_spool)
    x = drive.x_hold.copy()
    xs = [x.copy()]
    for k in range(n - 1):
        first, second = line.push(u[k])
        x = drive.step(x, first, second, GRAVITY)
        xs.append(x)
    xd = np.array(xs)

    def u_act(tt: float) -> float:
        j = math.floor((tt - delay) / dt + 1e-12)
        return w.hold_spool if j < 0 else float(u[j])

    t = np.arange(n) * dt
    scale = np.array([1.0, 1e7, 1.0, 10.0])  # typical magnitudes of x_v, p_L, theta, omega
    truth = _piecewise_solve(
        lambda z, uu: a @ z + b @ np.array([uu, GRAVITY]), drive.x_hold, t,
        np.arange(n) * dt + delay, u_act, rtol=1e-12, atol=1e-14 * scale,
    )  # fmt: skip
    # per-state tolerance relative to the state's scale: the integrator error is ~1e-12
    np.testing.assert_allclose(xd / scale, truth / scale, rtol=0, atol=1e-9)
    assert np.max(np.abs(xd[:, 2])) > 1e-3  # the drive actually moved
