"""Side-by-side benchmarks against reference libraries (``heavecomp bench``, issue 4).

* :func:`compare_python_control` -- the ``pid-smith`` closed loop (linear plant,
  0.5 s dead time, 700 s at 100 Hz) in heavecomp's compiled engine and in
  python-control, on the same inputs, with the wall times, their ratio and the
  largest difference between the outputs;
* :func:`compare_statsmodels` -- AIC order selection (p = 1..40) and least-squares
  fit of an AR model on 1000 samples of AHC-Bench heave, by
  :mod:`heavecomp.predict.ar` and by statsmodels' ``ar_select_order``/``AutoReg``,
  with the ratio and a check that both give the same order and coefficients.

python-control and statsmodels belong to the ``bench`` extra
(``pip install 'heavecomp[bench]'``) and are imported only when a comparison runs.
Figures are measured side by side in one process, never in unit tests.
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "compare_python_control": "heavecomp.bench.vs_python_control",
    "compare_statsmodels": "heavecomp.bench.vs_statsmodels",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    # lazy: ``import heavecomp.bench.<module>`` does not load the simulation stack
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'heavecomp.bench' has no attribute {name!r}")
