"""Tests of heavecomp.control.pid: the digital PID of eq. (9)-(10)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from heavecomp._validation import HeavecompInputError
from heavecomp.control.pid import PID, PIDGains

WIDE = 1e12  # limits that never bind


def _errors(n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=n)


def test_proportional_only() -> None:
    pid = PID(PIDGains(kp=2.5), dt=0.01, u_min=-WIDE, u_max=WIDE)
    for e in _errors(50, 1):
        assert pid.step(e) == pytest.approx(2.5 * e, rel=1e-15, abs=1e-300)


def test_feedforward_adds() -> None:
    pid = PID(PIDGains(kp=2.0), dt=0.01, u_min=-WIDE, u_max=WIDE)
    assert pid.step(0.5, u_ff=0.25) == pytest.approx(1.25)


def test_integral_is_rectangular_sum_eq10() -> None:
    kp, ti, dt = 2.0, 0.5, 0.01
    pid = PID(PIDGains(kp=kp, ti=ti), dt=dt, u_min=-WIDE, u_max=WIDE)
    e = _errors(200, 2)
    for k in range(len(e)):
        u = pid.step(e[k])
        # eq. (9)-(10): K_P [e_k + 1/T_I * T_s sum_{i<=k} e_i]; the running sum is
        # accumulated in a different order, so 1e-12 relative (plus a floor at the sum's scale)
        expected = kp * (e[k] + dt / ti * np.sum(e[: k + 1]))
        assert u == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_derivative_without_filter_is_the_backward_difference() -> None:
    kp, td, dt = 1.5, 0.2, 0.01
    # N = 1e15: filter time T_f = T_D/N = 2e-16 s; each filtered value deviates from
    # eq. (10)'s difference by ~ T_f/dt * |previous value| = 2e-14 * O(50): < 1e-10
    pid = PID(PIDGains(kp=kp, td=td, n_filter=1e15), dt=dt, u_min=-WIDE, u_max=WIDE)
    e = _errors(100, 3)
    assert pid.step(e[0]) == pytest.approx(kp * e[0])  # no previous error: derivative 0
    for k in range(1, len(e)):
        u = pid.step(e[k])
        d_term = (e[k] - e[k - 1]) / dt * kp * td
        assert u - kp * e[k] == pytest.approx(d_term, rel=1e-9, abs=1e-10)


def test_filtered_derivative_step_response() -> None:
    # D(s) = T_D s/(1 + T_D s/N) by backward Euler on an error step from 0 to 1:
    # d_1 = T_D/(T_f + dt), d_{k+1} = T_f/(T_f + dt) d_k, T_f = T_D / N
    kp, td, nf, dt = 1.0, 0.1, 5.0, 0.01
    tf = td / nf
    pid = PID(PIDGains(kp=kp, td=td, n_filter=nf), dt=dt, u_min=-WIDE, u_max=WIDE)
    pid.step(0.0)
    d = td / (tf + dt)
    for _ in range(20):
        assert pid.step(1.0) - 1.0 == pytest.approx(d, rel=1e-12)
        d *= tf / (tf + dt)


class _NoAntiWindup:
    """Same positional PI as PID but the integral always grows (no clamping)."""

    def __init__(self, kp: float, ti: float, dt: float, lo: float, hi: float) -> None:
        self.kp, self.ti, self.dt, self.lo, self.hi = kp, ti, dt, lo, hi
        self.integral = 0.0

    def step(self, e: float) -> float:
        self.integral += self.kp * self.dt / self.ti * e
        return min(max(self.kp * e + self.integral, self.lo), self.hi)


def test_anti_windup_leaves_limit_when_error_changes_sign() -> None:
    kp, ti, dt = 1.0, 0.5, 0.01
    pid = PID(PIDGains(kp=kp, ti=ti), dt=dt, u_min=-1.0, u_max=1.0)
    naive = _NoAntiWindup(kp, ti, dt, -1.0, 1.0)
    # 3 s of a large positive error: both saturate at +1
    for _ in range(300):
        assert pid.step(5.0) == 1.0
        assert naive.step(5.0) == 1.0
    # the error changes sign (-0.5): clamping leaves the limit at once ...
    assert pid.step(-0.5) < 1.0
    # ... the wound-up integral (3 s * 5 / 0.5 s = 30) keeps the naive one at +1 for
    # (30 - 1 + 0.5) / (0.5 * dt / ti) ~ 2950 steps
    stuck = 1
    while naive.step(-0.5) >= 1.0:
        stuck += 1
        assert stuck < 10_000
    assert stuck > 2000
    # and it then goes to the opposite limit as any PI does; the clamp freezes the
    # integral on the step that would cross the limit, so the output may stop one
    # integral increment (K_P dt/T_I |e| = 0.01) inside it
    for _ in range(5000):
        u = pid.step(-0.5)
    assert -1.0 <= u <= -1.0 + kp * dt / ti * 0.5 + 1e-12


def test_anti_windup_keeps_integrating_away_from_the_limit() -> None:
    # at the upper limit with a negative error the integral must still move (unwind)
    pid = PID(PIDGains(kp=1.0, ti=0.1), dt=0.01, u_min=-1.0, u_max=1.0)
    pid.reset(0.9)
    i0 = pid.integral
    assert pid.step(2.0) == 1.0  # saturated high, e > 0: frozen
    assert pid.integral == i0
    pid.step(-0.05)
    assert pid.integral == pytest.approx(i0 - 1.0 * 0.01 / 0.1 * 0.05)


@pytest.mark.parametrize("u0", [-0.3, 0.0, 0.42])
def test_reset_gives_u0_at_zero_error(u0: float) -> None:
    pid = PID(PIDGains(kp=3.0, ti=0.7, td=0.05), dt=0.01, u_min=-1.0, u_max=1.0)
    for e in _errors(30, 4):
        pid.step(e)
    pid.reset(u0)
    assert pid.step(0.0) == pytest.approx(u0, abs=1e-15)
    assert pid.step(0.0) == pytest.approx(u0, abs=1e-15)


@settings(max_examples=60, deadline=None)
@given(
    kp=st.floats(0.0, 100.0),
    ti=st.one_of(st.just(math.inf), st.floats(1e-3, 100.0)),
    td=st.floats(0.0, 1.0),
    nf=st.floats(1.0, 100.0),
    lo=st.floats(-10.0, 0.0),
    width=st.floats(1e-3, 10.0),
    u0=st.floats(-20.0, 20.0),
    errors=st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=60),
    ff=st.floats(-5.0, 5.0),
)
def test_output_never_leaves_limits(kp, ti, td, nf, lo, width, u0, errors, ff) -> None:
    hi = lo + width
    pid = PID(PIDGains(kp=kp, ti=ti, td=td, n_filter=nf), dt=0.01, u_min=lo, u_max=hi)
    pid.reset(u0)
    for e in errors:
        u = pid.step(e, u_ff=ff)
        assert lo <= u <= hi
        assert math.isfinite(u)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"kp": -1.0}, "kp"),
        ({"kp": math.nan}, "kp"),
        ({"kp": 1.0, "ti": 0.0}, "ti"),
        ({"kp": 1.0, "ti": -2.0}, "ti"),
        ({"kp": 1.0, "ti": math.nan}, "ti"),
        ({"kp": 1.0, "td": -0.1}, "td"),
        ({"kp": 1.0, "n_filter": 0.0}, "n_filter"),
    ],
)
def test_gains_validation(kwargs: dict, field: str) -> None:
    with pytest.raises(HeavecompInputError, match=field):
        PIDGains(**kwargs)


def test_pid_validation() -> None:
    g = PIDGains(kp=1.0)
    with pytest.raises(HeavecompInputError, match="dt"):
        PID(g, dt=0.0, u_min=-1.0, u_max=1.0)
    with pytest.raises(HeavecompInputError, match="u_min"):
        PID(g, dt=0.01, u_min=1.0, u_max=1.0)
