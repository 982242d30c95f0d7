"""Stability margins of the loops (heavecomp.control.margins)."""

from __future__ import annotations

import numpy as np
import pytest

from heavecomp.control.build import robust_tuning, tuned
from heavecomp.control.margins import (
    closed_loop_matrix,
    loop_core,
    loop_margins,
    loop_radius,
    model_errors,
    robust_gains,
    spectral_radius,
)
from heavecomp.control.pid import PIDGains
from heavecomp.control.tuning import step_response
from heavecomp.delay import DeadTime
from heavecomp.hydraulics import HydraulicWinch
from heavecomp.plant import DiscreteDrive

W = HydraulicWinch()
TAU, DT = 0.5, 0.01
DRIVE = DiscreteDrive.build(W, DeadTime(TAU, DT))


@pytest.mark.parametrize("speed", [False, True], ids=["displacement", "speed"])
def test_spectral_radius_agrees_with_the_step_response(speed: bool) -> None:
    # PID alone around the delayed drive (the loop step_response simulates): the tuned
    # gains decay, gains 5x the ones that give 10:1 grow; the eigenvalue test must agree
    g = tuned(W, TAU, DT, speed, False).gains
    assert spectral_radius(closed_loop_matrix(DRIVE, g, speed, smith=False)) < 1.0
    y = step_response(DRIVE, g, speed, True, 200.0)
    assert np.all(np.isfinite(y)) and abs(y[-1] - 1.0) < 0.01
    bad = PIDGains(kp=5.0 * tuned(W, TAU, DT, speed, False).kp_proportional_only)
    assert spectral_radius(closed_loop_matrix(DRIVE, bad, speed, smith=False)) > 1.0
    y_bad = step_response(DRIVE, bad, speed, True, 200.0)
    assert not np.all(np.isfinite(y_bad)) or np.max(np.abs(y_bad[-500:])) > 10.0


@pytest.mark.parametrize("speed", [False, True], ids=["displacement", "speed"])
def test_smith_gains_without_smith_are_unstable(speed: bool) -> None:
    g = tuned(W, TAU, DT, speed, True).gains
    assert spectral_radius(closed_loop_matrix(DRIVE, g, speed)) < 1.0  # with the predictor
    assert spectral_radius(closed_loop_matrix(DRIVE, g, speed, smith=False)) > 1.0


@pytest.mark.parametrize("speed", [False, True], ids=["displacement", "speed"])
def test_paper_smith_loop_is_fragile_recommended_is_not(speed: bool) -> None:
    paper = tuned(W, TAU, DT, speed, True).gains
    robust = robust_tuning(W, TAU, DT, speed).gains
    errors = model_errors(DRIVE, 0.3)
    # the paper's high-gain Smith loop goes unstable when the model's dead time is 30 % off
    assert spectral_radius(closed_loop_matrix(DRIVE, paper, speed, errors["tau -30%"])) > 1.0
    # the detuned loop is stable with every +-30 % error, and has real margins
    for name, model in errors.items():
        m = loop_margins(DRIVE, robust, speed, model=model)
        assert m.stable, name
    nominal = loop_margins(DRIVE, robust, speed)
    assert nominal.gain_up > 1.3  # > 2.3 dB
    assert nominal.delay_margin >= 0.15  # tolerates 30 % more dead time
    assert robust.kp < paper.kp


def test_robust_gains_reports_a_positive_worst_case_decay() -> None:
    g, alpha, sigma = robust_gains(DRIVE, tuned(W, TAU, DT, False, True).gains, False)
    assert 0.0 < alpha <= 1.0 and sigma > 0.0
    assert g.ti == tuned(W, TAU, DT, False, True).gains.ti


# --- the structured method (LoopCore) against the dense reference -----------------------

def _dense_tolerance(m: np.ndarray) -> float:
    """Relative error bound of the dense radius: eigvals is backward stable (an exact
    eigenvalue of M + E, ||E|| ~ n eps ||M||), so its largest eigenvalue moves by up to
    kappa n eps ||M|| (kappa: its condition number, from the left and right vectors);
    plus 1e-13 for the structured root (Newton on the core's determinant, ~1e-16)."""
    import scipy.linalg

    lam, left, right = scipy.linalg.eig(m, left=True, right=True)
    keep = np.abs(lam - 1.0) > 1e-7
    i = np.flatnonzero(keep)[np.argmax(np.abs(lam[keep]))]
    y, x = left[:, i], right[:, i]
    kappa = np.linalg.norm(y) * np.linalg.norm(x) / abs(np.vdot(y, x))
    eps = np.finfo(float).eps
    return 10.0 * m.shape[0] * eps * np.linalg.norm(m) * kappa / abs(lam[i]) + 1e-13


def _random_loop(rng: np.random.Generator) -> tuple:
    """A loop of the kind the margins and the robust design build: random dead time,
    mode, detuning, model error (one of model_errors' kinds, or several at once), plant
    gain and extra delay, with or without the Smith predictor."""
    from dataclasses import replace

    tau = float(rng.choice([0.0, 0.03, 0.1, 0.27, 0.5, 0.8]))
    speed = bool(rng.integers(2))
    plant = DiscreteDrive.build(W, DeadTime(tau, DT))
    base = tuned(W, max(tau, 0.1), DT, speed, True).gains
    gains = replace(base, kp=base.kp * 0.85 ** int(rng.integers(0, 31)))
    f = 1.0 + rng.uniform(-0.4, 0.4, size=3)
    model = DiscreteDrive.build(
        replace(W, bulk_modulus=W.bulk_modulus * f[0], flow_gain_scale=f[1]),
        DeadTime(tau * f[2], DT),
    )
    smith = bool(rng.integers(4))  # 3 in 4 with the predictor
    plant_gain = float(rng.choice([1.0, 0.3, 2.5]))
    extra = int(rng.choice([0, 0, 7]))
    return plant, gains, speed, model, smith, plant_gain, extra


def test_structured_radius_agrees_with_the_dense_one_on_random_loops() -> None:
    rng = np.random.default_rng(18)
    for _ in range(24):
        args = _random_loop(rng)
        m = closed_loop_matrix(*args)
        dense, structured = spectral_radius(m), loop_radius(*args)
        assert abs(structured / dense - 1.0) <= _dense_tolerance(m), args


@pytest.mark.parametrize("speed", [False, True], ids=["displacement", "speed"])
def test_structured_radius_agrees_with_the_dense_one_on_the_robust_design_loops(
    speed: bool,
) -> None:
    # the loops robust_gains evaluates at the benchmark's 0.5 s: every model error of
    # +-40 % and +-10 %, three detunings
    from dataclasses import replace

    base = tuned(W, TAU, DT, speed, True).gains
    for spread in (0.4, 0.1):
        for model in model_errors(DRIVE, spread).values():
            for alpha in (1.0, 0.85**10, 0.85**30):
                g = replace(base, kp=base.kp * alpha)
                m = closed_loop_matrix(DRIVE, g, speed, model)
                rel = loop_radius(DRIVE, g, speed, model) / spectral_radius(m) - 1.0
                assert abs(rel) <= _dense_tolerance(m)


@pytest.mark.parametrize("speed", [False, True], ids=["displacement", "speed"])
def test_loop_core_determinant_is_the_closed_loop_one(speed: bool) -> None:
    # det(zI - M) = P(z) (z - 1)^q z^L det(zI - A - b(z) k) at a few points, short delays
    # (the dense determinant of a large M under/overflows)
    g = tuned(W, 0.1, DT, speed, True).gains
    plant = DiscreteDrive.build(W, DeadTime(0.05, DT))
    model = model_errors(plant, 0.4)["tau +40%"]
    m = closed_loop_matrix(plant, g, speed, model)
    c = loop_core(plant, g, speed, model)
    assert c.deflated == (not speed) and not c.perfect and c.poles.size == 3
    q = 1 if c.deflated else 0
    big_l = c.size - c.k.size - c.poles.size - q
    for z in (0.9 + 0.3j, -0.7 + 0.1j, 1.05, 0.2 - 0.95j):
        lhs = np.linalg.det(z * np.eye(c.size) - m)
        t = z * np.eye(c.k.size) - c.a - np.outer(c.b @ (z ** -c.e.astype(float)), c.k)
        rhs = np.prod(z - c.poles) * (z - 1.0) ** q * z**big_l * np.linalg.det(t)
        assert abs(rhs / lhs - 1.0) < 1e-9  # conditioning of the 30-state determinant


@pytest.mark.parametrize("speed", [False, True], ids=["displacement", "speed"])
def test_the_deflated_modes_are_exact_modes_of_the_dense_map(speed: bool) -> None:
    # M maps the copies' common mode (xf = xs = v, all else 0) to (Phi v, Phi v) (to
    # rounding: xf's entries are Phi + fg u, which the sum of the columns cancels to an
    # ulp), and in displacement mode theta - (r / r_m) dtheta to itself, to the last bit
    g = tuned(W, TAU, DT, speed, True).gains
    model = model_errors(DRIVE, 0.3)["omega_h +30%"]
    m = closed_loop_matrix(DRIVE, g, speed, model)
    nx, pm = (3 if speed else 4), DRIVE.dead_time.whole
    xf = nx + pm + 1 + np.arange(3)
    xs = xf + 3
    for j in range(3):
        out = m[:, xf[j]] + m[:, xs[j]]
        ulp = 4.0 * np.finfo(float).eps * np.max(np.abs(m[:, xf[j]]))
        assert np.all(np.abs(out[xf] - out[xs]) <= ulp)
        assert np.all(np.abs(np.delete(out, np.r_[xf, xs])) <= ulp)
    if not speed:
        v = np.zeros(m.shape[0])
        v[2], v[xs[-1] + 1] = 1.0, -W.effective_radius / model.winch.effective_radius
        assert np.array_equal(m @ v, v)


def test_a_perfect_model_takes_the_delay_out_and_the_dense_ring_is_an_artefact() -> None:
    # perfect Smith model: det(zI - M) = z^L det(zI - A); the dense eigensolver turns the
    # nilpotent delay-line block into a ring of radius ~(eps ||M||)^(1/m), below the true
    # radius at 0.5 s (agreement to its tolerance), above it at 2 s
    g = tuned(W, TAU, DT, True, True).gains
    c = loop_core(DRIVE, g, True)
    assert c.perfect and c.e.size == 0
    exact = max(np.max(np.abs(np.linalg.eigvals(c.a))), np.max(np.abs(c.poles)))
    m = closed_loop_matrix(DRIVE, g, True)
    assert loop_radius(DRIVE, g, True) == pytest.approx(exact, rel=1e-14)
    assert abs(exact / spectral_radius(m) - 1.0) <= _dense_tolerance(m)
    long = DiscreteDrive.build(W, DeadTime(2.0, DT))
    assert loop_radius(long, g, True) == pytest.approx(exact, rel=1e-14)  # delay-free
    assert spectral_radius(closed_loop_matrix(long, g, True)) > exact * 1.01


@pytest.mark.parametrize("speed", [False, True], ids=["displacement", "speed"])
def test_robust_gains_is_the_dense_design_at_the_benchmark_dead_time(speed: bool) -> None:
    # AHC-Bench: tau = 0.5 s, dt = 0.01 s; the same alpha (so the same gains, bit for
    # bit) and sigma to the radius' agreement (sigma = -ln rho / dt: x 1/(1 - rho) ~ 1e3)
    base = tuned(W, TAU, DT, speed, True).gains
    for spread in (0.4, 0.1):
        g, alpha, sigma = robust_gains(DRIVE, base, speed, spread)
        g_d, alpha_d, sigma_d = robust_gains(DRIVE, base, speed, spread, dense=True)
        assert alpha == alpha_d and g == g_d
        assert sigma == pytest.approx(sigma_d, rel=1e-9)


@pytest.mark.parametrize("speed", [False, True], ids=["displacement", "speed"])
def test_loop_margins_structured_and_dense_agree(speed: bool) -> None:
    g = robust_tuning(W, TAU, DT, speed).gains
    for model in (None, model_errors(DRIVE, 0.3)["tau -30%"]):
        s = loop_margins(DRIVE, g, speed, model=model)
        d = loop_margins(DRIVE, g, speed, model=model, dense=True)
        assert s.spectral_radius == pytest.approx(d.spectral_radius, rel=1e-11)
        # the same bisection decisions (a probe within ~1e-12 of the boundary could
        # differ by one step: 0.06 % in gain, one sample in delay)
        assert s.gain_up == pytest.approx(d.gain_up, rel=6e-4)
        assert s.gain_down == pytest.approx(d.gain_down, rel=6e-4)
        assert abs(s.delay_margin - d.delay_margin) <= DT + 1e-12


def test_robust_gains_at_a_long_dead_time_is_cheap_and_right() -> None:
    # tau = 3 s: 112 dense eigenproblems of ~615 states would take ~50 s; the structured
    # design a fraction of a second. Its worst model's radius at the chosen alpha is
    # checked against one dense eigenproblem.
    from dataclasses import replace

    plant = DiscreteDrive.build(W, DeadTime(3.0, DT))
    base = tuned(W, 3.0, DT, True, True).gains
    g, alpha, sigma = robust_gains(plant, base, True, 0.2)
    assert alpha in {0.85**k for k in range(0, 31, 2)} and g == replace(base, kp=base.kp * alpha)
    rho = np.exp(-sigma * DT)
    worst = max(model_errors(plant, 0.2).values(),
                key=lambda mdl: loop_radius(plant, g, True, mdl))
    m = closed_loop_matrix(plant, g, True, worst)
    assert abs(rho / spectral_radius(m) - 1.0) <= _dense_tolerance(m)
