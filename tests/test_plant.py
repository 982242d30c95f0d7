"""The true plant: the orifice valve (Merritt), its linearisation, and the sub-stepped drive."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from heavecomp.delay import DeadTime
from heavecomp.hydraulics import GRAVITY, HydraulicWinch
from heavecomp.plant import END_STOP, RELIEF, SPOOL_SATURATION, DiscreteDrive, Plant, plant_step
from heavecomp.valve import DP_LAMINAR, orifice_coefficients, orifice_flow

W = HydraulicWinch()
DT = DeadTime(0.5, 0.01)


@pytest.mark.parametrize(("x", "p_l"), [
    (0.3, -215e5), (-0.3, -215e5), (0.8, 120e5), (-0.05, 300e5), (1.0, -340e5),
    (-0.6, -100e5),
])  # fmt: skip
def test_orifice_coefficients_are_the_finite_difference_slopes(x: float, p_l: float) -> None:
    # K_q = dQ/dx and K_c = -dQ/dp_L at the operating point, against central differences.
    # The flow is smooth there (|dp| >> 1 bar); the central difference's error is
    # Q''' h^2 / 6, relative ~ (h_p / dp)^2 ~ 1e-10 for h_p = 1 bar, and rounding
    # ~ 1e-16 Q / h: 1e-7 relative covers both with margin.
    ps, kv, cv = W.supply_pressure, W.valve_coefficient, W.valve_leakage
    k_q, k_c = orifice_coefficients(x, p_l, ps, kv, cv)
    hx, hp = 1e-6, 1e5
    q = lambda xx, pp: orifice_flow(xx, pp, ps, kv, cv, DP_LAMINAR)  # noqa: E731
    fd_q = (q(x + hx, p_l) - q(x - hx, p_l)) / (2 * hx)
    fd_c = -(q(x, p_l + hp) - q(x, p_l - hp)) / (2 * hp)
    assert k_q == pytest.approx(fd_q, rel=1e-7)
    assert k_c == pytest.approx(fd_c, rel=1e-7)
    # and the closed forms of Merritt's coefficients
    dp = ps - math.copysign(1.0, x) * p_l
    assert k_q == pytest.approx(kv * math.sqrt(dp), rel=1e-14)
    assert k_c == pytest.approx(kv * abs(x) / (2 * math.sqrt(dp)) + cv, rel=1e-14)


def test_linear_model_is_the_orifice_linearised_at_the_holding_point() -> None:
    # eq. (1)'s K_q: the orifice's slope per unit command at the holding pressure, the
    # same hoisting and (through the amplifier's paying-out gain) paying out
    ps, kv, ph = W.supply_pressure, W.valve_coefficient, W.holding_pressure
    k_in, _ = orifice_coefficients(-1e-3, ph, ps, kv)
    k_out, _ = orifice_coefficients(1e-3, ph, ps, kv)
    assert W.flow_gain == pytest.approx(k_in, rel=1e-14)
    assert W.flow_gain == pytest.approx(W.payout_gain * k_out, rel=1e-12)
    # K_c: Q/(2 dp) at the operating speed's flow, mean of both directions
    q = W.motor_displacement * W.operating_speed / W.effective_radius
    kc_in = orifice_coefficients(-q / k_in, ph, ps, kv)[1]
    kc_out = orifice_coefficients(q / k_out, ph, ps, kv)[1]  # the spool opening q / K_q
    assert W.valve_pressure_coefficient == pytest.approx(0.5 * (kc_in + kc_out), rel=1e-12)
    assert W.kce == pytest.approx(W.valve_pressure_coefficient + W.leakage, rel=1e-15)


def test_drive_holds_the_rated_load_below_two_thirds_of_supply() -> None:
    assert abs(W.holding_pressure) <= 2.0 / 3.0 * W.supply_pressure
    assert W.hoisting_pressure < W.supply_pressure < W.relief_pressure
    # the fully open valve hoists the rated load at top speed (the sizing), by hand:
    # flow = K_v sqrt(p_s - p_hoist) = D_M omega_max + leakage p_hoist
    flow = W.valve_coefficient * math.sqrt(W.supply_pressure - W.hoisting_pressure)
    need = W.motor_displacement * W.spec.max_motor_speed + W.leakage * W.hoisting_pressure
    assert flow == pytest.approx(need, rel=1e-13)
    lines = "\n".join(W.arithmetic().lines())
    assert f"{W.n_motors} x 355 ml/rev" in lines and "0.617 p_s" in lines


def _steady(plant: Plant, u: float, seconds: float = 3.0) -> tuple[np.ndarray, int]:
    pp, lin = plant.params(), plant.linear_stack
    x = plant.x_hold
    flags = 0
    for _ in range(int(round(seconds / plant.dead_time.dt))):
        flags |= plant_step(pp, lin, x, u, u, GRAVITY, 0.0, 0.0)
    return x, flags


@pytest.mark.parametrize("kind", ["orifice", "linear"])
def test_the_holding_command_holds_the_load(kind: str) -> None:
    # at the holding command the drive stays at its equilibrium: the orifice's flow there
    # is the leakage's (the regularised root differs from sqrt by (1 bar / dp)^2 / 4 ~
    # 1e-5 of the leakage flow, a hook creep < 1e-6 m/s)
    plant = Plant(W, DT, kind=kind)
    x, flags = _steady(plant, W.hold_spool, 10.0)
    assert flags == 0
    assert abs(W.effective_radius * x[2]) < 1e-5  # [m] after 10 s
    assert x[1] == pytest.approx(W.holding_pressure, rel=1e-6)


@pytest.mark.parametrize("u_sign", [-1.0, 1.0])
def test_orifice_steady_speed_is_the_algebraic_balance(u_sign: float) -> None:
    # the integrated drive settles where valve flow = motor flow + leakage and torque
    # balances the load: solved independently with brentq; the integrator's steady state
    # is exact up to the settling left after 3 s (time constants < 0.1 s: e^-30)
    plant = Plant(W, DT, end_stop=False)
    u = 0.6 * u_sign
    x, _ = _steady(plant, u, 3.0)
    gain = W.payout_gain if u > 0 else 1.0
    d, b, load = W.motor_displacement, W.viscous_damping, W.load_mass
    t_load = load * W.effective_radius * GRAVITY / W.n_motors

    def residual(w: float) -> float:
        p = (b * w - t_load) / d  # torque balance, eq. (3)
        dp = W.supply_pressure - math.copysign(1.0, u) * p
        q = W.valve_coefficient * gain * u * math.sqrt(dp) - W.valve_leakage * p
        return q - d * w - W.motor_leakage * p  # continuity, eq. (2)

    w_ss = brentq(residual, -300.0, 300.0, xtol=1e-12)
    assert x[3] == pytest.approx(w_ss, rel=1e-9)


def test_linear_substeps_compose_to_the_exact_period_step() -> None:
    # 10 exact ZOH sub-steps of 1 ms are the exact ZOH step of 10 ms (DiscreteDrive), up
    # to rounding: ~1e-16 relative per product, 1e-12 of the state's scale
    plant = Plant(W, DT, kind="linear", end_stop=False)
    drive = DiscreteDrive.build(W, DT)
    pp, lin = plant.params(), plant.linear_stack
    x = plant.x_hold
    ref = drive.x_hold.copy()
    rng = np.random.default_rng(3)
    for k in range(300):  # a wave-like command and load, with a little noise on each
        u = 0.4 * math.sin(0.05 * k) + 0.01 * rng.standard_normal()
        a = GRAVITY + math.sin(0.05 * k + 1.0) + 0.01 * rng.standard_normal()
        assert plant_step(pp, lin, x, u, u, a, 0.0, 0.0) == 0
        ref = drive.step(ref, u, u, a)
    scale = np.array([1.0, 1e7, 1e3, 1e2])
    np.testing.assert_allclose(x[:4] / scale, ref / scale, rtol=0, atol=1e-12)


def _rhs_exact(t, s, u_of_t, accel):
    """The orifice drive's right-hand side, written out from Merritt and eq. (2)-(3)."""
    xv, p, _, w = s
    u = u_of_t(t)
    gain = W.payout_gain if xv > 0 else 1.0
    dp = W.supply_pressure - (p if xv >= 0 else -p)
    q = W.valve_coefficient * gain * xv * math.copysign(math.sqrt(abs(dp)), dp)
    c = 4 * W.bulk_modulus / W.chamber_volume
    load = W.load_mass * W.effective_radius * accel / W.n_motors
    return [(u - xv) / W.valve_time_constant,
            c * (q - W.leakage * p - W.motor_displacement * w),
            w,
            (W.motor_displacement * p - W.viscous_damping * w + load) / W.inertia]


def test_orifice_integrator_converges_to_an_ode_solver_at_second_order() -> None:
    # a smooth command held per 10 ms period (ZOH, as the controller sends it), through
    # both flow directions; reference: solve_ivp (DOP853, rtol 1e-11) period by period.
    # The exponential integrator is second order in the orifice's deviation: halving the
    # sub-step divides the error by ~4 (3..5 allowed), and at 1 ms the speed error is
    # small against the speed (< 1e-4 of its range)
    periods = 200
    us = 0.5 * np.sin(2 * np.pi * np.arange(periods) * 0.01 / 1.3)
    ref = np.array([W.hold_spool, W.holding_pressure, 0.0, 0.0])
    ref_w = []
    for k in range(periods):
        sol = solve_ivp(_rhs_exact, (0.0, 0.01), ref, method="DOP853", rtol=1e-11,
                        atol=[1e-12, 1e-3, 1e-12, 1e-10], args=(lambda t, k=k: us[k], GRAVITY))
        ref = sol.y[:, -1]
        ref_w.append(ref[3])
    ref_w = np.array(ref_w)
    errs = []
    for h in (1e-3, 5e-4):
        plant = Plant(W, DT, max_step=h, end_stop=False)
        pp, lin = plant.params(), plant.linear_stack
        x = plant.x_hold
        w = []
        for k in range(periods):
            plant_step(pp, lin, x, us[k], us[k], GRAVITY, 0.0, 0.0)
            w.append(x[3])
        errs.append(np.max(np.abs(np.array(w) - ref_w)))
    assert errs[0] < 1e-4 * np.ptp(ref_w)
    assert 3.0 < errs[0] / errs[1] < 5.0


def test_relief_end_stop_and_spool_saturation_are_flagged() -> None:
    plant = Plant(W, DT)
    pp, lin = plant.params(), plant.linear_stack
    # full hoisting command: the spool's end
    x = plant.x_hold
    assert plant_step(pp, lin, x, -1.5, -1.5, GRAVITY, 0.0, 0.0) & SPOOL_SATURATION
    # paying out into the end stop: the orifice valve stalls the drive at p_L -> p_s
    # (its flow vanishes with the pressure drop), below the relief setting
    x = plant.x_hold
    seen = 0
    for _ in range(600):
        seen |= plant_step(pp, lin, x, 0.9, 0.9, GRAVITY, 0.0, 0.0)
        assert abs(W.effective_radius * x[2]) <= W.spec.stroke + 1e-12
    assert seen & END_STOP and not seen & RELIEF
    assert W.supply_pressure * 0.99 < x[1] < W.supply_pressure * (1 + 1e-9)
    # the linear eq. (1) knows no such bound: stalled, its pressure runs past the relief
    # setting until the relief valve passes the valve's whole flow, by hand:
    # K_q u - K_c (p - p_load) - C_l p - K_r (p - p_r) = 0 (omega = 0)
    kc, kr, pr = W.kce - W.leakage, W.relief_coefficient, W.relief_pressure
    p_ss = (W.flow_gain * 0.9 + kc * W.holding_pressure + kr * pr) / (kc + W.leakage + kr)
    assert pr < p_ss < 1.1 * pr  # K_r: a motor's full flow at 10 % over the setting
    deficits = []
    for h in (1e-3, 5e-4):
        lp = Plant(W, DT, kind="linear", max_step=h)
        pp, lin = lp.params(), lp.linear_stack
        x = lp.x_hold
        seen = 0
        for _ in range(600):
            seen |= plant_step(pp, lin, x, 0.9, 0.9, GRAVITY, 0.0, 0.0)
        assert seen & END_STOP and seen & RELIEF
        deficits.append(p_ss - x[1])
    # the hard stop zeroes the outward speed at each sub-step's end, so within a sub-step
    # the motor still swallows some flow: the stalled pressure lies below p_ss by an
    # amount of first order in the sub-step (0.1 % of p_ss at 1 ms)
    assert 0.0 < deficits[0] < 2e-3 * p_ss
    assert 1.7 < deficits[0] / deficits[1] < 2.7  # halving h about halves it (2.3 seen)
