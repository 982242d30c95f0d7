"""The AHC controllers of the paper and the bound: PID, + Smith, + AR, oracle.

One structure, configured by :class:`ControllerConfig`:

    reference r  (measured | AR forecast tau ahead | true future)
    feedback  f = y + [Smith correction G u - G e^{-tau s} u]
    command   u = PID(r - f) + [feedforward of the reference speed]

followed by the safety layer every controller has: the command is clipped to
the range that keeps the hook within the specified speed (the drive model's
steady speed plus the measured excess of the real drive over the model,
:func:`heavecomp.control.kernels.speed_limits`), and slowed to zero before the
Smith model's predicted compensation displacement reaches the stroke limit. In
speed mode a slow position correction keeps the load where the operator put it
(:func:`heavecomp.control.kernels.position_hold`). Compensation is switched on
and off without a bump: the PID's integral is preset to the command already
applied, and the reference fades in (and out) over ``ramp`` seconds. An
operator's hoisting/lowering speed is superimposed on the compensation.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from heavecomp._validation import require_positive, require_range
from heavecomp.control.kernels import (
    disturbance_update,
    lowpass_coefficient,
    position_hold,
    speed_limits,
    stroke_guard,
)
from heavecomp.control.pid import PID, PIDGains
from heavecomp.control.reference import ARHeavePredictor, FilteredDifferentiator
from heavecomp.control.smith import SmithPredictor
from heavecomp.controllers import (  # noqa: F401  (re-exported)
    CONTROLLERS,
    LIVE_CONTROLLERS,
    REFERENCES,
    ControllerConfig,
    controller_config,
)
from heavecomp.plant import DiscreteDrive

if TYPE_CHECKING:
    from heavecomp.predict.modal import KalmanHeavePredictor, ModalPredictor

__all__ = ["ControllerConfig", "CONTROLLERS", "AHCController", "controller_config"]

GAIN_MEMORY = 30.0  # [s] memory of the online gain-ratio estimate
GAIN_PRIOR = 7.5  # [m^2/s^2] prior weight on ratio 1: 30 s of data at 0.05 m/s rms, so that
# small seas (weak excitation, noise-dominated) keep the model gain
GAIN_BOUNDS = (0.5, 2.0)  # the ratio estimate is clipped to this range
SPEED_MARGIN = 0.02  # the hook speed is limited to 98 % of v_max (dynamic overshoot: <= 2 %)
DISTURBANCE_TIME = 0.1  # [s] low-pass of the measured-minus-model hook speed
POSITION_TIME = 30.0  # [s] speed mode: a drift of the load is paid back over this time
POSITION_FILTER = 2.0 / 3.0  # the residual's low-pass time, a fraction of POSITION_TIME
GAIN_GATE = 0.05  # [m/s] only samples with |model speed| above this inform the estimate
# (selecting on the regressor does not bias least squares; it keeps the noise-driven
# motion of small seas out of the estimate)

# bits of a command's limit flags (as in heavecomp.simulation.setup.Traces.flags)
SPEED_LIMIT, STROKE_GUARD = 8, 16


def smoothstep(s: float) -> float:
    """0 for s <= 0, 1 for s >= 1, 3 s^2 - 2 s^3 between (continuous slope)."""
    s = min(max(s, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


class AHCController:
    """A heave compensation controller with ``step()``.

    Parameters
    ----------
    config : ControllerConfig
        Which parts to use.
    model : DiscreteDrive
        Internal model of the drive and dead time (Smith predictor, stroke guard).
    gains : PIDGains
        PID gains (from :func:`heavecomp.control.tuning.tune_pid`).
    speed : bool
        Speed compensation (True) or displacement compensation (False).
    ramp : float
        Fade-in/out time of the compensation [s].
    stroke_margin : float
        Distance before the stroke limit over which the guard slows the hook [m].
    ar : ARHeavePredictor or None
        Predictor for ``reference == "ar"`` (a default one is made if None).
    modal : ModalPredictor or None
        The Kalman predictor's model; if None it is fitted to the training data
        at :meth:`engage`.
    speed_margin : float
        The hook speed is limited to (1 - speed_margin) v_max [-].
    position_time : float
        Speed mode: time constant over which a drift of the load is paid back [s]
        (the measured residual is low-passed over ``position_time`` x 2/3 first).
    """

    def __init__(
        self,
        config: ControllerConfig,
        model: DiscreteDrive,
        gains: PIDGains,
        speed: bool,
        ramp: float = 10.0,
        stroke_margin: float = 0.3,
        ar: ARHeavePredictor | None = None,
        modal: ModalPredictor | None = None,
        speed_margin: float = SPEED_MARGIN,
        position_time: float = POSITION_TIME,
    ) -> None:
        require_positive("ramp [s]", ramp)
        require_positive("stroke_margin [m]", stroke_margin)
        require_range("speed_margin", speed_margin, 0.0, 0.5)
        require_positive("position_time [s]", position_time)
        config = config.for_mode(speed)
        self.config = config
        self.model = model
        self.speed = speed
        self.ramp = float(ramp)
        self.stroke_margin = float(stroke_margin)
        w = model.winch
        self.u_hold = w.hold_spool
        self.stroke = w.spec.stroke
        self.velocity_gain = w.velocity_gain
        self.speed_per_command = w.velocity_gain / w._friction_factor  # model, steady [m/s]
        self.speed_margin = float(speed_margin)
        self.v_limit = (1.0 - self.speed_margin) * w.spec.max_speed
        # the nominal command range: the model's steady speed at rated load is v_limit
        u_min, u_max = w.command_limits()
        span = 1.0 - self.speed_margin
        self.u_min = self.u_hold - span * (self.u_hold - u_min)
        self.u_max = self.u_hold + span * (u_max - self.u_hold)
        self.position_time = float(position_time)
        self._alpha_d = lowpass_coefficient(model.dt, DISTURBANCE_TIME)
        self._alpha_pos = lowpass_coefficient(model.dt, POSITION_FILTER * self.position_time)
        self.disturbance = 0.0  # measured hook speed less the model's, low-passed [m/s]
        self._d_slope = 0.0  # its rate of change [m/s^2]
        self._pos_lp = 0.0  # low-passed measured residual (speed mode) [m]
        self.pid = PID(gains, model.dt, self.u_min, self.u_max)
        self.smith = SmithPredictor(model, speed)
        self.differentiator = FilteredDifferentiator(model.dt)
        self.ar = ar
        if config.reference == "ar" and self.ar is None:
            self.ar = ARHeavePredictor(model.dt)
        self.modal = modal
        self.kalman: KalmanHeavePredictor | None = None
        self._training: list[float] = []
        self.k = 0
        self.engaged = False
        self.fade_from = 0.0
        self.fade_to = 0.0
        self.t_fade = 0.0
        self.last_u = self.u_hold
        self.limit_flags = 0  # SPEED_LIMIT | STROKE_GUARD bits of the last command
        self.gain_ratio = 1.0  # true drive gain / model gain, estimated online
        self._g_num = self._g_den = 0.0  # exponentially weighted sums of phi v and phi^2
        self._g_lam = math.exp(-model.dt / GAIN_MEMORY)
        self._z_last = 0.0  # last good MRU sample [m]

    @property
    def horizon(self) -> float:
        """Preview of the reference [s]: the internal model's dead time tau.

        With the Smith predictor the loop is closed around the delay-free model, so
        a reference tau ahead arrives at the actuator on time.
        """
        return self.model.dead_time.delay

    def fade(self, t: float) -> float:
        """Compensation weight at ``t``, 0 (off) .. 1 (on)."""
        return self.fade_from + (self.fade_to - self.fade_from) * smoothstep(
            (t - self.t_fade) / self.ramp
        )

    def engage(self, t: float, u_now: float | None = None) -> None:
        """Switch compensation on at ``t``: train the predictors, preset for no bump.

        ``u_now`` is the spool command the valve holds at that moment (the drive's
        load-holding command); the PID's integral and the Smith model's delay line
        start from it, so that the first command equals it (bumpless transfer).
        By default the model's holding spool is assumed.
        """
        if u_now is not None:
            self.last_u = float(u_now)
        if self.config.uses_kalman and self.kalman is None:
            from heavecomp.predict.modal import KalmanHeavePredictor, ModalPredictor

            data = np.asarray(self._training)
            if self.modal is None:
                self.modal = ModalPredictor.from_series(data, self.model.dt)
            self.kalman = KalmanHeavePredictor(self.modal)
            if data.size:  # warm the filter up on the training data (compiled filter)
                states = self.modal.filter(data)
                self.kalman.reset(states[-1])
                if self.config.prefilter and self.ar is not None:  # AR data: filtered
                    for k, v in enumerate(states @ self.modal.c):
                        self.ar.collect(k, float(v))
        if self.ar is not None and self.ar.model is None:
            self.ar.train()
        self.pid.reset(self.last_u)
        self.smith.reset(self.last_u)
        self.fade_from, self.fade_to, self.t_fade = self.fade(t), 1.0, t
        self.engaged = True

    def disengage(self, t: float) -> None:
        """Start fading compensation out at ``t`` (the winch keeps following the fade)."""
        self.fade_from, self.fade_to, self.t_fade = self.fade(t), 0.0, t

    def preload(self, z_meas: np.ndarray) -> None:
        """Hand over the Kalman predictor's training data in one go (compiled engine).

        Only the samples are stored; the differentiator and the AR data acquisition
        are run by the compiled loop itself.
        """
        self._training.extend(float(v) for v in z_meas)
        self.k += len(z_meas)

    def observe(self, z_meas: float) -> None:
        """Take one MRU sample while compensation is off (winch braked)."""
        self._measure(z_meas)
        self.k += 1

    def _measure(self, z_meas: float) -> float:
        if not math.isfinite(z_meas):  # a lost or corrupt sample: hold the last good one
            z_meas = self._z_last
        self._z_last = z_meas
        v_est = self.differentiator.step(z_meas)
        ar_input = z_meas
        if self.config.uses_kalman:
            if self.kalman is None:
                self._training.append(float(z_meas))
            else:
                self.kalman.step(float(z_meas))
                ar_input = self.kalman.predict(0.0)[0]
        if self.ar is not None and not (self.config.prefilter and self.kalman is None):
            self.ar.collect(self.k, ar_input)
        return v_est

    def step(
        self,
        t: float,
        z_meas: float,
        y: float,
        v: float,
        operator_y: float = 0.0,
        operator_v: float = 0.0,
        preview: tuple[float, float] | None = None,
    ) -> float:
        """One controller period while compensating.

        Parameters
        ----------
        t : float
            Time [s].
        z_meas : float
            MRU crane-tip vertical displacement (noisy) [m]; NaN (a lost sample)
            holds the last good one.
        y, v : float
            Winch compensation displacement [m] and speed [m/s] (encoders); NaN
            (no encoder) sends the holding spool for this period.
        operator_y, operator_v : float
            Operator's commanded hook travel [m] and speed [m/s] (0: none).
        preview : tuple of float or None
            True (z, dz/dt) at ``t + horizon`` (oracle only) [m, m/s].

        Returns
        -------
        float
            Spool command within the drive's command limits [-].
        """
        v_est = self._measure(z_meas)
        z_meas = self._z_last
        if not (math.isfinite(y) and math.isfinite(v)):  # no encoder: hold the load
            u = self.u_hold
            self.limit_flags = SPEED_LIMIT
            self.smith.update(u)
            self.last_u = u
            self.k += 1
            return u
        src = self.config.reference
        if src == "measured":
            r_pos, r_vel = z_meas, v_est
        elif src == "ar":
            r_pos, r_vel = self.ar.predict(t, self.horizon)
        elif src == "kalman":
            r_pos, r_vel = self.kalman.predict(self.horizon)
        else:  # oracle (true future) or wiener (Wiener forecast), both handed in
            if preview is None:
                raise ValueError(f"the {src} reference needs the preview (z, dz/dt) at t + tau")
            r_pos, r_vel = preview
        w = self.fade(t)
        if self.config.adapt_gain:  # EWLS of the hook speed on the delayed model's speed
            phi = self.model.output(self.smith.x_slow, True)
            if abs(phi) > GAIN_GATE:
                self._g_num = self._g_lam * self._g_num + phi * v
                self._g_den = self._g_lam * self._g_den + phi * phi
            lo, hi = GAIN_BOUNDS
            ratio = (self._g_num + GAIN_PRIOR) / (self._g_den + GAIN_PRIOR)  # prior: ratio 1
            self.gain_ratio = min(max(ratio, lo), hi)
        g = self.gain_ratio
        # the real drive's excess speed over its (gain-scaled) delayed model
        v_model = g * self.model.output(self.smith.x_slow, True)
        self.disturbance, self._d_slope = disturbance_update(
            self.disturbance, self._d_slope, v, v_model, self._alpha_d, self._alpha_d,
            1.0 / self.model.dt)
        # a command acts one dead time later: limit it for the disturbance then
        d_ahead = self.disturbance + self.horizon * self._d_slope
        lo, hi = speed_limits(self.u_hold, self.v_limit, d_ahead,
                              self.speed_per_command * g, self.u_min, self.u_max)
        if self.speed:
            self._pos_lp, v_pos = position_hold(self._pos_lp, z_meas - (y - operator_y),
                                                self._alpha_pos, 1.0 / self.position_time)
            r = w * r_vel + v_pos + operator_v
            f = v
        else:
            r = w * r_pos + operator_y
            f = y
        if self.config.smith:
            f += g * self.smith.correction
        u_ff = w * r_vel / (self.velocity_gain * g) if self.config.feedforward else 0.0
        self.pid.u_min, self.pid.u_max = lo, hi
        u = self.pid.step(r - f, u_ff)
        u = self._guard(u, y + g * self._stroke_prediction() - operator_y, lo, hi)
        if not math.isfinite(u):
            u = self.u_hold
        self.smith.update(u)
        self.last_u = u
        self.k += 1
        return u

    @property
    def limited(self) -> bool:
        """Whether the last command was clipped by the speed limit or the stroke guard."""
        return self.limit_flags != 0

    def _stroke_prediction(self) -> float:
        """Displacement the model says the winch will have moved within the dead time [m]."""
        s = self.smith
        return self.model.output(s.x_fast, False) - self.model.output(s.x_slow, False)

    def _guard(self, u: float, y_pred: float, u_lo: float, u_hi: float) -> float:
        """Clip to the speed range [u_lo, u_hi]; slow to zero before the stroke limit."""
        u, code = stroke_guard(u, y_pred, self.u_hold, u_lo, u_hi, self.stroke,
                               1.0 / self.stroke_margin)
        self.limit_flags = code << 3  # SPEED_LIMIT 8, STROKE_GUARD 16
        return u
