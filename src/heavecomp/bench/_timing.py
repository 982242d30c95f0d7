"""Wall-clock timing shared by the benchmarks: the median of a few repeats."""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable
from typing import TypeVar

from heavecomp._validation import HeavecompInputError

__all__ = ["median_time", "require_repeats"]

T = TypeVar("T")


def require_repeats(name: str, value: object) -> int:
    """Return ``value`` as int, or raise unless it is a whole number >= 1."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise HeavecompInputError(f"{name} must be a whole number >= 1, got {value!r}")
    return value


def median_time(
    fn: Callable[[], T], repeats: int, budget_s: float = math.inf
) -> tuple[float, T]:
    """Call ``fn`` ``repeats`` times; return the median wall time [s] and the last result.

    The median, not the minimum or the mean: on a shared machine it is robust to the
    odd slow repeat and does not reward a lucky one. Repeats stop early once
    ``budget_s`` seconds have been spent (after at least 3 calls, or 1 if
    ``repeats`` < 3), so that a loaded machine does not stretch a benchmark.
    """
    times: list[float] = []
    result = None
    for i in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
        if i + 1 >= min(3, repeats) and sum(times) > budget_s:
            break
    return statistics.median(times), result  # type: ignore[return-value]
