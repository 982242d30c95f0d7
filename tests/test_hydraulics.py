"""Tests of heavecomp.hydraulics (paper section III, eq. (1)-(8)) and the discrete drive."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal as sig

from heavecomp._validation import HeavecompInputError
from heavecomp.delay import DeadTime
from heavecomp.hydraulics import (
    GRAVITY,
    HydraulicWinch,
    WinchSpec,
    discretize,
    hydraulic_damping_ratio,
    hydraulic_natural_frequency,
    motor_transfer_function,
    rhs,
    state_space,
)
from heavecomp.plant import DiscreteDrive

W = HydraulicWinch()


def _leak_damping_product(w: HydraulicWinch) -> float:
    """B_M K_ce / D_M^2, the term eq. (6) drops (about 5e-3 for the default drive)."""
    return w.viscous_damping * w.flow_pressure_coefficient / w.motor_displacement**2


# --------------------------------------------------------------------------- eq. (7), (8)


def test_natural_frequency_eq7_by_hand() -> None:
    # beta_e = 1e9 Pa, D_M = 5e-5 m^3/rad, V_t = 4e-3 m^3, J = 2 kg m^2:
    # 4 * 1e9 * 2.5e-9 / (4e-3 * 2) = 10 / 8e-3 = 1250 -> sqrt = 35.35533905932738
    assert hydraulic_natural_frequency(1e9, 5e-5, 4e-3, 2.0) == pytest.approx(
        35.35533905932738, rel=1e-14
    )


def test_damping_ratio_eq8_by_hand() -> None:
    # K_ce = 4e-11, D_M = 5e-5, beta_e = 1e9, J = 2, V_t = 4e-3, B_M = 0.4:
    # leak term  4e-11/5e-5 * sqrt(1e9*2/4e-3) = 8e-7 * sqrt(5e11)   = 0.565685424949238
    # visc term  0.4/(4*5e-5) * sqrt(4e-3/(1e9*2)) = 2000 * sqrt(2e-12) = 0.002828427124746
    zeta = hydraulic_damping_ratio(4e-11, 5e-5, 1e9, 2.0, 4e-3, 0.4)
    assert zeta == pytest.approx(0.565685424949238 + 0.002828427124746, rel=1e-12)
    # each term alone
    assert hydraulic_damping_ratio(4e-11, 5e-5, 1e9, 2.0, 4e-3, 0.0) == pytest.approx(
        0.565685424949238, rel=1e-12
    )


def test_winch_properties_use_eq7_eq8_with_its_inertia() -> None:
    assert W.natural_frequency == pytest.approx(
        math.sqrt(4 * W.bulk_modulus * W.motor_displacement**2 / (W.chamber_volume * W.inertia)),
        rel=1e-14,
    )
    assert W.damping_ratio == pytest.approx(
        hydraulic_damping_ratio(
            W.flow_pressure_coefficient, W.motor_displacement, W.bulk_modulus, W.inertia,
            W.chamber_volume, W.viscous_damping,
        ),
        rel=1e-14,
    )


def test_eq7_eq8_are_the_coefficients_of_eq5_denominator() -> None:
    # eq. (5) denominator / s = V J/(4 b D^2) s^2 + (J Kce/D^2 + B V/(4 b D^2)) s + ...
    # must be 1/w_h^2 s^2 + 2 zeta_h / w_h s + ...: an algebraic identity (rounding only).
    _, _, den = motor_transfer_function(W)
    wh, zh = W.natural_frequency, W.damping_ratio
    assert den[0] == pytest.approx(1.0 / wh**2, rel=1e-12)
    assert den[1] == pytest.approx(2.0 * zh / wh, rel=1e-12)


# --------------------------------------------------------------------------- eq. (5), (6)


def _subsystem_tf(w: HydraulicWinch, column: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """theta(s)/input of the (p_L, theta, omega) part of state_space(w), without the valve."""
    a, _ = state_space(w)
    a3 = a[1:, 1:]
    c = np.array([[0.0, 1.0, 0.0]])  # theta
    num, den = sig.ss2tf(a3, column.reshape(3, 1), c, np.zeros((1, 1)))
    return num[0], den


def _normalised(num: np.ndarray, den: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Numerator padded to the length of den, both divided by den's leading coefficient."""
    num = np.concatenate([np.zeros(len(den) - len(num)), num])
    return num / den[0], den / den[0]


@pytest.mark.parametrize(
    "w",
    [W, HydraulicWinch(viscous_damping=40.0, flow_pressure_coefficient=2e-10, load_mass=50e3)],
    ids=["default", "lossy-light"],
)
def test_eq5_equals_state_space_subsystem(w: HydraulicWinch) -> None:
    c = 4.0 * w.bulk_modulus / w.chamber_volume
    # spool input: flow K_q x_v enters dp_L/dt through the column c*K_q (x_v = 1)
    num_ss, den_ss = _subsystem_tf(w, np.array([c * w.flow_gain, 0.0, 0.0]))
    num_x, num_t, den = motor_transfer_function(w)
    nx, d5 = _normalised(num_x, den)
    # ss2tf leaves rounding residue (~1e-17 of the constant term) in the leading
    # numerator coefficients: compare with an absolute floor scaled by the gain.
    scale = abs(nx[-1])
    np.testing.assert_allclose(d5, den_ss, rtol=1e-9, atol=1e-9 * np.max(np.abs(den_ss)))
    np.testing.assert_allclose(nx, num_ss, rtol=1e-9, atol=1e-9 * scale)
    # load-torque input: domega/dt gets -T_L/J; eq. (5) has -N_T(s) T_L
    num_ss_t, _ = _subsystem_tf(w, np.array([0.0, 0.0, -1.0 / w.inertia]))
    nt, _ = _normalised(-num_t, den)
    np.testing.assert_allclose(nt, num_ss_t, rtol=1e-9, atol=1e-9 * np.max(np.abs(nt)))


def test_eq6_low_frequency_gain_and_poles_match_eq5() -> None:
    nx5, _, d5 = motor_transfer_function(W)
    nx6, _, d6 = motor_transfer_function(W, simplified=True)
    eps = _leak_damping_product(W)
    assert eps < 0.01  # B_M K_ce / D_M^2 << 1 is what eq. (6) assumes
    # both are integrators: s G(s) -> num / den[-2] as s -> 0
    assert d5[-1] == 0.0 and d6[-1] == 0.0
    k5, k6 = nx5[0] / d5[-2], nx6[0] / d6[-2]
    # gains differ by exactly the dropped factor (1 + eps): < 1 % here
    assert k6 / k5 == pytest.approx(1.0 + eps, rel=1e-12)
    assert abs(k6 / k5 - 1.0) < 0.01
    # the hydraulic pole pair: eq. (6) drops eps from the s coefficient only, which
    # moves |p| by ~eps/2 and the damping ~eps/2: well within 3 %.
    p5 = np.sort_complex(np.roots(d5[:-1]))
    p6 = np.sort_complex(np.roots(d6[:-1]))
    np.testing.assert_allclose(p6, p5, rtol=0.03)
    assert np.all(np.abs(p6 - p5) / np.abs(p5) < 0.03)


# --------------------------------------------------------------------------- state space


def test_discretize_equals_scipy_zoh() -> None:
    a, b = state_space(W)
    for dt in (0.01, 0.004, 0.0037):
        phi, gam = discretize(a, b, dt)
        ref = sig.cont2discrete((a, b, np.eye(4), np.zeros((4, 2))), dt, method="zoh")
        # entries span 1e-9 .. 1e8 (pressure row in Pa): relative to each matrix's scale
        np.testing.assert_allclose(phi, ref[0], rtol=1e-12, atol=1e-12 * np.max(np.abs(ref[0])))
        np.testing.assert_allclose(gam, ref[1], rtol=1e-12, atol=1e-12 * np.max(np.abs(ref[1])))


def test_discretize_zero_step_is_identity() -> None:
    a, b = state_space(W)
    phi, gam = discretize(a, b, 0.0)
    np.testing.assert_array_equal(phi, np.eye(4))
    np.testing.assert_array_equal(gam, np.zeros((4, 2)))


def test_rhs_equals_a_x_plus_b_u() -> None:
    rng = np.random.default_rng(11)
    a, b = state_space(W)
    for _ in range(20):
        x = rng.normal(size=4) * np.array([0.5, 1e7, 10.0, 50.0])
        u, acc = rng.uniform(-1, 1), GRAVITY + rng.normal()
        expected = a @ x + b @ np.array([u, acc])
        np.testing.assert_allclose(rhs(0.0, x, u, acc, W), expected, rtol=1e-14, atol=0)


def test_state_space_structure() -> None:
    a, b = state_space(W)
    c = 4.0 * W.bulk_modulus / W.chamber_volume
    assert a[0, 0] == pytest.approx(-1.0 / W.valve_time_constant)
    assert a[1, 0] == pytest.approx(c * W.flow_gain)
    assert a[1, 1] == pytest.approx(-c * W.flow_pressure_coefficient)
    assert a[1, 3] == pytest.approx(-c * W.motor_displacement)
    assert a[2, 3] == 1.0
    assert b[3, 1] == pytest.approx(W.load_mass * W.effective_radius / W.n_motors / W.inertia)


@pytest.mark.parametrize("delay", [0.5, 0.503, 0.0])
def test_holding_equilibrium_is_a_fixed_point(delay: float) -> None:
    d = DiscreteDrive.build(W, DeadTime(delay, 0.01))
    x = d.x_hold
    assert np.linalg.norm(rhs(0.0, x, W.hold_spool, GRAVITY, W)) <= 1e-9 * np.linalg.norm(
        state_space(W)[0] @ x
    )
    x1 = d.step(x, W.hold_spool, W.hold_spool, GRAVITY)
    # relative to |x_hold| (~3e7, the holding pressure in Pa)
    assert np.linalg.norm(x1 - x) <= 1e-9 * np.linalg.norm(x)
    xn = x.copy()
    for _ in range(500):
        xn = d.step(xn, W.hold_spool, W.hold_spool, GRAVITY)
    assert np.linalg.norm(xn - x) <= 1e-9 * np.linalg.norm(x)
    assert abs(d.output(xn, False)) < 1e-9 and abs(d.output(xn, True)) < 1e-9


# --------------------------------------------------------------------------- sizing


def test_drive_arithmetic_values() -> None:
    ar = W.arithmetic()
    assert ar.effective_radius * W.spec.max_motor_speed == pytest.approx(62.5 / 60.0, rel=1e-14)
    # 355 ml/rev * 2000 rev/min = 710 L/min
    assert ar.flow_per_motor_max * 6e4 == pytest.approx(710.0, rel=1e-12)
    assert ar.flow_total_max == pytest.approx(W.n_motors * ar.flow_per_motor_max, rel=1e-14)
    # |p_L| = m g r_eff / (n D_M) ~ 288 bar
    p = W.load_mass * GRAVITY * W.effective_radius / (W.n_motors * W.motor_displacement)
    assert ar.holding_pressure == pytest.approx(p, rel=1e-12)
    assert ar.holding_pressure / 1e5 == pytest.approx(288.0, abs=0.5)
    assert W.holding_pressure < 0.0  # gravity pulls rope out: negative holding pressure
    assert ar.rope_tension == pytest.approx(W.load_mass * GRAVITY / W.n_falls, rel=1e-14)
    assert ar.power_max == pytest.approx(W.load_mass * GRAVITY * 62.5 / 60.0, rel=1e-14)
    # motor torque via the gearbox equals D_M |p_L|
    assert ar.motor_torque == pytest.approx(W.motor_displacement * ar.holding_pressure, rel=1e-12)
    assert any("288 bar" in line for line in ar.lines())
    lo, hi = W.command_limits()
    assert -1.0 <= lo < W.hold_spool < hi <= 1.0


def _steady_hook_speed(w: HydraulicWinch, u: float) -> float:
    d = DiscreteDrive.build(w, DeadTime(0.0, 0.01))
    x = d.x_hold.copy()
    for _ in range(2000):  # 20 s; the slowest drive mode decays in ~0.05 s
        x_prev, x = x, d.step(x, u, u, GRAVITY)
    v = d.output(x, True)
    assert abs(d.output(x_prev, True) - v) < 1e-12  # steady
    return v


def test_full_hoist_speed_is_the_specified_top_speed() -> None:
    v = _steady_hook_speed(W, W.command_limits()[0])
    assert v * 60.0 == pytest.approx(-62.5, abs=1e-6)


def test_full_hoist_speed_is_within_one_percent_of_spec() -> None:
    # what does hold today, for any B_M K_ce/D_M^2 < 1 %
    v = _steady_hook_speed(W, W.command_limits()[0])
    assert v * 60.0 == pytest.approx(-62.5, rel=0.01)


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"n_motors": 0}, "n_motors"),
        ({"n_motors": 2.5}, "n_motors"),
        ({"n_falls": 0}, "n_falls"),
        ({"drum_radius": -1.0}, "drum_radius"),
        ({"bulk_modulus": 0.0}, "bulk_modulus"),
        ({"valve_time_constant": math.nan}, "valve_time_constant"),
        ({"load_mass": -1.0}, "load_mass"),
        # 6 motors hold 200 t at 288 bar; 1.9e6 kg needs ~2700 bar > 350 bar supply
        ({"load_mass": 1.9e6}, "load_mass"),
        ({"n_motors": 1}, "supply pressure"),  # 200 t on one motor: ~1730 bar
        ({"supply_pressure": 200e5}, "supply pressure"),  # 288 bar needed > 200 bar
    ],
)
def test_winch_validation(kwargs: dict, field: str) -> None:
    with pytest.raises(HeavecompInputError, match=field):
        HydraulicWinch(**kwargs)


def test_spec_validation() -> None:
    with pytest.raises(HeavecompInputError, match="stroke"):
        WinchSpec(stroke=0.0)
    with pytest.raises(HeavecompInputError, match="accuracy"):
        WinchSpec(accuracy=1.5)
