"""Forward-backward least-squares AR(p) with exponential forgetting, fitted recursively.

The paper's AR predictor (section 4.4, :class:`heavecomp.predict.ar.RecursiveAR`) fits
``x(k) = a_1 x(k-1) + ... + a_p x(k-p)`` to the *forward* prediction equations only.
A stationary process has the same autocovariance forwards and backwards in time, so
the same coefficients also predict backwards,
``x(k-p) = a_1 x(k-p+1) + ... + a_p x(k)``. Fitting both sets of equations at once is
the forward-backward ("modified covariance") least-squares AR estimator (Ulrych and
Clayton 1976, Marple 1980): about twice the equations for the same ``p`` unknowns,
hence a smaller estimation variance, which matters after every re-training on a short
window (100 s of a 1.28 Hz buoy record is 128 samples for 50 coefficients).

Each new sample ``x(n)`` brings one forward equation (target ``x(n)``, regressor
``[x(n-1), .., x(n-p)]``) and one backward equation (target ``x(n-p)``, regressor
``[x(n-p+1), .., x(n)]``). With the forgetting factor ``lambda`` in (0, 1] both
equations that became available at sample ``k`` carry the weight ``lambda^(n-k)`` at
sample ``n``. :class:`ForwardBackwardAR` keeps the exact minimiser of

    ``J(a) = sum_{k=p+1..n} lambda^(n-k) [(x(k) - phi_f(k)^T a)^2 + (x(k-p) - phi_b(k)^T a)^2]``

by a batch weighted least-squares fit (:meth:`ForwardBackwardAR.from_batch`), then two
rank-one recursive least-squares steps per sample with the paper's kernel
(:func:`heavecomp.predict._kernels.rls_update`): the forward one with ``lambda``, the
backward one with factor 1. Forecasts are the recursive multi-step forecasts of
eq. (28) (:func:`heavecomp.predict._kernels.ar_forecast`).

With ``backward=False`` and ``forgetting=1`` this is exactly the paper's RLS-AR at the
same order.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from heavecomp._validation import (
    HeavecompInputError,
    require_finite,
    require_range,
)
from heavecomp.predict.ar import RecursiveAR, _kernels, _require_int, _series

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray

__all__ = ["fb_design", "ForwardBackwardAR"]


def fb_design(
    x: ArrayLike, order: int, forgetting: float = 1.0, backward: bool = True
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The weighted least-squares system that :class:`ForwardBackwardAR` solves.

    Parameters
    ----------
    x : array_like, shape (N,)
        Zero-mean series ``x(1..N)`` (signal units, e.g. m). Not modified.
    order : int
        AR order ``p >= 1``; requires ``N >= 2p``.
    forgetting : float, optional
        ``lambda`` in (0, 1] (default 1: equal weights).
    backward : bool, optional
        Include the backward equations (default True).

    Returns
    -------
    phi : ndarray, shape (M, p)
        Regressors (signal units): the ``N - p`` forward rows
        ``[x(k-1), .., x(k-p)]`` for ``k = p+1..N``, then (if ``backward``) the
        ``N - p`` backward rows ``[x(k-p+1), .., x(k)]`` for the same ``k``.
    target : ndarray, shape (M,)
        ``x(k)`` for the forward rows, ``x(k-p)`` for the backward rows (signal units).
    weight : ndarray, shape (M,)
        ``lambda^(N-k)`` of each row (dimensionless).

    Raises
    ------
    HeavecompInputError
        If ``order < 1``, ``N < 2 * order``, ``forgetting`` is not in (0, 1], or ``x``
        is not 1-D or not finite.
    """
    p = _require_int("order", order, 1)
    lam = require_range("forgetting", forgetting, 0.0, 1.0, lo_open=True)
    arr = _series(x, p)
    win = sliding_window_view(arr, p + 1)  # win[i] = x[i .. i+p] (0-based), k = i + p + 1
    age = np.arange(win.shape[0] - 1, -1, -1, dtype=np.float64)  # N - k
    w = lam**age
    phi, target, weight = win[:, p - 1 :: -1], win[:, p], w
    if backward:
        phi = np.vstack([phi, win[:, 1:]])
        target = np.concatenate([target, win[:, 0]])
        weight = np.concatenate([w, w])
    return np.ascontiguousarray(phi), target.copy(), weight


class ForwardBackwardAR(RecursiveAR):
    """Forward-backward recursive least-squares AR(p) predictor with forgetting.

    A :class:`~heavecomp.predict.RecursiveAR` (same state, properties and
    multi-step forecast) whose batch fit and updates also absorb the backward
    prediction equations.

    Parameters
    ----------
    coefficients : array_like, shape (p,)
        Initial ``a_1..a_p`` (dimensionless).
    covariance : array_like, shape (p, p)
        Initial ``P = (Phi^T W Phi)^{-1}`` (1/(signal unit)^2), symmetric.
    history : array_like, shape (p,)
        The last ``p`` samples, most recent first (signal units).
    forgetting : float, optional
        ``lambda`` in (0, 1]; default 1 (no forgetting).
    backward : bool, optional
        Absorb the backward equation of every new sample too (default True).
    n_samples : int, optional
        Number of samples already absorbed (default ``2 * p``, informational).

    Notes
    -----
    Usually built with :meth:`from_batch`. All arrays are copied; the object owns its
    state, which the numba kernels of :mod:`heavecomp.predict._kernels` update in place.
    """

    __slots__ = ("_backward", "_scratch")

    def __init__(
        self,
        coefficients: ArrayLike,
        covariance: ArrayLike,
        history: ArrayLike,
        forgetting: float = 1.0,
        backward: bool = True,
        n_samples: int | None = None,
    ) -> None:
        super().__init__(coefficients, covariance, history, forgetting, n_samples)
        self._backward = bool(backward)
        self._scratch = np.empty(self.order)

    @classmethod
    def from_batch(
        cls, x: ArrayLike, order: int, forgetting: float = 1.0, backward: bool = True
    ) -> ForwardBackwardAR:
        """Initialise from the weighted least-squares fit on ``x(1..N)``.

        Parameters
        ----------
        x : array_like, shape (N,)
            Zero-mean training series (signal units), ``N >= 2 * order``. Not modified.
        order : int
            Model order ``p >= 1``.
        forgetting : float, optional
            ``lambda`` in (0, 1] (default 1).
        backward : bool, optional
            Fit the backward equations too (default True).

        Returns
        -------
        ForwardBackwardAR
            The minimiser ``a`` of the weighted sum of squares of :func:`fb_design`,
            ``P = (Phi^T W Phi)^{-1}`` and the last ``p`` samples as history, so that
            further :meth:`update` calls keep the exact weighted fit on all data seen.

        Raises
        ------
        HeavecompInputError
            As :func:`fb_design`, or if the weighted regressor matrix is singular for
            this order (e.g. a noise-free sinusoid with ``order > 2``).
        """
        phi, target, weight = fb_design(x, order, forgetting, backward)
        p = phi.shape[1]
        sw = np.sqrt(weight)
        a_mat, b_vec = phi * sw[:, None], target * sw
        r = np.linalg.qr(a_mat, mode="r")  # W^(1/2) Phi = Q R, Phi^T W Phi = R^T R
        diag = np.abs(np.diag(r))
        if diag.min() <= diag.max() * a_mat.shape[0] * np.finfo(float).eps:
            raise HeavecompInputError(
                f"x gives a singular regressor matrix for order {p}; "
                "use a lower order or noisier data"
            )
        r_inv = np.linalg.solve(r, np.eye(p))
        a = np.linalg.lstsq(a_mat, b_vec, rcond=None)[0]
        arr = np.asarray(x, dtype=np.float64)
        return cls(a, r_inv @ r_inv.T, arr[: -p - 1 : -1], forgetting=forgetting,
                   backward=backward, n_samples=arr.size)

    @property
    def backward(self) -> bool:
        """Whether the backward equations are absorbed."""
        return self._backward

    def update(self, sample: float) -> float:
        """Absorb the new measurement ``x(n)``: its forward and backward equations.

        Parameters
        ----------
        sample : float
            The new measurement (signal units); must be finite.

        Returns
        -------
        float
            The a-priori one-step prediction error ``x(n) - phi_f(n)^T a`` (signal
            units), before either equation is absorbed.

        Raises
        ------
        HeavecompInputError
            If ``sample`` is not a finite number.
        """
        value = require_finite("sample", sample)
        k = _kernels()
        oldest = float(self._history[-1])  # x(n-p): the backward equation's target
        err = k.rls_update(self._a, self._P, self._history, value, self._lam)
        if self._backward:
            # regressor [x(n-p+1), .., x(n)]: the shifted history, oldest first; the
            # kernel shifts its regressor argument in place, hence a scratch copy.
            self._scratch[:] = self._history[::-1]
            k.rls_update(self._a, self._P, self._scratch, oldest, 1.0)
        self._n += 1
        return float(err)

    def copy(self) -> ForwardBackwardAR:
        """Independent deep copy of this predictor."""
        return ForwardBackwardAR(self._a, self._P, self._history, self._lam,
                                 self._backward, self._n)

    def __repr__(self) -> str:
        return (f"ForwardBackwardAR(order={self.order}, forgetting={self._lam:g},"
                f" backward={self._backward}, n_samples={self._n})")
