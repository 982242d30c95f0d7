"""Tests of heavecomp.predict: AR(p) fit, AIC order selection, RLS, forecasts (eq. 15-28)."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from scipy.signal import lfilter
from statsmodels.tsa.ar_model import AutoReg, ar_select_order

from heavecomp._validation import HeavecompInputError
from heavecomp.predict import RecursiveAR, aic, fit_ar, fit_selected, select_order
from heavecomp.predict import _kernels as kernels
from heavecomp.predict.ar import _aic_path, _statsmodels_aic_path

# AR(4) with poles 0.95 e^{+-0.3i}, 0.9 e^{+-1.0i}: strong, stable coefficients.
_AR4_POLY = np.real(np.poly([0.95 * np.exp(0.3j), 0.95 * np.exp(-0.3j),
                             0.9 * np.exp(1.0j), 0.9 * np.exp(-1.0j)]))  # fmt: skip
_AR3 = np.array([0.9, -0.5, 0.2])


def _simulate_ar(coef: np.ndarray, n: int, seed: int, burn: int = 500) -> np.ndarray:
    rng = np.random.default_rng(seed)
    e = rng.standard_normal(n + burn)
    return lfilter([1.0], np.r_[1.0, -np.asarray(coef)], e)[burn:]


def _sinusoids(n: int, seed: int, noise: float = 0.05) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = 0.1 * np.arange(n)  # dt = 0.1 s
    x = 0.8 * np.sin(0.55 * t + 0.3) + 0.5 * np.sin(0.9 * t + 1.1) + 0.2 * np.sin(1.4 * t)
    return x + noise * rng.standard_normal(n)


def _direct_aic(x: np.ndarray, p: int) -> float:
    """Eq. (16)-(18), (26)-(27) written out by hand."""
    n = len(x)
    big_x = np.array([x[k] for k in range(p, n)])  # x(p+1)..x(N)
    phi = np.array([[x[k - j] for j in range(1, p + 1)] for k in range(p, n)])
    a = np.linalg.lstsq(phi, big_x, rcond=None)[0]
    s_p = float(np.sum((big_x - phi @ a) ** 2))
    return float(np.log(s_p / n) + 2 * p / n)


def _rls_reference(a, P, phi, x_new, lam):
    """Plain numpy eq. (24)-(25) with forgetting."""
    m = P @ phi / (lam + phi @ P @ phi)
    a_new = a + m * (x_new - phi @ a)
    p_new = (P - np.outer(m, phi @ P)) / lam
    return a_new, 0.5 * (p_new + p_new.T)


# --------------------------------------------------------------------------- fit_ar / aic


@pytest.mark.parametrize("order", [1, 3, 5, 8])
def test_fit_ar_matches_statsmodels_on_ar3(order: int) -> None:
    x = _simulate_ar(_AR3, 800, seed=1)
    ref = AutoReg(x, lags=order, trend="n").fit().params
    np.testing.assert_allclose(fit_ar(x, order), ref, rtol=0, atol=1e-8)


@pytest.mark.parametrize("order", [2, 4, 10, 20])
def test_fit_ar_matches_statsmodels_on_noisy_sinusoids(order: int) -> None:
    x = _sinusoids(1200, seed=2)
    ref = AutoReg(x, lags=order, trend="n").fit().params
    np.testing.assert_allclose(fit_ar(x, order), ref, rtol=0, atol=1e-8)


def test_fit_ar_recovers_true_coefficients() -> None:
    x = _simulate_ar(_AR3, 20000, seed=3)
    np.testing.assert_allclose(fit_ar(x, 3), _AR3, atol=0.03)


@pytest.mark.parametrize("order", [1, 2, 4, 7, 15])
def test_aic_matches_direct_formula(order: int) -> None:
    for x in (_simulate_ar(_AR3, 300, seed=4), _sinusoids(300, seed=5)):
        assert aic(x, order) == pytest.approx(_direct_aic(x, order), rel=0, abs=1e-12)


def test_aic_path_equals_aic_and_select_order_is_its_argmin() -> None:
    smooth = lfilter([1.0], _AR4_POLY, np.random.default_rng(6).standard_normal(1500))[500:]
    smooth = np.cumsum(np.cumsum(smooth))  # very smooth, ill-conditioned designs
    smooth -= smooth.mean()
    for x in (_simulate_ar(_AR3, 1000, seed=7), _sinusoids(1000, seed=8), smooth):
        direct = np.array([aic(x, p) for p in range(1, 41)])
        fast = _aic_path(x, 40)
        np.testing.assert_allclose(fast, direct, rtol=0, atol=1e-9)
        assert select_order(x, 40) == int(np.argmin(direct)) + 1


def test_select_order_edge_n_equals_2p() -> None:
    x = _simulate_ar(_AR3, 12, seed=9)
    direct = np.array([aic(x, p) for p in range(1, 6)])
    np.testing.assert_allclose(_aic_path(x, 6)[:5], direct, rtol=0, atol=1e-9)
    assert 1 <= select_order(x, 6) <= 6


def test_select_order_ar4() -> None:
    # Eq. (27) as printed divides the N - p residuals by N, so ln(S_p/N) falls by about
    # 2/N per extra order even for a white residual: the 2p/N penalty is cancelled and
    # I(p) beyond the true order is a zero-drift random walk (in 2000 seeds, max_order
    # 10 selects 4 in ~30 %, and 5..10 about evenly). What it does guarantee: it never
    # under-fits a strong AR(4), and I(4) is within the noise band of the minimum.
    n = 5000
    for seed in range(10):
        x = lfilter([1.0], _AR4_POLY, np.random.default_rng(100 + seed).standard_normal(n + 500))
        x = x[500:]
        crit = np.array([aic(x, p) for p in range(1, 11)])
        p_sel = select_order(x, 10)
        assert p_sel == int(np.argmin(crit)) + 1
        assert p_sel >= 4
        assert n * (crit[2] - crit[3]) > 1000.0  # order 3 is far worse than order 4
        assert n * (crit[3] - crit.min()) < 30.0  # 99.9th percentile over seeds is ~23
    np.testing.assert_allclose(fit_ar(x, 4), -_AR4_POLY[1:], atol=0.03)


def test_select_order_vs_statsmodels() -> None:
    x = _simulate_ar(_AR3, 1000, seed=11)
    ours = select_order(x, 40)
    res = ar_select_order(x, maxlag=40, ic="aic", trend="n", glob=False)
    theirs = len(res.ar_lags) if res.ar_lags is not None else 0
    # statsmodels fits every order on the common N - 40 rows and its AIC uses N - 40,
    # so the orders need not agree; the per-order fits must.
    assert ours >= 3 and theirs >= 3
    for p in {ours, theirs}:
        ref = AutoReg(x, lags=p, trend="n").fit().params
        np.testing.assert_allclose(fit_ar(x, p), ref, rtol=0, atol=1e-8)


def test_callers_array_not_modified() -> None:
    x = _simulate_ar(_AR3, 400, seed=12)
    x.flags.writeable = False  # any in-place write would raise
    fit_ar(x, 3)
    aic(x, 3)
    select_order(x, 10)
    model = RecursiveAR.from_batch(x, 3)
    model.update(0.1)
    a0 = np.array([0.5, 0.1])
    p0 = np.eye(2)
    h0 = np.array([1.0, 2.0])
    m = RecursiveAR(a0, p0, h0)
    m.update(3.0)
    np.testing.assert_array_equal(a0, [0.5, 0.1])
    np.testing.assert_array_equal(p0, np.eye(2))
    np.testing.assert_array_equal(h0, [1.0, 2.0])


# --------------------------------------------------------------------------- RecursiveAR


def test_rls_with_forgetting_one_reproduces_batch_fit() -> None:
    x = _simulate_ar(_AR3, 1500, seed=13)
    n0, p = 100, 3
    model = RecursiveAR.from_batch(x[:n0], p)
    for sample in x[n0:]:
        model.update(sample)
    np.testing.assert_allclose(model.coefficients, fit_ar(x, p), rtol=0, atol=1e-8)
    phi = np.column_stack([x[p - j : len(x) - j] for j in range(1, p + 1)])
    np.testing.assert_allclose(model.covariance, np.linalg.inv(phi.T @ phi), rtol=1e-8)
    np.testing.assert_array_equal(model.history, x[::-1][:p])
    assert model.n_samples == len(x)
    assert model.order == p and model.forgetting == 1.0


def test_from_batch_covariance_is_inverse_gram() -> None:
    x = _sinusoids(500, seed=14)
    model = RecursiveAR.from_batch(x, 6)
    phi = np.column_stack([x[6 - j : 500 - j] for j in range(1, 7)])
    np.testing.assert_allclose(model.covariance @ (phi.T @ phi), np.eye(6), atol=1e-8)
    np.testing.assert_allclose(model.coefficients, fit_ar(x, 6), rtol=0, atol=1e-12)


def test_ar2_on_pure_sinusoid_is_exact_and_forecast_continues_it() -> None:
    w, dt, n = 0.7, 0.1, 400  # rad/s, s
    k = np.arange(n + 200)
    x_all = np.sin(w * k * dt)
    x = x_all[:n]
    a = fit_ar(x, 2)
    np.testing.assert_allclose(a, [2 * np.cos(w * dt), -1.0], rtol=0, atol=1e-10)
    model = RecursiveAR.from_batch(x, 2)
    np.testing.assert_allclose(model.forecast(200), x_all[n:], rtol=0, atol=1e-8)


def test_forecast_one_step_and_manual_recursion() -> None:
    rng = np.random.default_rng(15)
    a = np.array([0.6, -0.2, 0.1, 0.05])
    hist = rng.standard_normal(4)
    model = RecursiveAR(a, np.eye(4), hist)
    assert model.forecast(1)[0] == pytest.approx(float(a @ hist), rel=1e-14)
    vals = list(hist[::-1])  # oldest .. newest
    expected = []
    for _ in range(25):
        nxt = sum(a[j] * vals[-1 - j] for j in range(4))
        expected.append(nxt)
        vals.append(nxt)
    np.testing.assert_allclose(model.forecast(25), expected, rtol=1e-13, atol=1e-15)
    np.testing.assert_array_equal(model.history, hist)  # forecasting does not move state


def test_forgetting_tracks_a_coefficient_change_faster() -> None:
    rng = np.random.default_rng(16)
    before, after = np.array([1.5, -0.8]), np.array([0.4, -0.6])
    e = rng.standard_normal(4000)
    x = np.empty_like(e)
    x[:2] = e[:2]
    for k in range(2, len(e)):
        coef = before if k < 2000 else after
        x[k] = coef[0] * x[k - 1] + coef[1] * x[k - 2] + e[k]
    plain = RecursiveAR.from_batch(x[:500], 2, forgetting=1.0)
    forget = RecursiveAR.from_batch(x[:500], 2, forgetting=0.98)
    for sample in x[500:2600]:  # 600 samples after the change
        plain.update(sample)
        forget.update(sample)
    err_plain = np.linalg.norm(plain.coefficients - after)
    err_forget = np.linalg.norm(forget.coefficients - after)
    assert err_forget < 0.1
    assert err_forget < 0.25 * err_plain


def test_copy_is_independent() -> None:
    model = RecursiveAR.from_batch(_simulate_ar(_AR3, 300, seed=17), 3, forgetting=0.99)
    twin = model.copy()
    model.update(1.0)
    assert twin.n_samples == 300 and model.n_samples == 301
    assert not np.array_equal(twin.history, model.history)
    assert twin.forgetting == 0.99
    assert "RecursiveAR(order=3" in repr(twin)


# --------------------------------------------------------------------------- njit twins


@pytest.mark.parametrize("lam", [1.0, 0.95])
def test_rls_kernel_matches_numpy_reference(lam: float) -> None:
    rng = np.random.default_rng(18)
    x = _simulate_ar(_AR3, 200, seed=19)
    p = 3
    model = RecursiveAR.from_batch(x[:100], p, forgetting=lam)
    a, P, hist = model.coefficients, model.covariance, model.history
    a_ref, p_ref = a.copy(), P.copy()
    for sample in x[100:] + 0.1 * rng.standard_normal(100):
        phi = hist.copy()
        expected_err = sample - phi @ a_ref
        a_ref, p_ref = _rls_reference(a_ref, p_ref, phi, sample, lam)
        err = kernels.rls_update(a, P, hist, sample, lam)
        assert err == pytest.approx(expected_err, rel=1e-12, abs=1e-12)
        np.testing.assert_allclose(a, a_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(P, p_ref, rtol=1e-12, atol=1e-12 * np.abs(p_ref).max())
        np.testing.assert_array_equal(hist, np.r_[sample, phi[:-1]])
        model.update(sample)  # the class uses the same kernel
    np.testing.assert_array_equal(model.coefficients, a)
    np.testing.assert_array_equal(model.covariance, P)


def test_forecast_kernel_is_the_companion_matrix_power() -> None:
    """x_hat(k+l) = e_1^T C^l h, C the AR companion matrix, h the history (newest first).

    Another formulation of the recursion (the kernel substitutes earlier forecasts; this
    multiplies a state vector). The model's poles are inside the unit circle, so both
    sums stay O(|h|) and round alike to ~1e-15 |h| per step: 1e-12 |h| over 30 steps.
    The kernel writes only out[:steps], and RecursiveAR.forecast returns the same numbers.
    """
    model = RecursiveAR.from_batch(_sinusoids(400, seed=20), 8)
    a, hist = model.coefficients, model.history
    comp = np.zeros((8, 8))
    comp[0] = a
    comp[1:, :-1] = np.eye(7)
    assert np.max(np.abs(np.linalg.eigvals(comp))) < 1.0
    state, expected = hist.copy(), []
    for _ in range(30):
        state = comp @ state
        expected.append(state[0])
    out = np.full(40, np.nan)
    kernels.ar_forecast(a, hist, 30, out)
    np.testing.assert_allclose(out[:30], expected, rtol=0, atol=1e-12 * np.max(np.abs(hist)))
    assert np.all(np.isnan(out[30:]))
    np.testing.assert_array_equal(model.forecast(30), out[:30])


def test_import_does_not_load_numba() -> None:
    code = (
        "import sys, numpy as np, heavecomp.predict as hp; "
        "hp.fit_ar(np.sin(np.arange(50.0)), 2); hp.select_order(np.arange(50.0) % 7, 5); "
        "assert 'numba' not in sys.modules, 'numba imported'"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    subprocess.run([sys.executable, "-c", code], check=True, env=env, timeout=60)


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda x: fit_ar(x, 0), "order"),
        (lambda x: fit_ar(x, 2.5), "order"),
        (lambda x: fit_ar(x, True), "order"),
        (lambda x: fit_ar(x[:5], 3), "len\\(x\\)"),
        (lambda x: aic(x, 0), "order"),
        (lambda x: aic(x[:9], 5), "len\\(x\\)"),
        (lambda x: select_order(x, 0), "max_order"),
        (lambda x: select_order(x[:20], 11), "max_order"),
        (lambda x: fit_ar(np.r_[x[:10], np.nan, x[10:]], 2), "x contains 1 NaN"),
        (lambda x: select_order(np.r_[x, np.inf], 2), "x contains"),
        (lambda x: fit_ar(x.reshape(2, -1), 2), "1-D"),
        (lambda x: RecursiveAR.from_batch(x, 2, forgetting=0.0), "forgetting"),
        (lambda x: RecursiveAR.from_batch(x, 2, forgetting=1.5), "forgetting"),
        (lambda x: RecursiveAR.from_batch(x, 0), "order"),
        (lambda x: RecursiveAR.from_batch(x[:3], 2), "len\\(x\\)"),
        (lambda x: RecursiveAR.from_batch(np.sin(0.3 * np.arange(100.0)), 4), "singular"),
        (lambda x: RecursiveAR.from_batch(x, 2).update(np.nan), "sample"),
        (lambda x: RecursiveAR.from_batch(x, 2).forecast(0), "steps"),
        (lambda x: RecursiveAR([0.5], np.eye(2), [1.0]), "covariance"),
    ],
)
def test_bad_input_raises(call, match: str) -> None:
    x = _simulate_ar(_AR3, 100, seed=21)
    with pytest.raises(HeavecompInputError, match=match) as info:
        call(x)
    assert "\n" not in str(info.value)


# --------------------------------------------------------------------------- criterion


def _statsmodels_order(x: np.ndarray, maxlag: int):
    res = ar_select_order(x, maxlag=maxlag, ic="aic", trend="n")
    return (0 if res.ar_lags is None else len(res.ar_lags)), res


def _statsmodels_aics(res, maxlag: int) -> np.ndarray:
    keys = [tuple(range(1, k + 1)) if k else 0 for k in range(maxlag + 1)]
    return np.array([float(np.squeeze(res.aic[key])) for key in keys])


def _arma11(n: int, seed: int) -> np.ndarray:
    """ARMA(1,1): an infinite AR, so that AIC's choice is a trade-off, not the true order."""
    e = np.random.default_rng(seed).standard_normal(n + 500)
    return lfilter([1.0, 0.7], [1.0, -0.6], e)[500:]


_CRITERION_SERIES = {
    "ar3": lambda seed: _simulate_ar(_AR3, 800, seed=200 + seed),
    "ar4": lambda seed: lfilter(
        [1.0], _AR4_POLY, np.random.default_rng(210 + seed).standard_normal(1300))[500:],
    "arma11": lambda seed: _arma11(800, 220 + seed),
    "sinusoids": lambda seed: _sinusoids(800, seed=230 + seed, noise=0.3),
}


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("kind", sorted(_CRITERION_SERIES))
def test_statsmodels_criterion_reproduces_ar_select_order(kind: str, seed: int) -> None:
    x = _CRITERION_SERIES[kind](seed)
    maxlag = 20
    theirs, res = _statsmodels_order(x, maxlag)
    assert select_order(x, maxlag, criterion="statsmodels") == theirs
    # AIC values of order 1e3, from sums of ~800 squares: they agree to rounding
    np.testing.assert_allclose(
        _statsmodels_aic_path(x, maxlag), _statsmodels_aics(res, maxlag), rtol=1e-11, atol=0
    )
    # both fit the N - p equations of eq. (16) by least squares (LAPACK SVD solve vs
    # statsmodels' pinv): they differ by ~cond(Phi) * eps; 1e-8 as the AutoReg tests above
    model = fit_selected(x, maxlag, criterion="statsmodels")
    assert model.order == max(theirs, 1)
    ref = AutoReg(x, lags=theirs, trend="n").fit().params
    np.testing.assert_allclose(model.coefficients, ref, rtol=0, atol=1e-8)


def test_statsmodels_criterion_at_max_order_40_on_noisy_heave_like_data() -> None:
    # narrow-band and smooth, like the 10 Hz heave the loop's AR sees: a high order
    t = 0.1 * np.arange(1000)
    rng = np.random.default_rng(240)
    w = rng.uniform(0.7, 1.3, 30)  # [rad/s]
    x = np.sum(rng.rayleigh(0.1, 30)[:, None]
               * np.cos(w[:, None] * t + rng.uniform(0, 2 * np.pi, 30)[:, None]), axis=0)
    x += 0.006 * rng.standard_normal(t.size)
    theirs, res = _statsmodels_order(x, 40)
    ours = select_order(x, 40, criterion="statsmodels")
    assert ours == theirs
    assert 2 < ours <= 40
    np.testing.assert_allclose(_statsmodels_aic_path(x, 40), _statsmodels_aics(res, 40),
                               rtol=1e-11, atol=0)
    np.testing.assert_allclose(fit_ar(x, ours), AutoReg(x, lags=ours, trend="n").fit().params,
                               rtol=0, atol=1e-8)


def test_statsmodels_criterion_equals_common_sample_fits_written_out() -> None:
    # independent of statsmodels: each order fitted by lstsq on the common rows k = q+1..N
    x = _sinusoids(60, seed=250, noise=0.2)
    q, n = 10, 60
    rows = n - q
    big_x = x[q:]
    direct = []
    for p in range(q + 1):
        phi = np.column_stack([x[q - j : n - j] for j in range(1, p + 1)]) if p else None
        resid = big_x - phi @ np.linalg.lstsq(phi, big_x, rcond=None)[0] if p else big_x
        sigma2 = float(resid @ resid) / rows
        direct.append(rows * (np.log(2 * np.pi * sigma2) + 1.0) + 2.0 * (p + 1))
    np.testing.assert_allclose(_statsmodels_aic_path(x, q), direct, rtol=1e-12, atol=0)


def test_statsmodels_criterion_chooses_order_0_on_white_noise_as_statsmodels() -> None:
    x = np.random.default_rng(0).standard_normal(500)  # statsmodels: ar_lags None
    assert _statsmodels_order(x, 10)[0] == 0
    assert select_order(x, 10, criterion="statsmodels") == 0
    assert fit_selected(x, 10, criterion="statsmodels").order == 1  # a predictor needs one


def test_default_criterion_is_the_papers_and_unchanged() -> None:
    for x in (_simulate_ar(_AR3, 1000, seed=260), _sinusoids(1000, seed=261), _arma11(900, 262)):
        direct = int(np.argmin([aic(x, p) for p in range(1, 41)])) + 1
        assert select_order(x, 40) == select_order(x, 40, criterion="paper") == direct
        model = fit_selected(x, 40)
        assert model.order == direct
        batch = RecursiveAR.from_batch(x, direct)
        np.testing.assert_array_equal(model.coefficients, batch.coefficients)
        np.testing.assert_array_equal(
            fit_selected(x, 40, criterion="paper").coefficients, model.coefficients
        )


def test_unknown_criterion_raises_one_line() -> None:
    x = _simulate_ar(_AR3, 100, seed=270)
    for call in (lambda: select_order(x, 5, criterion="bic"),
                 lambda: fit_selected(x, 5, criterion="Paper")):
        with pytest.raises(HeavecompInputError, match="criterion") as info:
            call()
        assert "\n" not in str(info.value)


def test_rls_keeps_the_covariance_exactly_symmetric() -> None:
    # the update is written as P - g g^T / denom, whose (i, j) and (j, i) entries are the
    # same floating-point operations: symmetric to the bit after thousands of updates
    x = _simulate_ar(_AR3, 3000, seed=21)
    m = RecursiveAR.from_batch(x[:500], 12, forgetting=0.999)
    for v in x[500:]:
        m.update(float(v))
    P = m.covariance
    assert np.array_equal(P, P.T)
