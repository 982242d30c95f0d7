"""Control of the AHC winch: digital PID, its tuning, and the Smith predictor."""

from heavecomp.control.pid import PID, PIDGains
from heavecomp.control.smith import SmithPredictor
from heavecomp.control.tuning import TuningReport, tune_pid

__all__ = ["PID", "PIDGains", "SmithPredictor", "TuningReport", "tune_pid"]
