"""Tests of heavecomp.predict.modal: modal spectrum, Kalman filter, forecasts, fitting."""

from __future__ import annotations

import math
import subprocess
import sys
import time

import numpy as np
import pytest
from scipy.linalg import cholesky, expm
from scipy.signal import lfilter

from heavecomp._validation import HeavecompInputError
from heavecomp.predict import fit_selected
from heavecomp.predict.modal import (
    KalmanHeavePredictor,
    ModalPredictor,
    ModeSet,
    estimate_spectrum,
    fit_modes,
)
from heavecomp.sea import SeaState, jonswap, synthesize, wave_components

DT = 0.01  # AHC-Bench MRU period [s]
NOISE = 0.02  # AHC-Bench MRU noise [m]
W0, ZETA, STD = 0.8, 0.05, 0.5  # the single mode of the closed-form tests
Q1 = 4.0 * ZETA * W0**3 * STD**2  # Var = q / (4 zeta w0^3) = STD^2


def _single_mode() -> ModeSet:
    return ModeSet([W0], [ZETA], [Q1])


def _jonswap_modes(n_modes: int = 10) -> ModeSet:
    omega = np.linspace(0.0, 6.0, 6001)
    return fit_modes(omega, jonswap(omega, 2.0, 8.0), n_modes)


def _simulate_oscillator(n: int, rng: np.random.Generator) -> np.ndarray:
    """Exact samples of x for the single mode, independent of the module's Van Loan.

    ``phi = expm(A dt)``; the stationary covariance is ``P = diag(s^2, w0^2 s^2)`` (it
    solves ``A P + P A^T + diag(0, q) = 0``), so the exact noise over one step is
    ``Qd = P - phi P phi^T``. The 2-D recursion ``X_k = phi X_{k-1} + w_k`` (from a
    stationary ``X_0``) is run as two complex first-order filters in phi's eigenbasis.
    """
    a = np.array([[0.0, 1.0], [-(W0**2), -2.0 * ZETA * W0]])
    phi = expm(a * DT)
    p_inf = np.diag([STD**2, (W0 * STD) ** 2])
    qd = p_inf - phi @ p_inf @ phi.T
    drive = rng.standard_normal((n, 2)) @ cholesky(qd, lower=False)
    drive[0] = rng.standard_normal(2) @ cholesky(p_inf, lower=False)  # X_0 ~ N(0, P)
    lam, vec = np.linalg.eig(phi)
    u = np.linalg.solve(vec, drive.T.astype(complex))
    u = np.stack([lfilter([1.0], [1.0, -lam[i]], u[i]) for i in range(2)])
    return np.real(vec @ u)[0]


def _phi_closed_form(modes: ModeSet, tau: float) -> np.ndarray:
    """expm(A tau) of the modes written out (no expm): per mode, with wd = w0 sqrt(1 - z^2),

    x(tau) = e^{-z w0 tau} [x0 (cos wd tau + z w0/wd sin wd tau) + v0 sin(wd tau)/wd],
    v(tau) = e^{-z w0 tau} [v0 (cos wd tau - z w0/wd sin wd tau) - x0 w0^2 sin(wd tau)/wd]
    (the free response of x'' + 2 z w0 x' + w0^2 x = 0; every mode here has z < 1).
    """
    n = len(modes)
    phi = np.zeros((2 * n, 2 * n))
    for i, (w0, z) in enumerate(zip(modes.omega, modes.zeta, strict=True)):
        assert z < 1.0
        wd = w0 * math.sqrt(1.0 - z * z)
        e, c, s = math.exp(-z * w0 * tau), math.cos(wd * tau), math.sin(wd * tau)
        phi[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] = e * np.array(
            [[c + z * w0 / wd * s, s / wd], [-(w0**2) * s / wd, c - z * w0 / wd * s]]
        )
    return phi


def _accuracy(pred: np.ndarray, truth: np.ndarray) -> float:
    return 1.0 - float(np.sum(np.abs(pred - truth)) / np.sum(np.abs(truth)))


# --------------------------------------------------------------------------- closed form


def test_single_mode_variance_and_density_closed_form() -> None:
    modes = _single_mode()
    assert modes.variance() == pytest.approx(Q1 / (4 * ZETA * W0**3), rel=1e-14)
    assert modes.variance() == pytest.approx(STD**2, rel=1e-14)
    # The peak is 2 zeta w0 = 0.08 rad/s wide: a 5e-4 rad/s grid resolves it (the trapezoid
    # error is O(h^2 S'') ~ 1e-6); the tail beyond 200 rad/s holds q / (3 pi 200^3) ~ 1e-9.
    omega = np.linspace(0.0, 200.0, 400_001)
    integral = np.trapezoid(modes.density(omega), omega)
    assert integral == pytest.approx(modes.variance(), rel=5e-3)
    # the state-space form has the same stationary variance (Lyapunov)
    from scipy.linalg import solve_continuous_lyapunov

    a, gq, c_pos, c_vel = modes.state_space()
    p = solve_continuous_lyapunov(a, -gq)
    assert c_pos @ p @ c_pos == pytest.approx(STD**2, rel=1e-10)
    assert c_vel @ p @ c_vel == pytest.approx((W0 * STD) ** 2, rel=1e-10)


def test_single_mode_prediction_error_matches_theory() -> None:
    rng = np.random.default_rng(20240611)
    n, tau = 200_000, 0.5
    m = round(tau / DT)
    z = _simulate_oscillator(n, rng)
    y = z + NOISE * rng.standard_normal(n)
    pred = ModalPredictor.from_modes(_single_mode(), DT, NOISE)
    row, _ = pred.preview_rows(tau)
    start = 10_000  # 100 s: the x0 = 0 start has decayed (slowest filter pole ^ 1e4 < 1e-9)
    closed_loop = (np.eye(2) - np.outer(pred.gain, pred.c)) @ pred.phi
    assert np.max(np.abs(np.linalg.eigvals(closed_loop))) ** start < 1e-9
    err = z[start + m :] - pred.filter(y)[start : n - m] @ row
    var_theory = pred.prediction_error_variance(tau)
    var_emp = float(np.mean(err**2))
    # Var of the sample variance of a correlated Gaussian series (Bartlett):
    # (2 / N) sum_{|j| < L} gamma_j^2, gamma from the data; L = 20 s covers the memory
    # of the error (the filter poles and tau; the autocorrelation is < 1e-2 beyond).
    lags = 2000
    spec = np.fft.rfft(err - err.mean(), 2 * err.size)
    gamma = np.fft.irfft(np.abs(spec) ** 2)[:lags] / err.size
    assert abs(gamma[-1] / gamma[0]) < 1e-2
    sd = math.sqrt(2.0 / err.size * (gamma[0] ** 2 + 2.0 * np.sum(gamma[1:] ** 2)))
    assert abs(var_emp - var_theory) < 4.0 * sd, (var_emp, var_theory, sd)
    # persistence z_hat(t + tau) = z(t): 2 Var (1 - rho(tau)) with the oscillator's
    # rho(tau) = e^{-zeta w0 tau} (cos(wd tau) + zeta / sqrt(1 - zeta^2) sin(wd tau))
    wd = W0 * math.sqrt(1.0 - ZETA**2)
    rho = math.exp(-ZETA * W0 * tau) * (
        math.cos(wd * tau) + ZETA / math.sqrt(1 - ZETA**2) * math.sin(wd * tau)
    )
    persistence = 2.0 * STD**2 * (1.0 - rho)
    assert var_theory < 0.1 * persistence
    assert var_emp < 0.1 * persistence


def test_steady_state_gain_equals_long_riccati_recursion() -> None:
    pred = ModalPredictor.from_modes(_jonswap_modes(), DT, NOISE)
    phi, qd, c, r = pred.phi, pred.qd, pred.c, pred.r
    p = qd.copy()
    for _ in range(400_000):
        pc = p @ c
        p_post = p - np.outer(pc, pc) / (c @ pc + r)
        p_new = phi @ p_post @ phi.T + qd
        p_new = 0.5 * (p_new + p_new.T)
        done = np.max(np.abs(p_new - p)) <= 1e-16 * np.max(np.abs(p))
        p = p_new
        if done:
            break
    else:  # pragma: no cover
        pytest.fail("the Riccati recursion did not converge")
    gain = p @ c / (c @ p @ c + r)
    scale = np.max(np.abs(gain))
    np.testing.assert_allclose(pred.gain, gain, rtol=0, atol=1e-8 * scale)
    p_post = p - np.outer(p @ c, p @ c) / (c @ p @ c + r)
    np.testing.assert_allclose(pred.p_post, p_post, rtol=0, atol=1e-8 * np.max(np.abs(p_post)))


def test_noise_free_sinusoid_is_predicted_up_to_the_assumed_damping() -> None:
    zeta = 0.01
    pred = ModalPredictor.from_modes(ModeSet([W0], [zeta], [4 * zeta * W0**3]), DT, 0.0)
    assert pred.r == pytest.approx(1e-12)  # the documented floor, 1e-12 Var(z)
    t = np.arange(30_000) * DT
    theta = W0 * t + 0.3
    y = np.sin(theta)
    states = pred.filter(y)[20_000:]  # after 200 s (the start transient has decayed)
    # with r -> 0 the filter recovers the true state (x, v) = (sin, w0 cos)
    assert np.max(np.abs(states[:, 0] - y[20_000:])) < 1e-6
    assert np.max(np.abs(states[:, 1] - W0 * np.cos(theta[20_000:]))) < 1e-4
    for tau in (0.5, 2.0):
        m = round(tau / DT)
        row, _ = pred.preview_rows(tau)
        err = states[:-m] @ row - y[20_000 + m :]
        # The only model error left is the damping assumed over tau: with the exact
        # state, row @ (sin, w0 cos) - sin(. + w0 tau) has this amplitude; the state
        # error adds at most |row| * 1e-4.
        bound = math.hypot(row[0] - math.cos(W0 * tau), row[1] * W0 - math.sin(W0 * tau))
        assert np.max(np.abs(err)) <= bound + 1e-4 * np.sum(np.abs(row))
        assert bound < 1.2 * zeta * W0 * tau  # i.e. 0.5 % of the amplitude at 0.5 s


# --------------------------------------------------------------------------- fitting


def test_fit_modes_on_jonswap() -> None:
    omega = np.linspace(0.0, 6.0, 6001)
    s = jonswap(omega, 2.0, 8.0)
    modes = fit_modes(omega, s)
    m0 = 2.0**2 / 16.0
    assert 1 <= len(modes) <= 10
    assert modes.misfit < 0.10
    assert modes.variance() == pytest.approx(m0, rel=0.05)
    assert np.all(np.diff(modes.omega) > 0) and np.all(modes.q > 0)
    assert np.all((modes.zeta > 0) & (modes.zeta <= 0.7))
    # the reported misfit is the relative L2 misfit of the returned set on the grid
    misfit = np.linalg.norm(modes.density(omega) - s) / np.linalg.norm(s)
    assert modes.misfit == pytest.approx(misfit, rel=1e-9)
    # a band and a single mode
    one = fit_modes(omega, s, 1, band=(0.6, 1.0))
    assert len(one) == 1 and 0.6 < one.omega[0] < 1.0
    assert fit_modes(omega, s, 20).misfit < modes.misfit  # more modes fit better


def _synthetic_sea(hs: float, tp: float, seed: int, n: int, vessel=None):
    rng = np.random.default_rng(seed)
    sea = SeaState(hs, tp)
    comp = wave_components(sea, rng)
    c = comp.complex_amplitude()
    if vessel is not None:
        c = c * vessel.tip_transfer(comp.omega, sea.heading)
    z = synthesize(comp.omega, c, 0.0, DT, n)
    return z, z + NOISE * rng.standard_normal(n)


def test_estimate_spectrum_round_trip() -> None:
    hs, tp, t_rec, n_rec = 2.0, 8.0, 100.0, 64
    m0 = hs**2 / 16.0
    # The spectrum's integral is (nearly) the sample variance of the record, whose
    # relative sd over T seconds is sqrt(2 pi int S^2 dw / T) / m0 ((2 / T) int R^2 dtau,
    # with int R^2 dtau = pi int S^2 dw for a one-sided S). For this narrow JONSWAP over
    # 100 s that is 0.35 (the envelope decorrelates in ~20 s: ~5 independent values), so
    # "within 20 %" holds for only half of all 100 s records (measured: 49 % of 200
    # seeds). The mean over 64 independent records has sd 0.35 / 8 = 0.044; 3 sd = 13 %.
    w = np.linspace(0.01, 6.0, 6000)
    rel_sd = math.sqrt(2 * math.pi * np.trapezoid(jonswap(w, hs, tp) ** 2, w) / t_rec) / m0
    assert 0.3 < rel_sd < 0.4
    integrals = []
    for seed in range(n_rec):
        _, y = _synthetic_sea(hs, tp, seed=seed, n=round(t_rec / DT))
        omega, s = estimate_spectrum(y, DT, noise_std=NOISE if seed % 2 else None)
        integrals.append(np.trapezoid(s, omega))
        # the floor (2 r dt / (2 pi) = 1.3e-6 m^2 s/rad) is gone above 2 Hz
        assert np.max(s[omega > 4 * math.pi]) == 0.0
    assert omega[0] == 0.0 and omega[-1] == pytest.approx(math.pi / DT)
    assert np.mean(integrals) == pytest.approx(m0, rel=3 * rel_sd / math.sqrt(n_rec))
    # the floor estimate recovers the noise: the median of ~1500 bins above 2 Hz, each a
    # chi^2 with ~9 dof, has an sd of about 1.5 % in variance, so 5 % in std is > 6 sd
    _, y = _synthetic_sea(hs, tp, seed=5, n=round(t_rec / DT))
    assert math.sqrt(ModalPredictor.from_series(y, DT).r) == pytest.approx(NOISE, rel=0.05)


# --------------------------------------------------------------------------- headline


def _ar_block_forecast(y: np.ndarray, n_train: int, n_test: int, steps: int) -> np.ndarray:
    """Paper's AR on 10 Hz block means: forecasts of block j - 1 + steps from blocks < j."""
    blocks = y[: (y.size // 10) * 10].reshape(-1, 10).mean(axis=1)
    ar = fit_selected(blocks[:n_train], 40)
    out = np.empty(n_test)
    for i, j in enumerate(range(n_train, n_train + n_test)):
        out[i] = ar.forecast(steps)[-1]
        ar.update(blocks[j])
    return out


def _compare(z: np.ndarray, y: np.ndarray, tau: float) -> tuple[float, float, float]:
    """(modal at t + tau, modal at the AR's targets, AR) accuracies over t in [100, 600) s.

    The AR, informed up to the end of block j - 1 (sample 10 j - 1), forecasts the mean
    of block j - 1 + tau/0.1, scored at that block's centre (as the project's Fig. 4
    case does): 0.455 s after its last sample for tau = 0.5. The modal predictor is
    scored on exactly those targets from the same sample, and also at every MRU
    sample exactly tau ahead.
    """
    n_train, n_test, steps = 1000, 5000, round(tau / 0.1)
    pred = ModalPredictor.from_series(y[: 10 * n_train], DT)
    states = pred.filter(y)
    m = round(tau / DT)
    k = np.arange(10 * n_train, 10 * (n_train + n_test))
    row, _ = pred.preview_rows(tau)
    exact = _accuracy(states[k] @ row, z[k + m])
    blocks = np.arange(n_train, n_train + n_test)
    t_target = ((blocks - 1 + steps) * 10 + 4.5) * DT
    truth = np.interp(t_target, np.arange(z.size) * DT, z)
    info = 10 * blocks - 1
    row_b, _ = pred.preview_rows(t_target[0] - info[0] * DT)
    aligned = _accuracy(states[info] @ row_b, truth)
    ar = _accuracy(_ar_block_forecast(y, n_train, n_test, steps), truth)
    return exact, aligned, ar


@pytest.mark.parametrize(("hs", "tp", "floor"), [(2.0, 8.0, 0.85), (1.0, 6.5, 0.76)])
def test_headline_raw_sea(hs: float, tp: float, floor: float) -> None:
    """100 s training, 500 s test, 0.5 s ahead, on the wave elevation itself.

    Seed 0 gives modal 86.8 / 88.4 % (exact / AR-aligned) against AR 91.9 % for
    Hs 2, Tp 8 and 78.8 / 81.0 % against 85.6 % for Hs 1, Tp 6.5. Floors about 2 below.
    """
    z, y = _synthetic_sea(hs, tp, seed=0, n=61_000)
    exact, aligned, ar = _compare(z, y, 0.5)
    print(f"raw sea Hs {hs} Tp {tp}: modal {exact:.4f} / {aligned:.4f}, AR {ar:.4f}")
    assert exact > floor and aligned > floor
    assert ar > floor


@pytest.mark.xfail(strict=True, reason="on the raw synthetic sea the AR is 3-5 points better")
def test_modal_beats_ar_on_raw_sea() -> None:
    z, y = _synthetic_sea(2.0, 8.0, seed=0, n=61_000)
    _, aligned, ar = _compare(z, y, 0.5)
    assert aligned > ar


def test_headline_crane_tip(tip_vessel) -> None:
    """The same on the crane-tip motion (what AHC-Bench predicts), Hs 2, Tp 8 and Hs 1, Tp 6.5.

    Seed 0, default vessel: modal 94.7 / 95.1 % vs AR 96.9 % (Hs 2), 87.8 / 88.4 % vs
    87.7 % (Hs 1); heave-only stand-in: 96.2 / 96.7 vs 97.9 and 92.9 / 93.6 vs 94.8.
    Asserted: above 85 %, and within 3 points of the AR (a regression guard, not a win).
    """
    for hs, tp in ((2.0, 8.0), (1.0, 6.5)):
        z, y = _synthetic_sea(hs, tp, seed=0, n=61_000, vessel=tip_vessel)
        exact, aligned, ar = _compare(z, y, 0.5)
        print(f"crane tip Hs {hs} Tp {tp}: modal {exact:.4f} / {aligned:.4f}, AR {ar:.4f}")
        assert exact > 0.85 and aligned > 0.85
        assert aligned > ar - 0.03


# --------------------------------------------------------------------------- stateful use


def test_stateful_predictor_matches_filter_and_skips_nan() -> None:
    pred = ModalPredictor.from_modes(_jonswap_modes(), DT, NOISE)
    rng = np.random.default_rng(3)
    y = 0.5 * np.sin(0.8 * DT * np.arange(500)) + NOISE * rng.standard_normal(500)
    y[200] = np.nan
    y[300] = np.inf
    kal = KalmanHeavePredictor(pred)
    states = pred.filter(y)
    for k, sample in enumerate(y):
        before = kal.state
        kal.step(sample)
        np.testing.assert_allclose(kal.state, states[k], rtol=0, atol=1e-12)
        if not np.isfinite(sample):
            np.testing.assert_allclose(kal.state, pred.phi @ before, rtol=0, atol=1e-15)
    assert kal.skipped == 2 and np.all(np.isfinite(kal.state))
    # z = sum x_i, dz/dt = sum v_i at the filtered state
    pos0, vel0 = kal.predict(0.0)
    assert (pos0, vel0) == pytest.approx((kal.state[0::2].sum(), kal.state[1::2].sum()),
                                         rel=1e-12, abs=1e-15)  # sums of 10: rounding
    state = kal.state
    state[:] = 99.0  # a copy
    assert kal.state[0] != 99.0
    kal.reset()
    assert kal.skipped == 0 and not np.any(kal.state)
    # error variance grows with the horizon
    v = [pred.prediction_error_variance(h) for h in (0.0, 0.5, 1.0, 2.0)]
    assert all(a < b for a, b in zip(v, v[1:], strict=False))


def test_forecasts_are_the_free_response_of_the_modes() -> None:
    """predict(tau) against the closed-form free response of each mode (no expm).

    The forecast propagates the filtered state with the noise-free dynamics, so each mode
    follows the damped-oscillator solution of :func:`_phi_closed_form`. expm (Pade) and the
    closed form agree to ~1e-16 of |state| (1 + w_max) for |A tau| <~ 4 (modes up to
    ~1.6 rad/s, tau up to 2 s): 1e-12 leaves room. The row cache must not freeze the state:
    a horizon asked again after an update is forecast from the new state, and the rows
    stay right beyond the 64 cached horizons.
    """
    pred = ModalPredictor.from_modes(_jonswap_modes(), DT, NOISE)
    kal = KalmanHeavePredictor(pred)
    rng = np.random.default_rng(4)
    kal.reset(0.2 * rng.normal(size=pred.c.size))  # [m, m/s]
    horizons = [0.5, 0.0, 2.0, 0.5] + [0.01 * k for k in range(1, 80)] + [0.5, 2.0]
    for k, tau in enumerate(horizons):
        x = kal.state
        phi = _phi_closed_form(pred.modes, tau)
        expected = np.array([(phi @ x)[0::2].sum(), (phi @ x)[1::2].sum()])
        scale = np.sum(np.abs(x)) * (1.0 + np.max(pred.modes.omega))
        np.testing.assert_allclose(kal.predict(tau), expected, rtol=0, atol=1e-12 * scale)
        if k % 7 == 0:
            kal.step(float(rng.normal()))  # move the state between some of the calls
    # a single mode's forecast of a known state, by hand: x0 = 0.3 m, v0 = 0
    single = KalmanHeavePredictor(ModalPredictor.from_modes(_single_mode(), DT, NOISE))
    single.reset([0.3, 0.0])
    tau = 1.7
    wd = W0 * math.sqrt(1 - ZETA**2)
    x_tau = 0.3 * math.exp(-ZETA * W0 * tau) * (
        math.cos(wd * tau) + ZETA * W0 / wd * math.sin(wd * tau))
    v_tau = -0.3 * W0**2 / wd * math.exp(-ZETA * W0 * tau) * math.sin(wd * tau)
    assert single.predict(tau) == pytest.approx((x_tau, v_tau), rel=1e-12)


@pytest.mark.parametrize("tau", [0.0, 0.5, 2.0, 10.0, 60.0])
def test_single_mode_prediction_error_variance_closed_form(tau: float) -> None:
    """Var(z(t + tau) - z_hat) = row P_post row^T + Var(z) - (Phi P_inf Phi^T)_00.

    The process noise over tau is Q(tau) = P_inf - Phi P_inf Phi^T with the stationary
    P_inf = diag(s^2, w0^2 s^2) (Lyapunov; see _simulate_oscillator) and Phi in closed
    form, instead of the module's Van Loan integral. s^2 - (Phi P_inf Phi^T)_00 cancels for
    small tau: at tau = 0 the variance is c P_post c ~ 2e-4 s^2, so ~4 of the 16 digits
    are lost (5e-13 observed): 1e-10 relative. Far ahead the forecast knows nothing: the
    error variance tends to Var(z) = s^2 from below, by at most
    2 s^2 e^{-2 zeta w0 tau} / (1 - zeta^2) (|Phi_00| and w0 |Phi_01| are both below
    e^{-zeta w0 tau} / sqrt(1 - zeta^2), and 0 <= P_post <= P_inf).
    """
    modes = _single_mode()
    pred = ModalPredictor.from_modes(modes, DT, NOISE)
    phi = _phi_closed_form(modes, tau)
    p_inf = np.diag([STD**2, (W0 * STD) ** 2])
    row = phi[0]
    expected = row @ pred.p_post @ row + STD**2 - (phi @ p_inf @ phi.T)[0, 0]
    var = pred.prediction_error_variance(tau)
    assert var == pytest.approx(expected, rel=1e-10)
    bound = 2.0 * STD**2 * math.exp(-2.0 * ZETA * W0 * tau) / (1.0 - ZETA**2)
    assert STD**2 - bound <= var <= STD**2 * (1.0 + 1e-12)


def test_filter_speed() -> None:
    pred = ModalPredictor.from_modes(_jonswap_modes(), DT, NOISE)
    y = np.random.default_rng(0).standard_normal(10_000)
    pred.filter(y[:10])  # compile (or load the numba cache)
    t0 = time.perf_counter()
    pred.filter(y)
    assert time.perf_counter() - t0 < 0.5  # 100 s at 100 Hz, 10 modes (about 2 ms)


def test_import_is_light() -> None:
    code = (
        "import sys, heavecomp.predict.modal; print('scipy' in sys.modules, 'numba' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


# --------------------------------------------------------------------------- validation


def test_validation_errors() -> None:
    good = _single_mode()
    bad_sets = [
        dict(omega=[0.0], zeta=[0.1], q=[1.0]),
        dict(omega=[1.0], zeta=[0.0], q=[1.0]),
        dict(omega=[1.0], zeta=[0.1], q=[0.0]),
        dict(omega=[1.0], zeta=[0.1], q=[-1.0]),
        dict(omega=[1.0, 2.0], zeta=[0.1], q=[1.0]),
        dict(omega=[], zeta=[], q=[]),
        dict(omega=[np.nan], zeta=[0.1], q=[1.0]),
        dict(omega=[1.0], zeta=[0.1], q=[1.0], misfit=-1.0),
    ]
    for kwargs in bad_sets:
        with pytest.raises(HeavecompInputError):
            ModeSet(**kwargs)
    omega = np.linspace(0.0, 6.0, 601)
    s = jonswap(omega, 2.0, 8.0)
    for args, kwargs in [
        ((omega, s, 0), {}),
        ((omega, s, 2.5), {}),
        ((omega, np.zeros_like(s)), {}),
        ((omega, -s), {}),
        ((omega[::-1], s), {}),
        ((omega, s[:-1]), {}),
        ((omega, s), {"band": (1.0, 0.5)}),
        ((omega, s), {"overlap": 0.0}),
    ]:
        with pytest.raises(HeavecompInputError):
            fit_modes(*args, **kwargs)
    for dt, noise in [(0.0, NOISE), (-DT, NOISE), (DT, -1.0), (DT, math.nan)]:
        with pytest.raises(HeavecompInputError):
            ModalPredictor.from_modes(good, dt, noise)
    with pytest.raises(HeavecompInputError):
        ModalPredictor.from_modes("modes", DT, NOISE)  # type: ignore[arg-type]
    y = np.random.default_rng(1).standard_normal(2000)
    y[10] = np.nan
    with pytest.raises(HeavecompInputError, match="NaN"):
        ModalPredictor.from_series(y, DT)
    with pytest.raises(HeavecompInputError):
        ModalPredictor.from_series(np.zeros(2000), DT, noise_std=NOISE)  # no energy
    with pytest.raises(HeavecompInputError):
        estimate_spectrum(np.ones(4), DT)
    pred = ModalPredictor.from_modes(good, DT, NOISE)
    with pytest.raises(HeavecompInputError):
        pred.preview_rows(-0.1)
    with pytest.raises(HeavecompInputError):
        pred.filter(np.zeros((3, 2)))
    with pytest.raises(HeavecompInputError):
        pred.filter(np.zeros(3), x0=np.zeros(3))
    with pytest.raises(HeavecompInputError):
        KalmanHeavePredictor(good)  # type: ignore[arg-type]
    kal = KalmanHeavePredictor(pred)
    with pytest.raises(HeavecompInputError):
        kal.reset(np.zeros(5))
    with pytest.raises(HeavecompInputError):
        kal.step("x")  # type: ignore[arg-type]
    with pytest.raises(HeavecompInputError):
        kal.predict(math.inf)
    with pytest.raises(AttributeError):
        pred.dt = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        good.omega[0] = 2.0  # read-only
