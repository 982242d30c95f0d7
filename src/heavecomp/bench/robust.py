"""Benchmark of the robust controller design at a long dead time, from a cold cache.

:func:`bench_robust_design` times the design that ``heavecomp simulate --mode
displacement --controller recommended --delay 5`` makes on its first run: the
section-4.2 tuning and the robust detuning (``robust_tuning``, up to 5 model-error
sets x 16 detunings x 7 models of :func:`heavecomp.control.margins.robust_gains`), with
the disk cache off and the in-process memos of the design cleared. Issue 18's target:
< 10 s at tau = 5 s (it was ~10 min with the dense eigenvalue problems).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any

__all__ = ["bench_robust_design"]


def _robust_tuning() -> Callable[..., Any]:
    """The design function (:func:`heavecomp.control.build.robust_tuning`)."""
    from heavecomp.control.build import robust_tuning

    return robust_tuning


def bench_robust_design(delay: float = 5.0, speed: bool = False) -> dict[str, Any]:
    """Time the robust design of the default winch at dead time ``delay`` [s], cold.

    Parameters
    ----------
    delay : float
        Loop dead time [s] (dt = 0.01 s).
    speed : bool
        Speed mode (True) or displacement mode (False, the target's).

    Returns
    -------
    dict
        ``robust_design_s`` (tuning and robust detuning, no cache) [s], ``delay_s``,
        ``mode`` and ``note`` (the design's log line: the detuning chosen).
    """
    from heavecomp import caches
    from heavecomp.hydraulics import HydraulicWinch

    robust_tuning = _robust_tuning()  # importing it registers its memos
    old = os.environ.get("HEAVECOMP_NO_DISK_CACHE")
    os.environ["HEAVECOMP_NO_DISK_CACHE"] = "1"
    try:
        caches.clear("tuned", "robust_tuning")
        t0 = time.perf_counter()
        report = robust_tuning(HydraulicWinch(), delay, 0.01, speed)
        wall = time.perf_counter() - t0
    finally:
        if old is None:
            del os.environ["HEAVECOMP_NO_DISK_CACHE"]
        else:
            os.environ["HEAVECOMP_NO_DISK_CACHE"] = old
        caches.clear("tuned", "robust_tuning")  # nothing computed cold stays behind
    return {"robust_design_s": wall, "delay_s": delay,
            "mode": "speed" if speed else "displacement", "note": report.log[-1]}
