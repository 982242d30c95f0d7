"""AR(p) extremely short-term heave prediction, section 4.4 of Zhang et al., eq. (15)-(28).

The model is eq. (15), ``x(k) = a_1 x(k-1) + ... + a_p x(k-p) + zeta(k)``, for a
zero-mean series ``x(1..N)`` (no mean is removed here; subtract it beforehand if the
data are not zero-mean). Coefficients are estimated by batch least squares,
eq. (16)-(23) (:func:`fit_ar`), updated recursively, eq. (24)-(25)
(:class:`RecursiveAR`), the order is chosen by the paper's Akaike criterion,
eq. (26)-(27) (:func:`aic`, :func:`select_order`), and forecasts follow eq. (28)
(:meth:`RecursiveAR.forecast`).

Notes on the printed equations
------------------------------
* Eq. (19) and (20) are printed identically (both define ``a``); (20) is presumably
  the noise vector ``zeta = [zeta(p+1) .. zeta(N)]^T`` of eq. (21).
* "formula (17) can be written" before eq. (21) refers to the system (16).
* Eq. (24) writes ``P_N`` on the left where ``P_{N+1}`` is meant, and uses
  ``Phi_{N+1}`` both for the stacked matrix and for the new regressor column
  ``[x(N), .., x(N-p+1)]^T``; its third line should read ``P_N^{-1} + Phi Phi^T``.
  The code implements ``P_{N+1} = (I - M Phi^T) P_N``, ``M = P_N Phi / (1 + Phi^T P_N Phi)``.
* Eq. (27) uses ``log``: the natural logarithm is used. ``S_p(N)`` is the residual sum
  of squares of the ``N - p`` equations of (16), divided by ``N`` (not ``N - p``),
  exactly as printed.
* Eq. (28) has an off-by-one index and omits the substitution of earlier forecasts
  for not-yet-measured samples; see :func:`heavecomp.predict._kernels.ar_forecast`.

Order criteria
--------------
:func:`select_order` and :func:`fit_selected` take ``criterion="paper"`` (default,
eq. (27) as printed) or ``criterion="statsmodels"``: the AIC of statsmodels'
``ar_select_order(x, maxlag=max_order, ic="aic", trend="n")`` (every order fitted on
the common ``N - max_order`` rows, orders 0..max_order), reproduced exactly, so that
the order can be checked against statsmodels and the usual penalty is available.
"""

from __future__ import annotations

import numbers
from typing import TYPE_CHECKING

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from heavecomp._validation import (
    HeavecompInputError,
    require_choice,
    require_finite,
    require_finite_array,
    require_range,
)

if TYPE_CHECKING:
    from types import ModuleType

    from numpy.typing import ArrayLike, NDArray

__all__ = ["fit_ar", "aic", "select_order", "RecursiveAR", "fit_selected", "CRITERIA"]

CRITERIA = ("paper", "statsmodels")
"""Order criteria of :func:`select_order`: eq. (27) as printed, or statsmodels' AIC."""


def _require_int(name: str, value: object, lo: int) -> int:
    """Return ``value`` as int, or raise unless it is an integer >= ``lo``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < lo:
        raise HeavecompInputError(f"{name} must be an integer >= {lo}, got {value!r}")
    return int(value)


def _owned(name: str, value: ArrayLike, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """A finite, C-contiguous float64 copy of ``value`` with the given shape."""
    arr = np.array(require_finite_array(name, value), dtype=np.float64, order="C")
    if arr.shape != shape:
        raise HeavecompInputError(f"{name} must have shape {shape}, got {arr.shape}")
    return arr


def _series(x: ArrayLike, order: int, order_name: str = "order") -> NDArray[np.float64]:
    """Validated 1-D finite float64 view/copy of ``x`` with ``len(x) >= 2 * order``."""
    arr = require_finite_array("x", x)
    if arr.ndim != 1:
        raise HeavecompInputError(f"x must be 1-D, got an array of shape {arr.shape}")
    if arr.size < 2 * order:  # eq. (16): N >= 2p
        raise HeavecompInputError(
            f"len(x) must be >= 2*{order_name} = {2 * order} (eq. (16): N >= 2p), got {arr.size}"
        )
    return arr


def _design(x: NDArray[np.float64], p: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``Phi`` (N-p, p) of eq. (18) and ``X`` (N-p,) of eq. (17), as fresh arrays.

    Row ``i`` (0-based) is the equation for ``k = p + 1 + i`` (1-based):
    ``Phi[i] = [x(k-1), ..., x(k-p)]`` and ``X[i] = x(k)``.
    """
    windows = sliding_window_view(x, p + 1)  # windows[i] = x[i .. i+p] (0-based)
    phi = np.ascontiguousarray(windows[:, p - 1 :: -1])  # x[i+p-1], ..., x[i]
    return phi, x[p:].copy()


def _lstsq(x: NDArray[np.float64], p: int) -> tuple[NDArray[np.float64], float]:
    """Coefficients of eq. (23) and the residual sum of squares of eq. (26)."""
    phi, big_x = _design(x, p)
    # eq. (23): a = (Phi^T Phi)^{-1} Phi^T X, solved by SVD least squares (not the
    # normal equations), i.e. the minimiser of J of eq. (22).
    a = np.linalg.lstsq(phi, big_x, rcond=None)[0]
    resid = big_x - phi @ a  # X_N - Phi_N a(N)
    return a, float(resid @ resid)  # eq. (26): S_p(N)


def fit_ar(x: ArrayLike, order: int) -> NDArray[np.float64]:
    """Least-squares AR(p) coefficients, eq. (16)-(23).

    Parameters
    ----------
    x : array_like, shape (N,)
        Zero-mean measured series ``x(1..N)`` (e.g. heave displacement in m, or
        velocity in m/s). No mean is removed. Not modified.
    order : int
        Model order ``p >= 1``; requires ``N >= 2p``.

    Returns
    -------
    ndarray, shape (p,)
        ``[a_1, ..., a_p]`` minimising ``J = |X - Phi a|^2`` of eq. (22) over the
        ``N - p`` equations ``k = p+1..N`` of eq. (16). Dimensionless.

    Raises
    ------
    HeavecompInputError
        If ``order < 1``, ``N < 2 * order``, ``x`` is not 1-D or contains NaN/inf.
    """
    p = _require_int("order", order, 1)
    return _lstsq(_series(x, p), p)[0]


def aic(x: ArrayLike, order: int) -> float:
    """Akaike criterion of eq. (26)-(27), exactly as printed.

    ``I(p) = ln(S_p(N) / N) + 2 p / N``, where ``S_p(N)`` is the residual sum of squares
    of the order-``p`` least-squares fit over its ``N - p`` equations and ``N = len(x)``.

    Parameters
    ----------
    x : array_like, shape (N,)
        Zero-mean series (signal units). Not modified.
    order : int
        Model order ``p >= 1``; requires ``N >= 2p``.

    Returns
    -------
    float
        ``I(p)``, dimensionless (up to ``ln`` of the squared signal unit); ``-inf`` if
        the fit is exact (``S_p = 0``).

    Raises
    ------
    HeavecompInputError
        As :func:`fit_ar`.

    Notes
    -----
    Because ``S_p`` sums ``N - p`` squared residuals but is divided by ``N``, the term
    ``ln(S_p/N)`` falls by about ``2/N`` per extra order even for a white residual,
    which cancels the ``2/N`` penalty: the criterion as printed barely penalises
    over-fitting. It is implemented as printed all the same.
    """
    p = _require_int("order", order, 1)
    arr = _series(x, p)
    rss = _lstsq(arr, p)[1]
    return float(_criterion(np.array([rss]), arr.size, np.array([p]))[0])


def _criterion(rss: NDArray[np.float64], n: int, orders: NDArray[np.int_]) -> NDArray[np.float64]:
    """Eq. (27): ``I(p) = ln(S_p(N)/N) + 2p/N`` (``-inf`` where ``S_p = 0``)."""
    with np.errstate(divide="ignore"):
        return np.log(rss / n) + 2.0 * orders / n


def _augmented_r(x: NDArray[np.float64], q: int) -> NDArray[np.float64]:
    """``R`` of the Householder QR of the order-``q`` augmented design ``[Phi_q | X_q]``.

    Columns lag 1..q (``x(k-j)``, k = q+1..N), then X of eq. (17); zero rows pad the
    design to q + 1 rows when N = 2q (they do not change the least-squares problem).
    """
    n = x.size
    rows = n - q
    aug = np.zeros((max(rows, q + 1), q + 1))
    for j in range(1, q + 1):
        aug[:rows, j - 1] = x[q - j : n - j]
    aug[:rows, q] = x[q:]
    return np.linalg.qr(aug, mode="r")


def _aic_path(x: NDArray[np.float64], max_order: int) -> NDArray[np.float64]:
    """``I(p)`` of eq. (27) for ``p = 1..max_order``, each on its own ``N - p`` rows.

    Exact (orthogonal transformations only, no normal equations). With ``q = max_order``
    one Householder QR of the order-``q`` augmented design ``[Phi_q | X_q]`` is taken;
    then for ``p = q, q-1, .., 2``: deleting the last regressor column (lag ``p``) from
    ``R`` leaves a triangle whose last two rows only hold the ``X`` column, merged into
    one by a rotation (norm), and the one extra equation ``k = p`` of the order-``p-1``
    system is appended and re-triangularised by a QR of a ``(p+1) x p`` matrix. The
    residual sum of squares of each order is the square of the last diagonal of ``R``.
    Cost ``O(N q^2 + q^4)``; from q = 8 up the downdates run compiled with Givens
    rotations (:func:`heavecomp.predict._kernels.aic_downdate_rss`), ``O(N q^2 + q^3)``.
    """
    n = x.size
    q = max_order
    r = _augmented_r(x, q)
    if q >= 8:  # the same downdates by Givens rotations, compiled: O(q^3) instead of O(q^4)
        # (small orders stay in numpy, so that select_order on them does not load numba)
        rss = _kernels().aic_downdate_rss(np.ascontiguousarray(r[: q + 1, : q + 1]), x)
        return _criterion(rss, n, np.arange(1, q + 1))
    rss = np.empty(q)
    rss[q - 1] = r[q, q] ** 2
    for p in range(q, 1, -1):
        # R of [Phi_{p-1} | X] on the order-p rows: drop the lag-p column.
        nxt = np.zeros((p + 1, p))
        nxt[: p - 1, : p - 1] = r[: p - 1, : p - 1]
        nxt[: p - 1, p - 1] = r[: p - 1, p]
        nxt[p - 1, p - 1] = np.hypot(r[p - 1, p], r[p, p])
        # append equation k = p (1-based) of eq. (16) for order p-1:
        # x(p) = a_1 x(p-1) + ... + a_{p-1} x(1)
        nxt[p, : p - 1] = x[p - 2 :: -1]
        nxt[p, p - 1] = x[p - 1]
        r = np.linalg.qr(nxt, mode="r")
        rss[p - 2] = r[p - 1, p - 1] ** 2
    return _criterion(rss, n, np.arange(1, q + 1))


def _statsmodels_aic_path(x: NDArray[np.float64], max_order: int) -> NDArray[np.float64]:
    """statsmodels' AIC of the AR(p) fits, ``p = 0..max_order``, on the common sample.

    What ``ar_select_order(x, maxlag=q, ic="aic", trend="n")`` computes (statsmodels
    0.14-0.15, ``hold_back = q``): every order is fitted on the same ``n = N - q``
    equations ``k = q+1..N`` (eq. (16) with the first ``q`` samples held back), with
    ``sigma2_p = S_p / n`` and the Gaussian log-likelihood
    ``llf_p = -n/2 (ln(2 pi sigma2_p) + 1)``, and ``AIC(p) = -2 llf_p + 2 (p + 1)``
    (statsmodels counts the noise variance as a parameter; order 0 is the empty model).

    One Householder QR of the augmented design ``[Phi_q | X_q]`` (columns lag 1..q,
    then X) gives all orders at once: the columns are nested, so the residual sum of
    squares of X on the first ``p`` lags is ``S_p = sum_{i >= p} R[i, q]^2``. Cost
    ``O(N q^2)``. statsmodels fits ``q + 1`` separate least-squares problems instead.
    """
    q = max_order
    rows = x.size - q
    r = _augmented_r(x, q)
    tail = r[: q + 1, q] ** 2
    rss = np.cumsum(tail[::-1])[::-1]  # rss[p] = sum_{i >= p} R[i, q]^2, p = 0..q
    orders = np.arange(q + 1)
    with np.errstate(divide="ignore"):
        llf = -0.5 * rows * (np.log(2.0 * np.pi * (rss / rows)) + 1.0)
    return -2.0 * llf + 2.0 * (orders + 1)


def select_order(x: ArrayLike, max_order: int, criterion: str = "paper") -> int:
    """The order ``p`` minimising the AIC, eq. (27) (default) or statsmodels'.

    Parameters
    ----------
    x : array_like, shape (N,)
        Zero-mean series (signal units). Not modified.
    max_order : int
        Largest order tried, ``>= 1``; requires ``N >= 2 * max_order`` (eq. (16) for
        every candidate order).
    criterion : {"paper", "statsmodels"}
        "paper": :func:`aic`, eq. (27) exactly as printed, ``p`` in ``1..max_order``,
        each order on its own ``N - p`` equations. "statsmodels": the AIC of
        ``statsmodels.tsa.ar_model.ar_select_order(x, maxlag=max_order, ic="aic",
        trend="n")``, ``p`` in ``0..max_order``, all orders on the common
        ``N - max_order`` equations (see :func:`_statsmodels_aic_path`).

    Returns
    -------
    int
        ``argmin_p`` of the criterion; the smallest such ``p`` on a tie (as
        statsmodels' stable sort). With "statsmodels" it is 0 if no AR term lowers the
        AIC (white data).

    Raises
    ------
    HeavecompInputError
        If ``max_order < 1``, ``N < 2 * max_order``, ``x`` is not 1-D or not finite, or
        ``criterion`` is unknown.

    Notes
    -----
    The two criteria pick different orders on the same data: eq. (27) as printed
    divides the ``N - p`` residuals by ``N`` and hardly penalises over-fitting (see
    :func:`aic`), and the sample differs. "paper" values agree with :func:`aic` to
    rounding; they are computed by QR updating in ``O(N q^2 + q^4)`` rather than ``q``
    separate fits. "statsmodels" values agree with statsmodels' to rounding (one QR,
    ``O(N q^2)``), except for rank-deficient designs (noise-free sums of few
    sinusoids), where statsmodels counts the design's numerical rank instead of ``p``.
    """
    q = _require_int("max_order", max_order, 1)
    require_choice("criterion", criterion, CRITERIA)
    arr = _series(x, q, "max_order")
    if criterion == "statsmodels":
        return int(np.argmin(_statsmodels_aic_path(arr, q)))
    crit = _aic_path(arr, q)
    return int(np.argmin(crit)) + 1


def _kernels() -> ModuleType:
    """The numba kernels module, imported (and compiled or loaded from cache) lazily."""
    from heavecomp.predict import _kernels as k

    return k


class RecursiveAR:
    """Recursive least-squares AR(p) predictor, eq. (24)-(25) and (28).

    Parameters
    ----------
    coefficients : array_like, shape (p,)
        Initial ``a_1..a_p`` (dimensionless).
    covariance : array_like, shape (p, p)
        Initial ``P = (Phi^T Phi)^{-1}`` (1/(signal unit)^2), symmetric.
    history : array_like, shape (p,)
        The last ``p`` samples, most recent first (signal units).
    forgetting : float, optional
        Exponential forgetting factor ``lambda`` in (0, 1]; 1 (default) is the paper's.
    n_samples : int, optional
        Number of samples already absorbed (default ``2 * p``, informational).

    Notes
    -----
    Usually built with :meth:`from_batch`. All arrays are copied; the object owns its
    state, which the numba kernels of :mod:`heavecomp.predict._kernels` update in place.
    """

    __slots__ = ("_a", "_P", "_history", "_lam", "_n")

    def __init__(
        self,
        coefficients: ArrayLike,
        covariance: ArrayLike,
        history: ArrayLike,
        forgetting: float = 1.0,
        n_samples: int | None = None,
    ) -> None:
        p = np.size(coefficients)
        a = _owned("coefficients", coefficients, (max(p, 1),))
        cov = _owned("covariance", covariance, (p, p))
        hist = _owned("history", history, (p,))
        self._lam = require_range("forgetting", forgetting, 0.0, 1.0, lo_open=True)
        self._n = 2 * p if n_samples is None else _require_int("n_samples", n_samples, p)
        self._a = a
        self._P = np.ascontiguousarray(0.5 * (cov + cov.T))
        self._history = hist

    @classmethod
    def from_batch(cls, x: ArrayLike, order: int, forgetting: float = 1.0) -> RecursiveAR:
        """Initialise from a batch fit of eq. (23) on ``x(1..N)``.

        Parameters
        ----------
        x : array_like, shape (N,)
            Zero-mean training series (signal units), ``N >= 2 * order``. Not modified.
        order : int
            Model order ``p >= 1``.
        forgetting : float, optional
            ``lambda`` in (0, 1]; default 1 (the paper's recursion).

        Returns
        -------
        RecursiveAR
            With ``a = fit_ar(x, order)``, ``P = (Phi^T Phi)^{-1}`` of the batch and the
            last ``p`` samples as history, so that with ``forgetting = 1`` further
            :meth:`update` calls reproduce the batch fit on all data seen.

        Raises
        ------
        HeavecompInputError
            As :func:`fit_ar`, if ``forgetting`` is not in (0, 1], or if the batch
            regressor matrix is singular for this order (e.g. a noise-free sinusoid
            with ``order > 2``).
        """
        p = _require_int("order", order, 1)
        lam = require_range("forgetting", forgetting, 0.0, 1.0, lo_open=True)
        arr = _series(x, p)
        phi, big_x = _design(arr, p)
        r = np.linalg.qr(phi, mode="r")  # Phi = Q R, so Phi^T Phi = R^T R
        diag = np.abs(np.diag(r))
        if diag.min() <= diag.max() * phi.shape[0] * np.finfo(float).eps:
            raise HeavecompInputError(
                f"x gives a singular regressor matrix Phi for order {p}; "
                "use a lower order or noisier data"
            )
        r_inv = np.linalg.solve(r, np.eye(p))
        cov = r_inv @ r_inv.T  # eq. (24): P_N = (Phi_N^T Phi_N)^{-1} = R^{-1} R^{-T}
        a = np.linalg.lstsq(phi, big_x, rcond=None)[0]  # eq. (23), same as fit_ar
        hist = arr[: -p - 1 : -1].copy()  # [x(N), x(N-1), ..., x(N-p+1)]
        return cls(a, cov, hist, forgetting=lam, n_samples=arr.size)

    @property
    def coefficients(self) -> NDArray[np.float64]:
        """Copy of the current ``a_1..a_p`` (dimensionless)."""
        return self._a.copy()

    @property
    def covariance(self) -> NDArray[np.float64]:
        """Copy of the current ``P`` (1/(signal unit)^2)."""
        return self._P.copy()

    @property
    def history(self) -> NDArray[np.float64]:
        """Copy of the last ``p`` samples, most recent first (signal units)."""
        return self._history.copy()

    def restore(self, coefficients: ArrayLike, covariance: ArrayLike, fill: float) -> None:
        """Set the coefficients and covariance (e.g. back to a trained model's) and every
        regressor to ``fill`` (signal units): a restart after a corrupt state."""
        self._a[:] = np.asarray(coefficients, dtype=float)
        self._P[:, :] = np.asarray(covariance, dtype=float)
        self._history[:] = float(fill)

    @property
    def order(self) -> int:
        """Model order ``p``."""
        return int(self._a.size)

    @property
    def forgetting(self) -> float:
        """Forgetting factor ``lambda`` in (0, 1]."""
        return self._lam

    @property
    def n_samples(self) -> int:
        """Number of samples absorbed so far (batch plus updates)."""
        return self._n

    def update(self, sample: float) -> float:
        """Absorb the new measurement ``x(N+1)``, eq. (24)-(25).

        Parameters
        ----------
        sample : float
            The new measurement (signal units); must be finite.

        Returns
        -------
        float
            The a-priori prediction error ``x(N+1) - Phi_{N+1}^T a[N]`` (signal units).

        Raises
        ------
        HeavecompInputError
            If ``sample`` is not a finite number.
        """
        value = require_finite("sample", sample)
        err = _kernels().rls_update(self._a, self._P, self._history, value, self._lam)
        self._n += 1
        return float(err)

    def forecast(self, steps: int) -> NDArray[np.float64]:
        """The 1..``steps``-ahead forecasts from the current history, eq. (28).

        Parameters
        ----------
        steps : int
            Forecast horizon in samples, ``>= 1``.

        Returns
        -------
        ndarray, shape (steps,)
            ``[x_hat(k+1), ..., x_hat(k+steps)]`` (signal units), with earlier forecasts
            substituted for not-yet-measured samples (see
            :func:`heavecomp.predict._kernels.ar_forecast` for the typo in eq. (28)).

        Raises
        ------
        HeavecompInputError
            If ``steps`` is not an integer >= 1.
        """
        n = _require_int("steps", steps, 1)
        out = np.empty(n)
        _kernels().ar_forecast(self._a, self._history, n, out)
        return out

    def copy(self) -> RecursiveAR:
        """Independent deep copy of this predictor."""
        return RecursiveAR(self._a, self._P, self._history, self._lam, self._n)

    def __repr__(self) -> str:
        return f"RecursiveAR(order={self.order}, forgetting={self._lam:g}, n_samples={self._n})"


def fit_selected(
    x: ArrayLike, max_order: int, forgetting: float = 1.0, criterion: str = "paper"
) -> RecursiveAR:
    """Choose the order by AIC (eq. 26-27), fit by least squares (eq. 23), ready for RLS.

    If the AIC order makes the regressor matrix singular (noise-free, very smooth
    data, where eq. (27) keeps choosing the largest order), the next lower order
    is tried, down to 1.

    Parameters
    ----------
    x : array_like, shape (N,)
        Training series (signal units).
    max_order : int
        Largest order AIC may choose; capped at N // 2 (the paper's N >= 2p).
    forgetting : float
        RLS forgetting factor in (0, 1].
    criterion : {"paper", "statsmodels"}
        Order criterion of :func:`select_order`. With "statsmodels" the coefficients
        are those of ``AutoReg(x, lags=p, trend="n").fit()`` for the order ``p`` of
        ``ar_select_order`` (both fit on the ``N - p`` equations of eq. (16)); an
        order 0 (white data) is fitted as order 1, the least a predictor needs.

    Returns
    -------
    RecursiveAR
    """
    arr = np.asarray(x, dtype=float)
    cap = max(1, min(_require_int("max_order", max_order, 1), arr.size // 2))
    p = max(select_order(arr, cap, criterion), 1)
    while True:
        try:
            return RecursiveAR.from_batch(arr, p, forgetting=forgetting)
        except HeavecompInputError:
            if p == 1:
                raise
            p -= 1
