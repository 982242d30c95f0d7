"""BLAS held to one thread around the library's own numerics.

heavecomp's linear algebra is on small matrices (4x4 drives, 100-state AR and Kalman
models, tuning sweeps): a multi-threaded BLAS only spins its threads there, and on a
many-core machine that made a plain script's robust tuning 16 s instead of 1 s. Every
entry point that computes (a run, the tuning) holds BLAS to one thread for its
duration with :func:`one_blas_thread`; the caller's own BLAS setting is restored after.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["one_blas_thread"]

_CONTROLLER: Any = None


@contextmanager
def one_blas_thread() -> Iterator[None]:
    """A context in which every loaded BLAS runs on one thread (~20 us to enter)."""
    global _CONTROLLER
    if _CONTROLLER is None:
        import scipy.linalg  # noqa: F401  (load scipy's BLAS too, so that it is controlled)
        from threadpoolctl import ThreadpoolController

        _CONTROLLER = ThreadpoolController()
    with _CONTROLLER.limit(limits=1, user_api="blas"):
        yield
