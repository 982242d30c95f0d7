"""The controller's AR predictor never trains an unstable model (issue 17, a live flake).

After 2 s of training (20 samples at 10 Hz) AIC picked order 10 and least squares fitted
a model with roots far outside the unit circle: its forecast 0.6 s ahead was 6e5 m, and
the self-check declared a state fault on the first periods (`live` test_training_gap...,
seen in a quiet CI run and offline at S4 seed 28, t_on 2 s). A heave signal is
stationary, so the trained model's roots must lie inside (or within 1 % of) the unit
circle: the order steps down until they do, as it does for a singular regressor matrix.
"""

from __future__ import annotations

import numpy as np

from heavecomp.control.reference import AR_MAX_ROOT, ARHeavePredictor, _ar_root_modulus
from heavecomp.predict import fit_selected
from heavecomp.scenarios import AHC_BENCH, bench_scenario
from heavecomp.simulation import prepare, simulate

S4 = AHC_BENCH.cases[3]


def test_root_modulus_of_known_polynomials() -> None:
    # x_t = 2 r cos(w) x_{t-1} - r^2 x_{t-2}: a damped oscillation with roots of modulus r
    for r in (0.5, 0.99, 1.2):
        a = np.array([2.0 * r * np.cos(0.3), -r * r])
        assert abs(_ar_root_modulus(a) - r) < 1e-12
    assert _ar_root_modulus(np.array([0.5])) == 0.5


def test_a_short_training_gives_a_stable_model() -> None:
    sc = bench_scenario(S4, "displacement", 28, t_on=2.0, t_metric=3.0, t_end=7.0)
    setup = prepare(sc, "pid-smith-ar")
    blocks = setup.motion.z_meas[:200].reshape(-1, 10).mean(axis=1)  # the 10 Hz AR data
    free = fit_selected(blocks, 40)  # the plain AIC + least squares fit
    assert _ar_root_modulus(free.coefficients) > 10.0  # explodes: the defect
    ar = ARHeavePredictor(0.01)
    for k, z in enumerate(setup.motion.z_meas[:200]):
        ar.collect(k, float(z))
    ar.train()
    assert ar.model.order < free.order
    assert _ar_root_modulus(ar.model.coefficients) <= AR_MAX_ROOT
    assert np.max(np.abs(ar.forecasts)) < 5.0  # metres: a forecast, not an explosion


def test_the_short_training_run_has_no_fault() -> None:
    sc = bench_scenario(S4, "displacement", 28, t_on=2.0, t_metric=3.0, t_end=7.0)
    m = simulate(sc, "pid-smith-ar", information_limit=False).metrics
    assert m.faults == 0
