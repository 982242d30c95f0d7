"""Forward-backward RLS-AR with forgetting (``ar-fb-rls``): numerics against references."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import lfilter

from heavecomp._validation import HeavecompInputError
from heavecomp.predict import RecursiveAR, fit_ar
from heavecomp.predict.forward_backward import ForwardBackwardAR, fb_design
from heavecomp.predict.rolling import (
    DEFAULT_PREDICTOR,
    PREDICTORS,
    ARPredictor,
    ForwardBackwardARPredictor,
    Predictor,
    horizon_steps,
)


def _series(n: int, seed: int) -> np.ndarray:
    """A noisy narrow-band 'sea': AR(4) with poles 0.97 e^{+-0.5i}, 0.9 e^{+-0.9i}, plus noise."""
    rng = np.random.default_rng(seed)
    poly = np.real(np.poly([0.97 * np.exp(0.5j), 0.97 * np.exp(-0.5j),
                            0.9 * np.exp(0.9j), 0.9 * np.exp(-0.9j)]))
    x = lfilter([1.0], poly, rng.standard_normal(n + 300))[300:]
    return 0.1 * x + 0.02 * rng.standard_normal(n)


def _reference_wls(x: np.ndarray, p: int, lam: float, backward: bool):
    """Independent reference: the weighted system written out row by row, numpy lstsq.

    For each k = p+1..N (1-based) the forward equation x(k) = sum_j a_j x(k-j) and the
    backward equation x(k-p) = sum_j a_j x(k-p+j), both with weight lam^(N-k).
    """
    n = len(x)
    rows, rhs, wts = [], [], []
    for k in range(p, n):  # 0-based index of x(k)
        w = lam ** (n - 1 - k)
        rows.append([x[k - j] for j in range(1, p + 1)])
        rhs.append(x[k])
        wts.append(w)
        if backward:
            rows.append([x[k - p + j] for j in range(1, p + 1)])
            rhs.append(x[k - p])
            wts.append(w)
    a_mat, b_vec, sw = np.array(rows), np.array(rhs), np.sqrt(np.array(wts))
    coef = np.linalg.lstsq(a_mat * sw[:, None], b_vec * sw, rcond=None)[0]
    info = (a_mat * sw[:, None]).T @ (a_mat * sw[:, None])
    return coef, np.linalg.inv(info)


# --- batch fit ---------------------------------------------------------------
def test_design_rows_match_the_written_out_system() -> None:
    x = _series(60, seed=1)
    p, lam = 5, 0.97
    phi, target, weight = fb_design(x, p, lam)
    m = len(x) - p
    assert phi.shape == (2 * m, p) and target.shape == weight.shape == (2 * m,)
    for i, k in enumerate(range(p, len(x))):
        np.testing.assert_array_equal(phi[i], x[k - 1 : k - p - 1 if k > p else None : -1])
        np.testing.assert_array_equal(phi[m + i], x[k - p + 1 : k + 1])
        assert target[i] == x[k] and target[m + i] == x[k - p]
        assert weight[i] == weight[m + i] == pytest.approx(lam ** (len(x) - 1 - k), rel=1e-14)
    phi_f, target_f, _ = fb_design(x, p, lam, backward=False)
    np.testing.assert_array_equal(phi_f, phi[:m])
    np.testing.assert_array_equal(target_f, target[:m])


@pytest.mark.parametrize(("p", "lam", "backward"),
                         [(3, 1.0, True), (8, 0.99, True), (20, 0.995, True), (8, 0.98, False)])
def test_batch_fit_equals_weighted_lstsq(p: int, lam: float, backward: bool) -> None:
    x = _series(300, seed=2)
    model = ForwardBackwardAR.from_batch(x, p, lam, backward)
    coef, cov = _reference_wls(x, p, lam, backward)
    np.testing.assert_allclose(model.coefficients, coef, rtol=0, atol=1e-8)
    np.testing.assert_allclose(model.covariance, cov, rtol=1e-7, atol=0)
    np.testing.assert_array_equal(model.history, x[: -p - 1 : -1])
    assert model.order == p and model.forgetting == lam and model.backward is backward
    assert model.n_samples == x.size


def test_forward_only_without_forgetting_is_the_papers_fit() -> None:
    x = _series(250, seed=3)
    model = ForwardBackwardAR.from_batch(x, 12, 1.0, backward=False)
    paper = RecursiveAR.from_batch(x, 12)
    np.testing.assert_allclose(model.coefficients, fit_ar(x, 12), rtol=0, atol=1e-10)
    np.testing.assert_allclose(model.covariance, paper.covariance, rtol=1e-9, atol=0)


def test_forward_backward_fit_is_time_reversal_symmetric() -> None:
    """The forward rows of reversed data are the backward rows of the data, and vice versa."""
    x = _series(200, seed=4)
    a = ForwardBackwardAR.from_batch(x, 10).coefficients
    np.testing.assert_allclose(ForwardBackwardAR.from_batch(x[::-1], 10).coefficients, a,
                               rtol=0, atol=1e-10)


# --- recursion ---------------------------------------------------------------
@pytest.mark.parametrize(("p", "lam", "backward"),
                         [(6, 1.0, True), (6, 0.99, True), (30, 0.998, True), (6, 0.97, False)])
def test_recursive_updates_equal_weighted_lstsq_on_all_data(p: int, lam: float,
                                                            backward: bool) -> None:
    """Batch on x[:m], then RLS on x[m:], equals the weighted fit on all of x (1e-8)."""
    x = _series(900, seed=5)
    m = 150
    model = ForwardBackwardAR.from_batch(x[:m], p, lam, backward)
    for v in x[m:]:
        model.update(float(v))
    coef, cov = _reference_wls(x, p, lam, backward)
    np.testing.assert_allclose(model.coefficients, coef, rtol=0, atol=1e-8)
    np.testing.assert_allclose(model.covariance, cov, rtol=1e-6, atol=0)
    np.testing.assert_array_equal(model.history, x[: -p - 1 : -1])
    assert model.n_samples == x.size


def test_forward_only_recursion_matches_the_papers_rls() -> None:
    """From the same state, the forward-only recursion is the paper's RLS with forgetting.

    (The batch fits differ for lambda < 1: ours weights the training window too.)
    """
    x = _series(600, seed=6)
    paper = RecursiveAR.from_batch(x[:100], 9, forgetting=0.99)
    ours = ForwardBackwardAR(paper.coefficients, paper.covariance, paper.history, 0.99,
                             backward=False)
    for v in x[100:]:
        assert ours.update(float(v)) == pytest.approx(paper.update(float(v)), abs=1e-12)
    np.testing.assert_allclose(ours.coefficients, paper.coefficients, rtol=0, atol=1e-12)


def test_update_returns_the_a_priori_error_and_forecast_iterates() -> None:
    x = _series(400, seed=7)
    model = ForwardBackwardAR.from_batch(x[:300], 7, 0.995)
    a, hist = model.coefficients, model.history
    assert model.update(float(x[300])) == pytest.approx(x[300] - a @ hist, abs=1e-14)
    a, hist = model.coefficients, model.history
    buf = list(hist[::-1])  # oldest first
    for _ in range(6):
        buf.append(float(a @ np.array(buf[: -len(a) - 1 : -1])))
    np.testing.assert_allclose(model.forecast(6), buf[-6:], rtol=0, atol=1e-13)
    twin = model.copy()
    twin.update(0.3)
    assert model.n_samples + 1 == twin.n_samples
    assert not np.allclose(model.coefficients, twin.coefficients)
    assert "backward=True" in repr(model)


def test_input_errors() -> None:
    x = _series(50, seed=8)
    with pytest.raises(HeavecompInputError, match="2\\*order"):
        ForwardBackwardAR.from_batch(x, 26)
    with pytest.raises(HeavecompInputError, match="forgetting"):
        ForwardBackwardAR.from_batch(x, 3, forgetting=0.0)
    with pytest.raises(HeavecompInputError, match="singular"):
        ForwardBackwardAR.from_batch(np.sin(0.3 * np.arange(200)), 5)
    with pytest.raises(HeavecompInputError, match="sample"):
        ForwardBackwardAR.from_batch(x, 3).update(math.nan)
    with pytest.raises(HeavecompInputError, match="steps"):
        ForwardBackwardAR.from_batch(x, 3).forecast(0)
    with pytest.raises(HeavecompInputError, match="order"):
        ForwardBackwardARPredictor(0)
    with pytest.raises(HeavecompInputError, match="memory"):
        ForwardBackwardARPredictor(memory_s=-1.0)


# --- the rolling predictor -----------------------------------------------------
def test_predictor_is_registered_as_the_default() -> None:
    assert DEFAULT_PREDICTOR == "ar-fb-rls"
    assert PREDICTORS["ar-fb-rls"] is ForwardBackwardARPredictor
    assert "recommended" not in PREDICTORS  # a controller's name, no longer a predictor's
    pred = ForwardBackwardARPredictor()
    assert isinstance(pred, Predictor) and pred.order == 0
    assert pred.forgetting(0.4) == pytest.approx(math.exp(-0.4 / 300.0), rel=1e-15)
    assert ForwardBackwardARPredictor(memory_s=None).forgetting(0.4) == 1.0


def test_predictor_caps_the_order_and_steps_down_when_singular() -> None:
    pred = ForwardBackwardARPredictor()
    pred.train(_series(60, seed=9), 0.5)
    assert pred.order == 30  # N // 2
    t = 0.1 * np.arange(1000)
    sine = np.sin(2 * np.pi * t / 8.0)
    pred.train(sine, 0.1)  # noise-free: singular above order 2
    assert 1 <= pred.order <= 2
    truth = np.sin(2 * np.pi * (t[-1] + 0.5) / 8.0)
    assert pred.forecast(5) == pytest.approx(truth, abs=1e-8)


def test_predictor_equals_the_model_it_wraps() -> None:
    x = _series(500, seed=10)
    dt = 0.4
    pred = ForwardBackwardARPredictor(order=12, memory_s=60.0)
    pred.train(x[:250], dt)
    model = ForwardBackwardAR.from_batch(x[:250], 12, math.exp(-dt / 60.0))
    for v in x[250:]:
        pred.update(float(v))
        model.update(float(v))
    for h in (1, 3, 5):
        assert pred.forecast(h) == model.forecast(h)[-1]


def test_not_worse_than_the_papers_ar_on_crane_tip_motion(tip_vessel) -> None:
    """AHC-Bench S2, seed 0: 10 Hz block means of the 100 Hz MRU, 0.5 s ahead.

    Trained on the 100 s before compensation starts, then updated on every block mean
    (no re-training); scored against the block mean of the true motion from 120 s on.
    """
    from heavecomp.scenarios import AHC_BENCH, bench_scenario
    from heavecomp.simulation.setup import prepare

    sc = bench_scenario(AHC_BENCH.cases[1], "displacement", 0, vessel=tip_vessel)
    m = prepare(sc, "pid-smith").motion
    d, dt = 10, m.dt * 10
    nb = m.z_meas.size // d
    y = m.z_meas[: nb * d].reshape(nb, d).mean(1)
    truth = m.z[: nb * d].reshape(nb, d).mean(1)
    h, n0 = horizon_steps(0.5, dt), 1000
    acc = {}
    for name, pred in (("ar", ARPredictor()), ("ours", ForwardBackwardARPredictor())):
        pred.train(y[:n0], dt)
        f = []
        for b in range(n0 - 1, nb - h):
            if b >= n0:
                pred.update(float(y[b]))
            f.append(pred.forecast(h))
        tr = truth[n0 - 1 + h : nb]
        keep = (np.arange(n0 - 1, nb - h) + h) * dt >= 120.0
        err = np.abs(np.array(f) - tr)[keep]
        acc[name] = 1.0 - err.sum() / np.abs(tr[keep]).sum()
    assert acc["ours"] >= acc["ar"], acc
