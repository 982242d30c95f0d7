"""Accuracy measures of the compensation (paper eq. (29)-(30)) and companions."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from heavecomp._validation import HeavecompInputError

__all__ = ["compensation_accuracy", "rms_efficiency", "RunMetrics", "running_mean_extreme",
           "CrossingHeight", "max_crossing_height"]


def _pair(output: np.ndarray, reference: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    out = np.asarray(output, dtype=float)
    ref = np.asarray(reference, dtype=float)
    if out.shape != ref.shape or out.ndim != 1 or out.size == 0:
        raise HeavecompInputError(
            f"output and reference must be 1-D arrays of the same non-zero length,"
            f" got shapes {out.shape} and {ref.shape}"
        )
    return out, ref


def compensation_accuracy(output: np.ndarray, reference: np.ndarray) -> float:
    """Compensation accuracy of eq. (29) (speed, Hc) or eq. (30) (displacement, Pc).

    ``1 - sum |output - reference| / sum |reference|``, a fraction (0.9161 for 91.61 %).

    Parameters
    ----------
    output : np.ndarray
        Compensation system output: winch speed V_hat [m/s] or displacement H_hat [m].
    reference : np.ndarray
        Crane-tip (point P) speed V or displacement H before compensation, same units.

    Returns
    -------
    float
        The accuracy; 1 is perfect, 0 is as bad as no compensation, < 0 is worse.
    """
    out, ref = _pair(output, reference)
    denom = float(np.sum(np.abs(ref)))
    if denom == 0.0:
        raise HeavecompInputError("reference is identically zero: accuracy is undefined")
    return 1.0 - float(np.sum(np.abs(out - ref))) / denom


def rms_efficiency(output: np.ndarray, reference: np.ndarray) -> float:
    """RMS efficiency ``1 - RMS(output - reference) / RMS(reference)``, a fraction."""
    out, ref = _pair(output, reference)
    denom = float(np.sqrt(np.mean(ref**2)))
    if denom == 0.0:
        raise HeavecompInputError("reference is identically zero: efficiency is undefined")
    return 1.0 - float(np.sqrt(np.mean((out - ref) ** 2))) / denom


@dataclass(frozen=True)
class RunMetrics:
    """Metrics of one closed-loop run over the metric window (AHC-Bench v2).

    Attributes
    ----------
    accuracy : float
        Hc (speed mode, eq. 29) or Pc (displacement mode, eq. 30), a fraction.
    rms_efficiency : float
        1 - RMS(residual)/RMS(crane-tip motion) in the compensated variable, a fraction.
    peak_residual : float
        Largest |residual hook displacement| = |H - H_hat| [m] (both modes): an
        amplitude, from the set position (also :attr:`residual_max_amplitude`).
    residual_significant : float
        Significant residual hook displacement, 4 std(H - H_hat) [m] (both modes): a
        height, crest to trough (also reported as ``residual_significant_height_m``).
    residual_drift : float
        Largest |60 s running mean of H - H_hat| [m]: how far the load wanders from
        where the operator put it (a speed-mode controller that drifts shows here).
    max_stroke : float
        Largest |compensation displacement| used [m].
    max_speed : float
        Largest |compensation speed| of the hook, over the plant's sub-steps [m/s].
    max_pressure : float
        Largest |load pressure|, over the plant's sub-steps [Pa].
    relief_fraction, end_stop_fraction, spool_saturation_fraction : float
        Fraction of controller periods in which a relief valve, the end stop or the
        spool's saturation acted at some sub-step [-].
    speed_limit_fraction, stroke_guard_fraction : float
        Fraction of periods in which the controller clipped its command to the speed
        limit, or to the stroke guard [-].
    limit_fraction : float
        Fraction of periods in which any of these acted [-].
    information_limit : float
        The accuracy (same measure as ``accuracy``) of a winch that tracked the
        optimal causal (Wiener) forecast of the crane tip from the noisy MRU, on the
        true spectrum, perfectly: what no causal controller fed this MRU can beat
        (in expectation). NaN where it was not computed.
    fault_fraction : float
        Fraction of periods the controller spent in its fail-safe after a fault
        (:mod:`heavecomp.control.health`): not compensating [-].
    faults : int
        Faults declared (fail-safe stretches begun) in the metric window [-].
    operator_limited_fraction : float
        Fraction of periods in which the operator's hoisting speed was limited to
        keep the compensation's share of the speed limit [-]
        (:mod:`heavecomp.control.operator`).
    operator_speed : float
        The operator's hoisting speed as delivered [m/s].
    mru_heave_error : float
        RMS of the MRU's heave output less the true crane-tip motion over the metric
        window [m]: the run's measured MRU heave error (a fault injected included).
        NaN where it was not computed. In ``simulate --json`` (``mru_heave_error_m``),
        not in :meth:`report`.
    residual_max_height : float
        Largest crest-to-trough height of the residual H - H_hat [m] (both modes), by
        the zero up-crossing definition of wave heights (:class:`CrossingHeight`):
        the like of :attr:`residual_significant` as the largest wave is of Hs. NaN
        where it was not computed.
    tip_significant : float
        Significant height of the uncompensated crane-tip motion H, 4 std(H) over the
        metric window [m]: what the load would move with no compensation. NaN where
        it was not computed.
    tip_max_height : float
        Largest crest-to-trough height of H over the window [m] (zero up-crossing,
        :class:`CrossingHeight`). NaN where it was not computed.

    Notes
    -----
    The residual figures come in like-for-like pairs: heights (crest to trough)
    ``residual_significant`` (4 std) beside ``residual_max_height``; amplitudes
    :attr:`residual_significant_amplitude` (2 std, from the mean) beside
    :attr:`residual_max_amplitude` (max |H - H_hat|). For a sinusoid of amplitude A:
    significant amplitude sqrt(2) A, max amplitude A, significant height 2 sqrt(2) A,
    max height 2 A.
    """

    accuracy: float
    rms_efficiency: float
    peak_residual: float
    residual_significant: float
    residual_drift: float
    max_stroke: float
    max_speed: float
    max_pressure: float
    relief_fraction: float
    end_stop_fraction: float
    spool_saturation_fraction: float
    speed_limit_fraction: float
    stroke_guard_fraction: float
    limit_fraction: float
    information_limit: float = float("nan")
    fault_fraction: float = 0.0
    faults: int = 0
    operator_limited_fraction: float = 0.0
    operator_speed: float = 0.0
    mru_heave_error: float = float("nan")
    residual_max_height: float = float("nan")
    tip_significant: float = float("nan")
    tip_max_height: float = float("nan")

    @property
    def residual_significant_amplitude(self) -> float:
        """Significant residual amplitude, 2 std(H - H_hat) [m] (half the height)."""
        return 0.5 * self.residual_significant

    @property
    def residual_max_amplitude(self) -> float:
        """Largest |H - H_hat| [m]: :attr:`peak_residual` under its amplitude name."""
        return self.peak_residual

    def as_dict(self) -> dict[str, float]:
        """The metrics as a plain dict (SI units)."""
        return asdict(self)

    def report(self) -> dict[str, float]:
        """The metrics in the units of reports and ``--json`` (%, m, m/min, bar)."""
        return {
            "accuracy_pct": 100.0 * self.accuracy,
            "information_limit_pct": 100.0 * self.information_limit,
            "rms_efficiency_pct": 100.0 * self.rms_efficiency,
            "peak_residual_m": self.peak_residual,
            "residual_significant_m": self.residual_significant,
            "residual_significant_height_m": self.residual_significant,
            "residual_max_height_m": self.residual_max_height,
            "residual_significant_amplitude_m": self.residual_significant_amplitude,
            "residual_max_amplitude_m": self.residual_max_amplitude,
            "tip_significant_m": self.tip_significant,
            "tip_max_height_m": self.tip_max_height,
            "residual_drift_m": self.residual_drift,
            "max_stroke_m": self.max_stroke,
            "max_speed_m_per_min": 60.0 * self.max_speed,
            "max_pressure_bar": self.max_pressure / 1e5,
            "relief_fraction": self.relief_fraction,
            "end_stop_fraction": self.end_stop_fraction,
            "spool_saturation_fraction": self.spool_saturation_fraction,
            "speed_limit_fraction": self.speed_limit_fraction,
            "stroke_guard_fraction": self.stroke_guard_fraction,
            "limit_fraction": self.limit_fraction,
            "fault_fraction": self.fault_fraction,
            "faults": self.faults,
            "operator_limited_fraction": self.operator_limited_fraction,
            "operator_speed_m_per_min": 60.0 * self.operator_speed,
        }


def running_mean_extreme(x: np.ndarray, window: int) -> float:
    """Largest |mean| of ``x`` over any ``window`` consecutive samples (0 if too short)."""
    x = np.asarray(x, dtype=float)
    if window < 1 or len(x) < window:
        return 0.0
    c = np.concatenate([[0.0], np.cumsum(x)])
    return float(np.max(np.abs(c[window:] - c[:-window])) / window)


class CrossingHeight:
    """The largest crest-to-trough height of a record fed in pieces (zero up-crossing).

    As for waves (DNV-RP-C205 3.2.1): the record is cut at its zero up-crossings
    (``x[i-1] < 0 <= x[i]``; level 0 is the set position, the residual and the tip
    motion are deviations from it) and a wave's height is its max - min. The pieces
    before the first and after the last crossing count too, so a record that never
    crosses has its range. Fed in pieces (:meth:`add`), it gives what one
    :meth:`add` of the whole record gives, exactly (only max, min and comparisons);
    it holds three numbers between pieces.
    """

    def __init__(self) -> None:
        self._prev = math.nan  # the last sample fed (NaN: none yet)
        self._hi = -math.inf  # max and min of the wave still open [m]
        self._lo = math.inf
        self._best = 0.0  # the largest closed wave [m]

    def add(self, x: np.ndarray) -> None:
        """Fold in the next samples of the record."""
        x = np.asarray(x, dtype=float)
        if x.size == 0:
            return
        before = np.concatenate([[self._prev], x[:-1]])
        starts = np.flatnonzero((before < 0.0) & (x >= 0.0))  # NaN < 0 is False
        head = x[:starts[0]] if starts.size else x
        if head.size:
            self._hi = max(self._hi, float(head.max()))
            self._lo = min(self._lo, float(head.min()))
        if starts.size:
            self._close()
            rest = x[starts[0]:]
            idx = starts - starts[0]
            hi = np.maximum.reduceat(rest, idx)
            lo = np.minimum.reduceat(rest, idx)
            if hi.size > 1:
                self._best = max(self._best, float(np.max(hi[:-1] - lo[:-1])))
            self._hi, self._lo = float(hi[-1]), float(lo[-1])
        self._prev = float(x[-1])

    def _close(self) -> None:
        if self._hi >= self._lo:
            self._best = max(self._best, self._hi - self._lo)

    @property
    def value(self) -> float:
        """The largest height of everything fed, the wave still open included [m]."""
        return max(self._best, self._hi - self._lo) if self._hi >= self._lo else self._best


def max_crossing_height(x: np.ndarray) -> float:
    """Largest crest-to-trough height of ``x`` by zero up-crossing [m] (:class:`CrossingHeight`)."""
    h = CrossingHeight()
    h.add(x)
    return h.value
