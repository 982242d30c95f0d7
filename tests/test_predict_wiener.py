"""The optimal linear (Wiener) predictor, heavecomp.predict.wiener."""

from __future__ import annotations

import numpy as np
import pytest

from heavecomp.predict.modal import ModalPredictor, ModeSet
from heavecomp.predict.wiener import WienerPredictor, autocovariance


def test_autocovariance_of_a_single_mode_closed_form() -> None:
    # damped oscillator: R(s) = Var e^{-zeta w0 s} (cos(wd s) + zeta w0 / wd sin(wd s))
    w0, zeta = 0.8, 0.1
    modes = ModeSet(np.array([w0]), np.array([zeta]), np.array([1.0]))
    omega = np.linspace(1e-4, 40.0, 400_000)
    lags = np.linspace(0.0, 30.0, 61)
    r = autocovariance(omega, modes.density(omega), lags)
    wd = w0 * np.sqrt(1 - zeta**2)
    closed = modes.variance() * np.exp(-zeta * w0 * lags) * (
        np.cos(wd * lags) + zeta * w0 / wd * np.sin(wd * lags)
    )
    # the omega^-4 tail beyond 40 rad/s and the grid carry < 1e-4 of the variance
    np.testing.assert_allclose(r, closed, rtol=0, atol=2e-4 * modes.variance())


@pytest.mark.parametrize("derivative", [0, 1])
@pytest.mark.parametrize("lag0", [0.0, 0.637])
def test_chirp_z_autocovariance_equals_the_direct_sum(derivative: int, lag0: float) -> None:
    # uniform grids take the chirp-z route; the direct cosine sum is the reference.
    # 1e-9 of the largest value: the chirp's phase reaches ~5e2 rad, so its rounding
    # is ~1e-13 per term, summed over 6000 terms
    from heavecomp.predict.wiener import _autocovariance_direct

    omega = np.linspace(0.01, 6.0, 6000)
    s = omega**-5 * np.exp(-1.25 * (0.6 / omega) ** 4)  # a Pierson-Moskowitz shape
    lags = lag0 + np.arange(3000) * 0.01
    fast = autocovariance(omega, s, lags, derivative)
    direct = _autocovariance_direct(omega, s * np.gradient(omega), lags, derivative)
    np.testing.assert_allclose(fast, direct, rtol=0, atol=1e-9 * np.max(np.abs(direct)))
    # and the closed form of a damped mode on the fast route, R and R'
    w0, zeta = 0.8, 0.1
    modes = ModeSet(np.array([w0]), np.array([zeta]), np.array([1.0]))
    omega = np.linspace(1e-4, 40.0, 400_000)
    lags = np.linspace(0.0, 30.0, 301)
    r = autocovariance(omega, modes.density(omega), lags, derivative)
    wd = w0 * np.sqrt(1 - zeta**2)
    a = zeta * w0
    if derivative == 0:
        closed = np.exp(-a * lags) * (np.cos(wd * lags) + a / wd * np.sin(wd * lags))
    else:  # d/ds of the above: -(a^2 + wd^2) / wd e^{-a s} sin(wd s)
        closed = -(a**2 + wd**2) / wd * np.exp(-a * lags) * np.sin(wd * lags)
    # the omega^-4 tail beyond 40 rad/s and the grid: measured 8e-6 of the variance for
    # both, asserted at 5e-5
    np.testing.assert_allclose(r, modes.variance() * closed, rtol=0,
                               atol=5e-5 * modes.variance())


@pytest.mark.parametrize("horizon", [0.5, 1.0])
def test_wiener_equals_the_kalman_bound_for_a_single_mode(horizon: float) -> None:
    # two independent routes to the same optimum for a Gauss-Markov process: the
    # Wiener-Hopf equations (Toeplitz, 60 s memory >> 1/(zeta w0) = 12.5 s) and the
    # Kalman filter's steady-state prediction error (Riccati, infinite memory)
    w0, zeta, dt, noise = 0.8, 0.1, 0.05, 0.05
    modes = ModeSet(np.array([w0]), np.array([zeta]), np.array([4 * zeta * w0**3 * 0.25]))
    omega = np.linspace(1e-4, 40.0, 200_000)
    wp = WienerPredictor.from_spectrum(omega, modes.density(omega), dt, noise, horizon, 60.0)
    kf = ModalPredictor.from_modes(modes, dt, noise).prediction_error_variance(horizon)
    assert wp.variance == pytest.approx(modes.variance(), rel=1e-3)
    # memory truncation e^{-zeta w0 60 s} ~ 1e-2 of the correlation, grid 1e-4: 2 %
    assert wp.error_variance == pytest.approx(kf, rel=0.02)
    assert wp.error_variance < 0.5 * wp.variance  # and it does predict


def test_wiener_error_is_what_it_promises_on_a_synthetic_crane_tip(tip_vessel) -> None:
    from heavecomp.scenarios import AHC_BENCH, bench_scenario
    from heavecomp.simulation.setup import prepare
    from heavecomp.simulation.signals import tip_spectrum

    sc = bench_scenario(AHC_BENCH.cases[3], "displacement", 0, vessel=tip_vessel)
    motion = prepare(sc, "pid-smith").motion
    omega = np.linspace(0.01, 6.0, 6000)
    wp = WienerPredictor.from_spectrum(
        omega, tip_spectrum(sc.sea, sc.system.vessel, omega), sc.system.dt,
        sc.system.mru.noise_std, 0.5
    )
    pz, pv = wp.apply(motion.z_meas)
    k = slice(12000, 69000)
    err = pz[k] - motion.z[k.start + 50 : k.stop + 50]
    # 570 s of a motion with ~5 s correlation time: ~110 independent samples, so the
    # sample std scatters by ~7 % (1 sigma); 15 % is two sigma
    assert np.std(err) == pytest.approx(np.sqrt(wp.error_variance), rel=0.15)
    # and it beats persistence by far
    persist = motion.z_meas[k] - motion.z[k.start + 50 : k.stop + 50]
    assert np.std(err) < 0.2 * np.std(persist)
