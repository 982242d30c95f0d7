"""Tests of heavecomp.hydraulics (paper section III, eq. (1)-(8)) and the discrete drive."""

from __future__ import annotations

import dataclasses
import math
import re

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


def _kce(w: HydraulicWinch) -> float:
    """K_ce of the linear model: the ``kce`` property where the drive derives it, else the field."""
    kce = getattr(w, "kce", None)
    return w.flow_pressure_coefficient if kce is None else kce


def _leak_damping_product(w: HydraulicWinch) -> float:
    """B_M K_ce / D_M^2, the term eq. (6) and eq. (8) drop (about 5e-3 for the default drive)."""
    return w.viscous_damping * _kce(w) / w.motor_displacement**2


# A drive far from eq. (8)'s assumption: B_M K_ce / D_M^2 = 0.25 and zeta_h > 1 (real
# poles); 2 N m s/rad of friction keeps the hoisting pressure below the supply.
LOSSY = HydraulicWinch(viscous_damping=2.0, flow_pressure_coefficient=4e-10)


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


def _pair(poles: np.ndarray) -> tuple[float, float]:
    """(omega_n, zeta) of a pole pair from its product and sum (complex or real poles)."""
    wn = math.sqrt(float(np.real(np.prod(poles))))
    return wn, -float(np.real(np.sum(poles))) / (2.0 * wn)


@pytest.mark.parametrize("w", [W, LOSSY], ids=["default", "lossy"])
def test_eq7_eq8_against_the_exact_hydraulic_poles(w: HydraulicWinch) -> None:
    """omega_h and zeta_h of eq. (7)-(8) against the exact pole pair of the motor.

    The exact denominator of eq. (5) is s (a2 s^2 + a1 s + 1 + eps), eps = B_M K_ce / D_M^2;
    eq. (7)-(8) write a2 = 1/omega_h^2 and a1 = 2 zeta_h/omega_h, i.e. they drop eps. So
    the exact pair has omega_n = omega_h sqrt(1 + eps) and zeta = zeta_h / sqrt(1 + eps).
    The pair is taken (i) from np.roots of motor_transfer_function's exact denominator and
    (ii) from the eigenvalues of state_space's 4 x 4 A with a 1 us valve, far from the
    pair, next to the theta integrator at 0. Both are double-precision root finding on
    well-separated roots: 1e-10 relative covers it, while eps is 5e-3 (default) and 0.25
    (lossy), so an omega_h or zeta_h that kept or mis-sized the term would fail.
    """
    eps = _leak_damping_product(w)
    wh, zh = w.natural_frequency, w.damping_ratio
    _, _, den = motor_transfer_function(w)
    assert den[-1] == 0.0  # the integrator theta = int omega
    from_tf = np.roots(den[:-1])
    a, _ = state_space(dataclasses.replace(w, valve_time_constant=1e-6))
    eig = np.linalg.eigvals(a)
    eig = eig[np.argsort(np.abs(eig))]
    assert abs(eig[0]) < 1e-9 * abs(eig[1]) and eig[3].real == pytest.approx(-1e6, rel=1e-9)
    for poles in (from_tf, eig[1:3]):
        wn, zeta = _pair(poles)
        assert wn == pytest.approx(wh * math.sqrt(1.0 + eps), rel=1e-10)
        assert zeta == pytest.approx(zh / math.sqrt(1.0 + eps), rel=1e-10)
        # eq. (7)-(8) as approximations: sqrt(1 + eps) - 1 and 1 - 1/sqrt(1 + eps) are
        # both below eps/2, and above eps/2 - 3 eps^2/8: the error is the dropped term
        for approx, exact in ((wh, wn), (zh, zeta)):
            err = abs(approx / exact - 1.0)
            assert eps / 2.0 - 3.0 * eps**2 / 8.0 - 1e-10 <= err <= eps / 2.0 + 1e-10


def test_inertia_is_the_kinetic_energy_of_motors_drum_and_load() -> None:
    # At motor speed omega the drum turns at omega / i and the hook moves at
    # r_drum omega / (i n_falls) (reeving): the kinetic energy of the n motors, the drum
    # and the load must equal n J omega^2 / 2. Sums of three terms: rounding only.
    for w in (W, LOSSY, HydraulicWinch(load_mass=50e3, drum_inertia=0.0)):
        omega = w.spec.max_motor_speed
        hook = w.drum_radius * omega / (w.gear_ratio * w.n_falls)
        assert hook == pytest.approx(w.spec.max_speed, rel=1e-13)  # the gear ratio's purpose
        energy = 0.5 * (
            w.n_motors * w.motor_inertia * omega**2
            + w.drum_inertia * (omega / w.gear_ratio) ** 2
            + w.load_mass * hook**2
        )
        assert 0.5 * w.n_motors * w.inertia * omega**2 == pytest.approx(energy, rel=1e-13)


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
    [W, dataclasses.replace(LOSSY, load_mass=50e3)],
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
    # load-torque input: domega/dt gets -T_L/J, and eq. (1), written in deviations about
    # the static load's pressure T_L/D_M, gets c K_c T_L/D_M in dp_L/dt (K_c: K_ce less
    # the laminar leakage); eq. (5) has -N_T(s) T_L
    kc = _kce(w) - w.leakage
    num_ss_t, _ = _subsystem_tf(w, np.array([c * kc / w.motor_displacement, 0.0,
                                             -1.0 / w.inertia]))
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
    # gains differ by exactly the dropped factor (1 + eps), to rounding
    assert k6 / k5 == pytest.approx(1.0 + eps, rel=1e-12)
    # the hydraulic pole pair: eq. (6) keeps a2 and a1 and drops eps from the constant,
    # so the pairs have the same sum (-a1/a2) and products in the ratio 1 + eps (to the
    # rounding of np.roots, 1e-10); |p| moves by sqrt(1 + eps) - 1 < eps/2
    p5, p6 = np.roots(d5[:-1]), np.roots(d6[:-1])
    assert np.sum(p6).real == pytest.approx(np.sum(p5).real, rel=1e-10)
    assert np.prod(p5).real / np.prod(p6).real == pytest.approx(1.0 + eps, rel=1e-10)
    assert np.all(np.abs(np.abs(p5) / np.abs(p6) - 1.0) <= eps / 2.0 + 1e-10)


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


@pytest.mark.parametrize("w", [W, LOSSY], ids=["default", "lossy"])
def test_rhs_is_the_valve_and_eq1_to_eq3_written_out(w: HydraulicWinch) -> None:
    """rhs (and so state_space's A and B) against the model's equations term by term.

    The load torque is taken the long way, from the rope: n_falls falls share
    m (g + a_P), one line on the drum of radius r_drum, the gearbox i and n motors.
    Each derivative is a sum of terms up to ~1e10 that partly cancel; the matrix
    product and this sum round differently, by ~1e-16 of the largest term: 1e-12 of the
    sum of |terms| per row.
    """
    rng = np.random.default_rng(11)
    dm, kce, j = w.motor_displacement, _kce(w), w.inertia
    c = 4.0 * w.bulk_modulus / w.chamber_volume
    for _ in range(20):
        x = rng.normal(size=4) * np.array([0.5, 1e7, 10.0, 50.0])
        xv, p, _theta, om = x
        u, acc = rng.uniform(-1, 1), GRAVITY + rng.normal()
        tension = w.load_mass * acc / w.n_falls  # [N] per fall
        t_load = -tension * w.drum_radius / w.gear_ratio / w.n_motors  # pays rope out: < 0
        p_load = t_load / dm  # the static load's pressure: eq. (1) in deviations about it
        kc = kce - w.leakage  # the valve's flow-pressure coefficient, K_ce less leakage
        terms = [
            [u / w.valve_time_constant, -xv / w.valve_time_constant],  # servo valve
            # eq. (1) + (2): K_q x_v - K_c (p_L - p_load) - (C_v + C_tM) p_L - D_M omega
            [c * w.flow_gain * xv, -c * kc * p, c * kc * p_load, -c * w.leakage * p,
             -c * dm * om],
            [om],  # dtheta/dt
            [dm * p / j, -w.viscous_damping * om / j, -t_load / j],  # eq. (3), G = 0
        ]
        expected = np.array([sum(t) for t in terms])
        scale = np.array([sum(abs(v) for v in t) for t in terms])
        got = rhs(0.0, x, u, acc, w)
        assert np.all(np.abs(got - expected) <= 1e-12 * scale), (got, expected)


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


def test_drive_arithmetic_balances() -> None:
    """The sizing numbers against kinematics, statics and power, each another route.

    Every check is a product or quotient of a few numbers: rounding only (1e-12).
    """
    ar, s = W.arithmetic(), W.spec
    # kinematics: the top motor speed through the gearbox, drum and reeving is v_max
    assert ar.effective_radius * s.max_motor_speed == pytest.approx(s.max_speed, rel=1e-12)
    assert ar.drum_speed_max * W.drum_radius / W.n_falls == pytest.approx(s.max_speed, rel=1e-12)
    # by hand in workshop units: ml/rev x rpm / 1000 = L/min (paper: 355 x 2000 = 710)
    ml_per_rev = s.motor_displacement * 2.0 * math.pi * 1e6
    rpm = s.max_motor_speed * 60.0 / (2.0 * math.pi)
    assert ar.flow_per_motor_max * 6e4 == pytest.approx(ml_per_rev * rpm / 1e3, rel=1e-12)
    # statics: the falls share the load, one line on the drum, the gearbox and the motors
    # share the drum torque, and the motor turns pressure into torque (T = D_M |p_L|):
    # a route to the holding pressure that does not use r_eff
    assert W.n_falls * ar.rope_tension == pytest.approx(W.load_mass * GRAVITY, rel=1e-12)
    assert ar.drum_torque == pytest.approx(ar.rope_tension * W.drum_radius, rel=1e-12)
    assert ar.motor_torque * W.gear_ratio * W.n_motors == pytest.approx(ar.drum_torque, rel=1e-12)
    assert ar.motor_torque == pytest.approx(W.motor_displacement * ar.holding_pressure, rel=1e-12)
    assert ar.holding_pressure == pytest.approx(abs(W.holding_pressure), rel=1e-12)
    assert W.holding_pressure < 0.0  # gravity pulls rope out: negative holding pressure
    # power: hydraulic power of all motors at the holding pressure and top speed equals
    # the mechanical power m g v_max (no losses in this balance)
    assert ar.holding_pressure * ar.flow_total_max == pytest.approx(ar.power_max, rel=1e-12)
    # the report prints the holding pressure it computed, in bar (to its rounding)
    bars = [float(v) for line in ar.lines() for v in re.findall(r"([0-9.]+) bar", line)]
    assert any(abs(b - ar.holding_pressure / 1e5) <= 0.5 for b in bars), ar.lines()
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
    # after 20 s the speed changes by < 1e-12 m/s per step (asserted in _steady_hook_speed):
    # what is left is the rounding of the limits' arithmetic and of the steps (~1e-15)
    v = _steady_hook_speed(W, W.command_limits()[0])
    assert v == pytest.approx(-W.spec.max_speed, abs=1e-10)


# --------------------------------------------------------------------------- validation


def _motors_too_few(w: HydraulicWinch) -> int:
    """The largest motor count whose holding pressure for w's load exceeds the supply."""
    n_min = w.load_mass * GRAVITY * w.effective_radius / (w.motor_displacement * w.supply_pressure)
    assert n_min > 1.0  # the default load needs more than one motor
    return math.ceil(n_min) - 1


# load that needs 10 % more than the supply pressure to hold on the default motors
_M_OVER = 1.1 * W.supply_pressure * W.n_motors * W.motor_displacement / (
    GRAVITY * W.effective_radius)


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
        ({"load_mass": _M_OVER}, "load_mass .* supply pressure"),
        ({"n_motors": _motors_too_few(W)}, "supply pressure"),
        ({"supply_pressure": 0.9 * abs(W.holding_pressure)}, "supply pressure"),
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
