"""Real-time helpers: a deadline schedule, timing statistics, rate-limited logging.

The schedule is absolute: period k starts at ``t0 + k T`` on
:func:`time.perf_counter` (CLOCK_MONOTONIC on Linux, shared by all processes of
the machine), so that errors never accumulate. Waiting sleeps until ``spin``
seconds before the start (the operating system's sleep overshoots by tens to
hundreds of microseconds) and then spins on the clock.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np

__all__ = [
    "wait_until", "DeadlineSchedule", "RingStats", "TimingStats", "RateLimitedLog",
    "set_realtime", "set_normal",
]

RT_PRIORITY = 20  # SCHED_FIFO priority of the loops with ``--realtime`` (1..99)


def set_realtime(priority: int = RT_PRIORITY) -> str:
    """Put the calling thread under SCHED_FIFO at ``priority``; say what happened.

    Linux only, and only with the privilege (root or CAP_SYS_NICE); otherwise the
    thread stays as it was and the returned line says why. The loops spin at most
    ``spin`` per period, so they leave the CPU to others most of the time.
    """
    import os

    if not hasattr(os, "sched_setscheduler"):
        return "not available on this platform"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as exc:
        return f"not granted ({exc.strerror or exc})"
    return f"SCHED_FIFO {priority}"


def set_normal() -> None:
    """Put the calling thread back under the normal time-sharing policy."""
    import os

    if hasattr(os, "sched_setscheduler"):
        try:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass


def wait_until(target: float, spin: float = 1e-3) -> float:
    """Sleep, then spin, until ``time.perf_counter() >= target``; return the time then [s].

    Parameters
    ----------
    target : float
        The moment to wait for, on the :func:`time.perf_counter` clock [s].
    spin : float
        How long before ``target`` sleeping stops and spinning starts [s].
    """
    now = time.perf_counter()
    if target - now > spin:
        time.sleep(target - now - spin)
    now = time.perf_counter()
    while now < target:
        now = time.perf_counter()
    return now


class DeadlineSchedule:
    """Fixed-period schedule ``t0 + k T`` with overrun handling.

    :meth:`next` waits for the next period's start. A period whose work ran past
    its deadline (the next period's start) is a *deadline miss*; when the loop
    falls a whole period or more behind, the missed periods are *skipped* (not
    run in a burst) and the schedule goes on from the current slot.

    Parameters
    ----------
    period : float
        T [s].
    t0 : float
        Start of period 0 on the :func:`time.perf_counter` clock [s].
    spin : float
        Busy-wait before each start [s] (see :func:`wait_until`).
    """

    def __init__(self, period: float, t0: float, spin: float = 1e-3) -> None:
        self.period = float(period)
        self.t0 = float(t0)
        self.spin = float(spin)
        self.k = -1
        self.misses = 0
        self.skipped = 0

    @property
    def scheduled(self) -> float:
        """Scheduled start of the current period [s]."""
        return self.t0 + self.k * self.period

    def next(self) -> tuple[int, float, float]:
        """Wait for the next period: (index k, scheduled start, actual start) [-, s, s]."""
        self.k += 1
        target = self.t0 + self.k * self.period
        now = time.perf_counter()
        if now - target >= self.period:  # a whole period (or more) behind: skip
            k_now = int(math.floor((now - self.t0) / self.period))
            self.skipped += k_now - self.k
            self.k = k_now
            target = self.t0 + self.k * self.period
        start = wait_until(target, self.spin) if now < target else now
        return self.k, target, start

    def finish(self) -> bool:
        """Record the end of the current period's work; True if it missed its deadline."""
        late = time.perf_counter() > self.t0 + (self.k + 1) * self.period
        self.misses += late
        return late


class RingStats:
    """The last ``capacity`` values of a quantity, plus its exact maximum over all.

    Parameters
    ----------
    capacity : int
        Number of values kept for the percentiles [-].
    """

    def __init__(self, capacity: int) -> None:
        self.values = np.zeros(max(int(capacity), 1))
        self.n = 0
        self.max = 0.0

    def add(self, x: float) -> None:
        """Record one value."""
        self.values[self.n % self.values.size] = x
        self.n += 1
        if x > self.max:
            self.max = x

    def summary(self, scale: float = 1.0) -> TimingStats:
        """Median, 99th percentile and maximum, times ``scale``."""
        if self.n == 0:
            return TimingStats(0, math.nan, math.nan, math.nan)
        v = self.values[: min(self.n, self.values.size)]
        return TimingStats(
            self.n,
            scale * float(np.median(v)),
            scale * float(np.percentile(v, 99.0)),
            scale * self.max,
        )


@dataclass(frozen=True)
class TimingStats:
    """Distribution of a timing quantity.

    Attributes
    ----------
    count : int
        Number of values [-].
    median, p99, max : float
        Median, 99th percentile and maximum, in the unit the caller chose (the
        live summary uses microseconds).
    """

    count: int
    median: float
    p99: float
    max: float

    def as_dict(self) -> dict[str, float | int | None]:
        """Fields by name; NaN (no data) as None."""
        return {
            k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in self.__dict__.items()
        }


class RateLimitedLog:
    """Log anomalies by kind, at most one line per kind per ``interval``.

    The first occurrence of a kind is logged at once; later ones are counted and
    reported with the next line of that kind ("... (+41 more since the last
    report)").

    Parameters
    ----------
    logger : logging.Logger
        Where the lines go.
    interval : float
        Minimum time between two lines of one kind [s].
    """

    def __init__(self, logger: logging.Logger, interval: float = 1.0) -> None:
        self.logger = logger
        self.interval = float(interval)
        self._last: dict[str, float] = {}
        self._pending: dict[str, int] = {}

    def warn(self, kind: str, message: str, level: int = logging.WARNING) -> None:
        """Count one anomaly of ``kind``; log it unless one was logged recently."""
        now = time.monotonic()
        if now - self._last.get(kind, -math.inf) < self.interval:
            self._pending[kind] = self._pending.get(kind, 0) + 1
            return
        more = self._pending.pop(kind, 0)
        suffix = f" (+{more} more since the last report)" if more else ""
        self.logger.log(level, "%s: %s%s", kind, message, suffix)
        self._last[kind] = now
