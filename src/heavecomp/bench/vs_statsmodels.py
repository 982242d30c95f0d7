"""AR order selection and fit in heavecomp and in statsmodels, side by side.

The work (section 4.4 of the paper): choose the order of an AR model of the heave by
AIC over ``p = 1..40`` on 1000 samples, and fit it by least squares (eq. 16-23).
statsmodels does it with ``ar_select_order(x, maxlag=40, ic="aic", trend="n")``
(``q + 1`` least-squares fits) and ``AutoReg(x, lags=p, trend="n").fit()``;
heavecomp with :func:`heavecomp.predict.ar.select_order` (one QR for every order)
and :func:`heavecomp.predict.ar.fit_ar`.

To compare the same work, heavecomp runs with ``criterion="statsmodels"``, which
reproduces statsmodels' AIC (common sample, its likelihood and penalty); the default
criterion, eq. (27) exactly as printed, picks a different order (see
:func:`heavecomp.predict.ar.aic`) and is timed alongside for information.

The data are what the paper's AR model sees in a loop: the 100 Hz MRU signal
(AHC-Bench crane-tip heave plus 0.02 m white noise) averaged over blocks of 10 samples
(:class:`heavecomp.control.reference.ARHeavePredictor`), i.e. 10 Hz, 100 s for 1000
samples. The default sea state is S2 (Hs 1 m, Tp 6.5 s): there statsmodels' AIC has
its minimum inside 1..40 (order 18 for seed 0), so that "same order" checks a real
choice; from S4 up the narrow-band heave drives both criteria to the largest order
tried, where agreement says little.
"""

from __future__ import annotations

import importlib
import os
from types import ModuleType
from typing import Any

import numpy as np

from heavecomp import __version__
from heavecomp._validation import HeavecompInputError, require_choice
from heavecomp.bench._timing import median_time, require_repeats
from heavecomp.predict.ar import fit_ar, select_order
from heavecomp.scenarios import AHC_BENCH, bench_scenario

__all__ = ["heave_samples", "statsmodels_fit", "compare_statsmodels"]

_CASES = {c.case: c for c in AHC_BENCH.cases}
DECIMATION = 10  # 100 Hz MRU -> 10 Hz AR samples (block means)
_INSTALL = "install the bench extra: pip install 'heavecomp[bench]'"


def _statsmodels() -> ModuleType:
    """statsmodels' AR module, imported lazily (it belongs to the ``bench`` extra)."""
    try:
        ar_model = importlib.import_module("statsmodels.tsa.ar_model")
    except ImportError:  # pragma: no cover - depends on the environment
        raise HeavecompInputError(
            f"the statsmodels comparison needs statsmodels; {_INSTALL}"
        ) from None
    return ar_model


def _require_int(name: str, value: object, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < lo:
        raise HeavecompInputError(f"{name} must be a whole number >= {lo}, got {value!r}")
    return int(value)


def heave_samples(n: int = 1000, seed: int = 0, case: str = "S2") -> np.ndarray:
    """``n`` AR samples of AHC-Bench heave: 10 Hz block means of the 100 Hz MRU signal.

    Parameters
    ----------
    n : int
        Number of AR samples [-] (1000: 100 s).
    seed : int
        Seed of the sea and the MRU noise (:func:`heavecomp.motion.streams`).
    case : str
        AHC-Bench sea state, "S1" .. "S6".

    Returns
    -------
    np.ndarray, shape (n,)
        Crane-tip vertical displacement measured by the MRU (0.02 m noise), averaged
        over blocks of 10 samples [m]; a new array.
    """
    from heavecomp.motion import tip_motion

    n = _require_int("n", n, 8)
    seed = _require_int("seed", seed, 0)
    sc = bench_scenario(_CASES[require_choice("case", case, _CASES)], "displacement", seed)
    sy = sc.system
    m = tip_motion(sc.sea, sc.seed, sy.dt, n * DECIMATION, sy.mru.noise_std, 0.0, sy.vessel)
    return m.z_meas.reshape(n, DECIMATION).mean(axis=1)


def statsmodels_fit(x: np.ndarray, max_order: int) -> tuple[int, np.ndarray, Any]:
    """statsmodels' order (``ar_select_order``, AIC, no trend) and ``AutoReg`` coefficients.

    Parameters
    ----------
    x : np.ndarray
        Series (signal units).
    max_order : int
        ``maxlag`` [-].

    Returns
    -------
    order : int
        Selected order (0: none).
    coefficients : np.ndarray
        ``a_1..a_p`` of ``AutoReg(x, lags=p, trend="n").fit()`` (empty for p = 0).
    selection : statsmodels.tsa.ar_model.AROrderSelectionResults
        The order selection's results (its ``aic`` holds every order's AIC).
    """
    ar = _statsmodels()
    sel = ar.ar_select_order(x, maxlag=max_order, ic="aic", trend="n")
    p = 0 if sel.ar_lags is None else len(sel.ar_lags)
    if p == 0:
        return 0, np.zeros(0), sel
    return p, np.asarray(ar.AutoReg(x, lags=p, trend="n").fit().params), sel


def _aic_values(sel: Any, max_order: int) -> np.ndarray:
    """AIC of orders 0..max_order from statsmodels' selection results."""
    keys = [tuple(range(1, k + 1)) if k else 0 for k in range(max_order + 1)]
    return np.array([float(np.squeeze(sel.aic[key])) for key in keys])


def _blas_env() -> str:
    """The BLAS/OpenMP thread-count variables that are set, or "library default"."""
    names = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
    found = [f"{k}={os.environ[k]}" for k in names if k in os.environ]
    return ", ".join(found) if found else "library default"


def _ours(x: np.ndarray, max_order: int, criterion: str) -> tuple[int, np.ndarray]:
    p = select_order(x, max_order, criterion=criterion)
    return p, (fit_ar(x, p) if p > 0 else np.zeros(0))


def compare_statsmodels(
    n: int = 1000, max_order: int = 40, seed: int = 0, repeats: int = 5, *, case: str = "S2"
) -> dict[str, Any]:
    """Time AR order selection + fit in heavecomp and in statsmodels on the same heave.

    Parameters
    ----------
    n : int
        Number of 10 Hz AR samples (:func:`heave_samples`) [-].
    max_order : int
        Largest order tried (statsmodels' ``maxlag``) [-]; ``n >= 2 * max_order``.
    seed : int
        Seed of the heave record.
    repeats : int
        Timed repeats of statsmodels (the median is reported); heavecomp, tens of
        times faster, is timed ``max(repeats, 21)`` times (fewer, but at least 3, if
        that takes over a second).
    case : str
        AHC-Bench sea state of the heave record (:func:`heave_samples`).

    Returns
    -------
    dict
        ``heavecomp_s`` (``select_order(criterion="statsmodels")`` + ``fit_ar``),
        ``statsmodels_s`` (``ar_select_order`` + ``AutoReg(...).fit()``),
        ``ratio_vs_statsmodels``, ``order``, ``statsmodels_order``,
        ``same_order_as_statsmodels``, ``max_abs_coef_diff`` [-] (NaN if the orders
        differ), ``max_abs_aic_diff`` (largest difference of the AIC values of all
        orders, from statsmodels' results), ``heavecomp_paper_s`` / ``paper_order``:
        the default criterion, eq. (27) as printed, for information, and
        ``blas_threads_env``: the BLAS thread settings in the environment (with a
        multi-threaded BLAS on a busy machine the small factorisations' times vary
        several-fold; ``OPENBLAS_NUM_THREADS=1`` makes them stable).

    Raises
    ------
    HeavecompInputError
        If statsmodels is not installed or the arguments are out of range.
    """
    _statsmodels()  # one clear error if the extra is missing
    from heavecomp.predict.ar import _statsmodels_aic_path

    repeats = require_repeats("repeats", repeats)
    q = _require_int("max_order", max_order, 1)
    x = heave_samples(n, seed, case)
    if x.size < 2 * q:
        raise HeavecompInputError(f"n must be >= 2*max_order = {2 * q}, got {x.size}")
    _ours(x, q, "statsmodels")  # warm-up (first LAPACK call)
    fast = max(repeats, 21)
    hc_s, (p, a) = median_time(lambda: _ours(x, q, "statsmodels"), fast, budget_s=1.0)
    paper_s, (p_paper, _) = median_time(lambda: _ours(x, q, "paper"), fast, budget_s=1.0)
    sm_s, (p_sm, a_sm, sel) = median_time(lambda: statsmodels_fit(x, q), repeats)
    same = p == p_sm
    coef_diff = float(np.max(np.abs(a - a_sm), initial=0.0)) if same else float("nan")
    aic_diff = float(np.max(np.abs(_statsmodels_aic_path(x, q) - _aic_values(sel, q))))
    return {
        "benchmark": "AR order selection (AIC) + least-squares fit, heavecomp vs statsmodels",
        "data": (
            f"AHC-Bench {case} (Hs {_CASES[case].hs:g} m, Tp {_CASES[case].tp:g} s) MRU"
            f" heave, 0.02 m noise, 10 Hz block means, {x.size} samples, seed {seed}"
        ),
        "n": int(x.size),
        "max_order": q,
        "seed": seed,
        "repeats": repeats,
        "heavecomp_version": __version__,
        "statsmodels_version": importlib.import_module("statsmodels").__version__,
        "heavecomp_s": hc_s,
        "statsmodels_s": sm_s,
        "ratio_vs_statsmodels": sm_s / hc_s,
        "order": p,
        "statsmodels_order": p_sm,
        "same_order_as_statsmodels": bool(same),
        "max_abs_coef_diff": coef_diff,
        "max_abs_aic_diff": aic_diff,
        "heavecomp_paper_s": paper_s,
        "paper_order": p_paper,
        "blas_threads_env": _blas_env(),
        "timing_note": (
            "heavecomp: select_order(criterion='statsmodels') + fit_ar, median of up to"
            f" {max(repeats, 21)} after a warm-up; statsmodels: ar_select_order(maxlag,"
            f" ic='aic', trend='n') + AutoReg(lags=p, trend='n').fit(), median of {repeats};"
            " paper: the default criterion, eq. (27) as printed, which picks another order"
        ),
    }
