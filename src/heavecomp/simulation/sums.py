"""The AHC-Bench metrics of a run, as running sums over its pieces.

:class:`MetricSums` folds a run's traces into the metrics one piece at a time (a long
run, :func:`heavecomp.simulation.stream.simulate_long`) or all at once
(:func:`metrics_of`): the same numbers either way.
"""

from __future__ import annotations

import numba
import numpy as np

from heavecomp._validation import HeavecompInputError
from heavecomp.metrics import CrossingHeight, RunMetrics, running_mean_extreme
from heavecomp.scenarios import Scenario
from heavecomp.simulation.setup import (
    FAULT,
    LIMIT_BITS,
    OPERATOR_LIMITED,
    SPEED_LIMIT,
    STROKE_GUARD,
    RunSetup,
    Traces,
)
from heavecomp.simulation.signals import TipMotion

__all__ = ["MetricSums", "metrics_of", "information_limit_predictor"]


class MetricSums:
    """Running sums of the AHC-Bench metrics over the metric window.

    Feed consecutive pieces of a run with :meth:`add`; :meth:`metrics` gives the
    metrics of everything added. :func:`metrics_of` is
    this class fed the whole run at once, so pieces and whole give the same
    numbers (up to the summation order, ~1e-12 relative).

    Parameters
    ----------
    setup : RunSetup
        The run (scenario: mode, metric window, operator, delay).
    information_limit : bool
        Also compute the information limit (the Wiener forecast's accuracy,
        :attr:`heavecomp.metrics.RunMetrics.information_limit`).
    drift_window : float
        Length of the running mean of the residual for the drift [s].
    """

    def __init__(self, setup: RunSetup, information_limit: bool = True,
                 drift_window: float = 60.0) -> None:
        sc = setup.scenario
        self.sc = sc
        self.k0 = int(round(sc.t_metric / sc.system.dt))
        self.k1 = int(round(sc.t_metric_end / sc.system.dt)) + 1
        self.abs_err = self.abs_ref = self.sq_err = self.sq_ref = 0.0
        self.count = 0
        self.limits = {bit: 0 for bit in (1, 2, 4, SPEED_LIMIT, STROKE_GUARD, FAULT,
                                          OPERATOR_LIMITED)}
        self.any_limit = 0
        self.operator_speed = sc.operator_speed  # as delivered (set by the run) [m/s]
        self.faults = 0  # fail-safe stretches begun in the window
        self._in_fault = False
        self.peak = self.stroke = self.speed = self.pressure = 0.0
        self.res_sum = self.res_sq = 0.0
        self.window = max(1, int(round(drift_window / sc.system.dt)))
        self.res_tail = np.zeros(0)
        self.drift = 0.0
        self.res_height = CrossingHeight()  # the residual's largest height, streamed
        self.tip_sum = self.tip_sq = 0.0  # sums of z and z^2 over the window
        self.tip_height = CrossingHeight()
        self.wiener = information_limit_predictor(sc) if information_limit else None
        self.info_err = 0.0
        self.mru_sq = 0.0  # sum of (z_meas - z)^2 over the window [m^2]
        self.z_tail = np.zeros(0)  # MRU samples before the piece (the FIR's memory)
        self.fc_tail = np.zeros(0)  # forecasts made before the piece, still to come true

    def add(self, k0: int, tr: Traces, motion: TipMotion) -> None:
        """Fold in samples k0 .. k0 + len(tr.y) - 1 (traces and the tip motion)."""
        sc = self.sc
        n_piece = len(tr.y)
        fc = self._forecasts(motion) if self.wiener is not None else None
        lo = max(self.k0, k0)
        hi = min(self.k1, k0 + n_piece)
        if hi <= lo:
            return
        j0, j1 = lo - k0, hi - k0
        (abs_err, abs_ref, sq_err, sq_ref, peak, res_sum, res_sq, stroke, speed, pressure,
         residual) = _piece_sums(tr.y, tr.v, motion.z, motion.vz, tr.v_peak, tr.p_peak, j0, j1,
                                 lo, sc.system.dt, sc.system.delay, sc.t_on, self.operator_speed,
                                 sc.speed_mode)
        self.abs_err += abs_err
        self.abs_ref += abs_ref
        self.sq_err += sq_err
        self.sq_ref += sq_ref
        self.count += hi - lo
        flags = tr.flags[j0:j1]
        for bit in self.limits:
            self.limits[bit] += int(np.count_nonzero(flags & bit))
        self.any_limit += int(np.count_nonzero(flags & LIMIT_BITS))
        fault = (flags & FAULT) != 0
        if fault.size:
            self.faults += int(np.count_nonzero(fault[1:] & ~fault[:-1]))
            self.faults += int(bool(fault[0]) and not self._in_fault)
            self._in_fault = bool(fault[-1])
        self.peak = max(self.peak, peak)
        self.res_sum += res_sum
        self.res_sq += res_sq
        both = np.concatenate([self.res_tail, residual])
        self.drift = max(self.drift, running_mean_extreme(both, self.window))
        self.res_tail = both[-(self.window - 1):] if self.window > 1 else np.zeros(0)
        self.res_height.add(residual)
        self.stroke = max(self.stroke, stroke)
        self.speed = max(self.speed, speed)
        self.pressure = max(self.pressure, pressure)
        j = slice(j0, j1)
        tip = np.asarray(motion.z[j], dtype=float)
        self.tip_sum += float(np.sum(tip))
        self.tip_sq += float(np.dot(tip, tip))
        self.tip_height.add(tip)
        self.mru_sq += float(np.sum((motion.z_meas[j] - motion.z[j]) ** 2))
        ref = motion.vz[j] if sc.speed_mode else motion.z[j]
        if fc is not None:
            est = fc[0][j] if not sc.speed_mode else fc[1][j]
            self.info_err += float(np.sum(np.abs(est - ref)))

    def _forecasts(self, motion: TipMotion) -> tuple[np.ndarray, np.ndarray]:
        """The Wiener estimates of (z, dz/dt) at each sample of the piece.

        The estimate for t_k is the forecast made at t_(k-h) from the MRU samples up
        to it (h: the information horizon of :func:`information_limit_predictor`).
        """
        from scipy.signal import fftconvolve

        wp = self.wiener
        zm = np.concatenate([self.z_tail, motion.z_meas])
        n_new = len(motion.z_meas)
        pos = fftconvolve(zm, wp.w_pos)[len(self.z_tail):len(zm)]
        vel = fftconvolve(zm, wp.w_vel)[len(self.z_tail):len(zm)]
        self.z_tail = zm[-(len(wp.w_pos) - 1):]
        # made h samples before its target: the horizon less the MRU's latency (the
        # forecast starts from the motion the latest sample measured, latency earlier)
        h = int(round((wp.horizon - _forecast_lag(self.sc.system.mru)) / wp.dt))
        both = np.concatenate([self.fc_tail, np.column_stack([pos, vel]).ravel()])
        both = both.reshape(-1, 2)
        if len(both) < n_new + h:  # the start of the run: no forecast yet
            both = np.vstack([np.full((n_new + h - len(both), 2), np.nan), both])
        est = both[len(both) - n_new - h:len(both) - h]
        self.fc_tail = both[len(both) - h:].ravel()
        return est[:, 0], est[:, 1]

    def metrics(self) -> RunMetrics:
        """The metrics of everything added (eq. 29/30 and companions)."""
        if self.count == 0 or self.abs_ref == 0.0:
            raise HeavecompInputError("no motion in the metric window: metrics are undefined")
        n = self.count
        var = max(self.res_sq / n - (self.res_sum / n) ** 2, 0.0)
        tip_var = max(self.tip_sq / n - (self.tip_sum / n) ** 2, 0.0)
        return RunMetrics(
            accuracy=1.0 - self.abs_err / self.abs_ref,
            rms_efficiency=1.0 - float(np.sqrt(self.sq_err / self.sq_ref)),
            peak_residual=self.peak,
            residual_significant=4.0 * float(np.sqrt(var)),
            residual_drift=self.drift,
            max_stroke=self.stroke,
            max_speed=self.speed,
            max_pressure=self.pressure,
            relief_fraction=self.limits[1] / n,
            end_stop_fraction=self.limits[2] / n,
            spool_saturation_fraction=self.limits[4] / n,
            speed_limit_fraction=self.limits[SPEED_LIMIT] / n,
            stroke_guard_fraction=self.limits[STROKE_GUARD] / n,
            limit_fraction=self.any_limit / n,
            fault_fraction=self.limits[FAULT] / n,
            faults=self.faults,
            operator_limited_fraction=self.limits[OPERATOR_LIMITED] / n,
            operator_speed=self.operator_speed,
            information_limit=(1.0 - self.info_err / self.abs_ref) if self.wiener is not None
            else float("nan"),
            mru_heave_error=float(np.sqrt(self.mru_sq / n)),
            residual_max_height=self.res_height.value,
            tip_significant=4.0 * float(np.sqrt(tip_var)),
            tip_max_height=self.tip_height.value,
        )


@numba.njit(cache=True, error_model="numpy")
def _piece_sums(y, v, z, vz, v_peak, p_peak, j0, j1, k_lo, dt, delay, t_on, op_speed,
                speed_mode):
    """One pass over samples j0 .. j1 - 1 of a piece (sample index k_lo at j0).

    The compensation output (y or v less the operator's travel as delivered, i.e.
    tau late) against the crane tip (z or dz/dt): sums of |error|, |reference| and
    their squares (eq. 29-30), the load's residual displacement z - y_c (peak, sum,
    sum of squares, and the samples, for the drift), the largest stroke |y_c|, hook
    speed and load pressure.
    """
    n = j1 - j0
    residual = np.empty(n)
    abs_err = abs_ref = sq_err = sq_ref = 0.0
    peak = res_sum = res_sq = stroke = speed = pressure = 0.0
    for i in range(n):
        j = j0 + i
        t = (k_lo + i) * dt - delay  # the operator's travel as delivered
        op_y = op_speed * (t - t_on) if t >= t_on else 0.0
        op_v = op_speed if t >= t_on else 0.0
        y_c = y[j] - op_y
        if speed_mode:
            out = v[j] - op_v
            ref = vz[j]
        else:
            out = y_c
            ref = z[j]
        err = out - ref
        abs_err += abs(err)
        abs_ref += abs(ref)
        sq_err += err * err
        sq_ref += ref * ref
        r = z[j] - y_c
        residual[i] = r
        peak = max(peak, abs(r))
        res_sum += r
        res_sq += r * r
        stroke = max(stroke, abs(y_c))
        speed = max(speed, v_peak[j])
        pressure = max(pressure, p_peak[j])
    return (abs_err, abs_ref, sq_err, sq_ref, peak, res_sum, res_sq, stroke, speed, pressure,
            residual)


def information_limit_predictor(scenario: Scenario):
    """The Wiener predictor behind the information limit of ``scenario`` (cached).

    A winch position at t_k depends on commands sent before t_k - tau, so on MRU
    samples up to t_(k-m-1) (tau = (m + f) dt): the forecast horizon is (m + 1) dt,
    plus the MRU's latency (those samples measure the motion that much earlier). An
    inertial MRU: the forecast from its heave output with its filter, latency and error
    spectrum (:meth:`heavecomp.predict.wiener.WienerPredictor.from_measurement`), its
    latency part of the filter, so the horizon is (m + 1) dt.
    """
    from heavecomp.delay import DeadTime
    from heavecomp.simulation.signals import _wiener

    sc = scenario
    sy = sc.system
    horizon = (DeadTime(sy.delay, sy.dt).whole + 1) * sy.dt + _forecast_lag(sy.mru)
    return _wiener(sc.sea, sy.vessel, sy.dt, sy.mru.white_noise, horizon,
                   sy.mru.inertial(sy.dt))


def _forecast_lag(mru) -> float:
    """The lag added to the information limit's horizon [s]: the MRU's latency, except an
    inertial MRU's (its transfer carries it)."""
    return 0.0 if mru.model == "inertial" else mru.latency


def metrics_of(setup: RunSetup, tr: Traces, information_limit: bool = True) -> RunMetrics:
    """AHC-Bench metrics of traces ``tr`` over the metric window.

    The same computation as a long run's, fed the whole run at once (:class:`MetricSums`).
    """
    sums = MetricSums(setup, information_limit)
    sums.operator_speed = tr.operator_speed
    sums.add(0, tr, setup.motion)
    return sums.metrics()
