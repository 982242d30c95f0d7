"""Sensor faults injected into a simulated run, and what the controller made of them.

:class:`heavecomp.scenarios.SensorFault` (a part of a run's scenario) corrupts the MRU's
output over a time window, as a real sensor or its link fails:

* ``dropout``: no samples (NaN: lost datagrams, a cable pulled);
* ``spike``: a burst of outliers, alternately ``+size`` and ``-size`` metres off the
  true reading (interference, a corrupted link);
* ``frozen``: the output sticks at the reading it had when the fault began (a hung
  sensor still sending its last value);
* ``bias``: the reading is offset by ``size`` metres (a sensor that lost its
  reference or re-initialised).

The controller's self-check (:mod:`heavecomp.control.health`) refuses such samples
(gate), declares an MRU fault once no fresh sample arrived for its ``stale_time``,
holds, ramps to the holding spool and re-engages when the samples are good again.
:func:`fault_report` measures that from the run's traces: when the fault was
detected, how long the fail-safe lasted, the peak residual and when compensation
was back. A bias below the plausibility gate's jump limit cannot be told from
motion by one sensor and is compensated as motion (the report then shows no fault).
"""

from __future__ import annotations

import math

import numpy as np

from heavecomp._validation import HeavecompInputError
from heavecomp.scenarios import FAULT_KINDS, SensorFault  # noqa: F401  (re-exported)

__all__ = ["FAULT_KINDS", "SensorFault", "FaultInjector", "fault_report"]

class FaultInjector:
    """Applies a :class:`SensorFault` to consecutive pieces of a run's MRU samples.

    The pieces must come in order (a long run's chunks); a frozen output keeps
    the value of the sample at the fault's start across pieces.
    """

    def __init__(self, fault: SensorFault, dt: float) -> None:
        self.fault = fault
        self.k0 = int(math.ceil(fault.start / dt - 1e-9))
        self.k1 = int(math.ceil(fault.end / dt - 1e-9))
        self.held = math.nan

    def apply(self, z_meas: np.ndarray, k0: int) -> np.ndarray:
        """The samples ``k0 .. k0 + len - 1`` of ``z_meas`` [m] as the faulty MRU sends
        them (a copy where the fault acts, else ``z_meas`` itself)."""
        lo, hi = max(self.k0, k0), min(self.k1, k0 + len(z_meas))
        if hi <= lo:
            return z_meas
        z = np.array(z_meas, dtype=float)
        j = slice(lo - k0, hi - k0)
        kind, size = self.fault.kind, self.fault.size
        if kind == "dropout":
            z[j] = np.nan
        elif kind == "spike":
            sign = np.where((np.arange(lo, hi) - self.k0) % 2 == 0, 1.0, -1.0)
            z[j] += size * sign
        elif kind == "bias":
            z[j] += size
        else:  # frozen
            if lo == self.k0:
                self.held = float(z[lo - k0])
            z[j] = self.held
        return z


def fault_report(fault: SensorFault, t: np.ndarray, residual: np.ndarray,
                 flags: np.ndarray, fault_bit: int, settle: float = 10.0,
                 displacement: np.ndarray | None = None) -> dict:
    """What the controller made of ``fault``, from a run's traces.

    Parameters
    ----------
    fault : SensorFault
    t, residual : np.ndarray
        Sample times [s] and the compensated variable's residual (hook displacement
        [m] or speed [m/s]) of the run: recovery and ``peak_residual`` are its.
    flags : np.ndarray
        The run's flags (:attr:`heavecomp.simulation.setup.Traces.flags`).
    fault_bit : int
        The flags' FAULT bit.
    settle : float
        The residual counts as recovered once it stays within 1.5 times the peak
        |residual| of the 60 s before the fault for ``settle`` seconds [s].
    displacement : np.ndarray or None
        The load's residual displacement [m] (speed mode: its peak from the start to
        recovery is reported too, ``peak_displacement_m``).

    Returns
    -------
    dict
        ``detected_s`` (first fail-safe period after the start, relative to the start;
        None: never), ``failsafe_s`` (time in the fail-safe), ``reengaged_s`` (end of
        the last fail-safe stretch after the fault's end, relative to the end),
        ``recovered_s`` (relative to the end; None: not within the run),
        ``peak_residual`` (from the start to recovery), ``baseline_peak_residual``
        (the 60 s before), ``fault_stretches``.
    """
    dt = float(t[1] - t[0])
    in_fault = (flags & fault_bit) != 0
    after = t >= fault.start
    det = np.flatnonzero(in_fault & after)
    before = (t >= fault.start - 60.0) & (t < fault.start)
    if not before.any():
        raise HeavecompInputError("--fault-at: leave at least 60 s of compensation before"
                                  " the fault (the report compares with them)")
    base = float(np.max(np.abs(residual[before])))
    edges = np.flatnonzero(np.diff(in_fault.astype(np.int8)) == -1)  # fail-safe ends
    ends = edges[t[edges] >= fault.start]
    reengaged = float(t[ends[-1] + 1] - fault.end) if ends.size else None
    # recovered: from the fault's end (or the last re-engagement) on, within the baseline
    # for `settle` seconds
    n_settle = max(1, int(round(settle / dt)))
    ok = (np.abs(residual) <= 1.5 * base) & ~in_fault
    start_k = int(np.searchsorted(t, fault.end))
    if ends.size:
        start_k = max(start_k, int(ends[-1]) + 1)
    recovered = None
    run = 0
    for k in range(start_k, len(t)):
        run = run + 1 if ok[k] else 0
        if run >= n_settle:
            recovered = float(t[k - n_settle + 1] - fault.end)
            break
    stop = len(t) if recovered is None else int(np.searchsorted(t, fault.end + recovered))
    window = slice(int(np.searchsorted(t, fault.start)), max(stop, start_k + 1))
    starts = np.flatnonzero(np.diff(in_fault.astype(np.int8)) == 1)
    return {
        "kind": fault.kind,
        "start_s": fault.start,
        "duration_s": fault.duration,
        "size_m": fault.size if fault.kind in ("spike", "bias") else None,
        "detected_s": float(t[det[0]] - fault.start) if det.size else None,
        "failsafe_s": float(np.count_nonzero(in_fault & after) * dt),
        "fault_stretches": int(np.count_nonzero(t[starts + 1] >= fault.start)),
        "reengaged_s": reengaged,
        "recovered_s": recovered,
        "peak_residual": float(np.max(np.abs(residual[window]))),
        "baseline_peak_residual": base,
        "peak_displacement_m": None if displacement is None
        else float(np.max(np.abs(displacement[window]))),
    }
