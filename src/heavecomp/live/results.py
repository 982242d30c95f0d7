"""What a live run produces: the per-period trace and the summary."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from heavecomp.live.timing import TimingStats

__all__ = ["LiveTrace", "LiveSummary", "LiveResult"]


@dataclass(frozen=True)
class LiveTrace:
    """Per-period record of a run (the first ``trace_capacity`` periods).

    Attributes
    ----------
    t : np.ndarray
        Period start relative to the schedule's t0 [s].
    u : np.ndarray
        Command sent [-].
    mode : np.ndarray
        :class:`heavecomp.live.runtime.Mode` value of the period [-].
    mru_age : np.ndarray
        Time since the newest usable MRU sample was received, at the period start
        (a multiple of the period; inf: none yet) [s].
    """

    t: np.ndarray
    u: np.ndarray
    mode: np.ndarray
    mru_age: np.ndarray


@dataclass(frozen=True)
class LiveSummary:
    """What a live run did, for the table and ``--json`` (times as named).

    Attributes
    ----------
    controller : str
        Controller name.
    settings : dict
        Mode, format, period [s], train [s], hold/ramp times [s], ports.
    wall_s : float
        Run time from the first period to the end [s].
    periods, skipped_periods, deadline_misses : int
        Periods run, periods skipped after an overrun, periods whose work ended
        after the next period's scheduled start [-].
    jitter_us, step_us, work_us : TimingStats
        |actual - scheduled| period start, controller ``step()`` compute time,
        and the whole period's work [us].
    mru_age_ms : TimingStats
        Age of the MRU sample when ``step()`` used it: period start minus the
        sample's timestamp [ms] (heavecomp format only; meaningful when sender and
        receiver share a clock, as with ``--simulate``).
    engage_ms : float or None
        Time the first (background) engage took [ms].
    engaged_at_s : float or None
        When compensation was first engaged, since the start [s].
    mru, winch : dict
        :class:`~heavecomp.live.tracking.StreamStats` of the two input streams.
    commands : dict
        sent, send_errors, clipped, nonfinite (replaced), u_min_sent, u_max_sent,
        u_min, u_max, u_hold.
    safety : dict
        hold/ramp/safe entries, retrainings started, resumes (re-engaged after a
        retraining), controller faults and the first fault's reason, steps that
        reused the previous MRU sample (none arrived in that period), periods
        spent in each mode.
    stop_reason : str
        "duration", "interrupt", "signal", "stop requested" or "immediate".
    version : str
        heavecomp version.
    """

    controller: str
    settings: dict
    wall_s: float
    periods: int
    skipped_periods: int
    deadline_misses: int
    jitter_us: TimingStats
    step_us: TimingStats
    work_us: TimingStats
    mru_age_ms: TimingStats
    engage_ms: float | None
    engaged_at_s: float | None
    mru: dict
    winch: dict
    commands: dict
    safety: dict
    stop_reason: str
    version: str

    def as_dict(self) -> dict:
        """A JSON-ready dictionary."""
        out: dict = {}
        for k, v in self.__dict__.items():
            out[k] = v.as_dict() if isinstance(v, TimingStats) else v
        return out


@dataclass(frozen=True)
class LiveResult:
    """Summary and trace of one run."""

    summary: LiveSummary
    trace: LiveTrace
