"""Extremely short-term heave prediction with AR(p) models, section 4.4 of the paper.

* :func:`fit_ar` -- batch least-squares coefficients, eq. (16)-(23);
* :func:`aic` and :func:`select_order` -- the Akaike order criterion, eq. (26)-(27);
* :class:`RecursiveAR` -- recursive least squares, eq. (24)-(25), with optional
  exponential forgetting, and multi-step forecasts, eq. (28).

The numba-compiled pure twins of :meth:`RecursiveAR.update` and
:meth:`RecursiveAR.forecast`, for use inside other compiled loops, are
:func:`heavecomp.predict._kernels.rls_update` and
:func:`heavecomp.predict._kernels.ar_forecast`; they are imported only when first
needed, so ``import heavecomp.predict`` does not load numba.
"""

from __future__ import annotations

from heavecomp.predict.ar import RecursiveAR, aic, fit_ar, fit_selected, select_order

__all__ = ["fit_ar", "aic", "select_order", "RecursiveAR", "fit_selected"]
