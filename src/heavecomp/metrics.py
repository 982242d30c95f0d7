"""Accuracy measures of the compensation (paper eq. (29)-(30)) and companions."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from heavecomp._validation import HeavecompInputError

__all__ = ["compensation_accuracy", "rms_efficiency", "RunMetrics"]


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
    """Metrics of one closed-loop run over the metric window (AHC-Bench).

    Attributes
    ----------
    accuracy : float
        Hc (speed mode, eq. 29) or Pc (displacement mode, eq. 30), a fraction.
    rms_efficiency : float
        1 - RMS(residual)/RMS(crane-tip motion) in the compensated variable, a fraction.
    peak_residual : float
        Largest |load displacement| = |H - H_hat| [m] (both modes).
    max_stroke : float
        Largest |compensation displacement| used [m].
    max_speed : float
        Largest |compensation speed| used [m/s].
    limit_fraction : float
        Fraction of samples with the command at a speed or stroke limit [-].
    max_pressure : float
        Largest |load pressure| [Pa].
    """

    accuracy: float
    rms_efficiency: float
    peak_residual: float
    max_stroke: float
    max_speed: float
    limit_fraction: float
    max_pressure: float

    def as_dict(self) -> dict[str, float]:
        """The metrics as a plain dict (SI units)."""
        return asdict(self)
