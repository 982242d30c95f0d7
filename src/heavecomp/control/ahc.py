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

The period is written once, in :mod:`heavecomp.control.period`: the measurement (MRU
gate, differentiator, the predictors' data acquisition), the reference, the self-check
and the law (:func:`heavecomp.control.law.law`), the re-engagement after a fault and
the Smith model's update. The compiled controller and the simulation engine run its
compiled form; this class, the readable reference, runs its pure-Python form
(``period.py_func``, its component kernels compiled) on its own state, kept as the
period's bundles (:attr:`AHCController.period_state`, ``line``, ``predictor_arrays``).
The choice: one source for the period, so that the readable and the compiled controller
cannot drift apart and a change of the period is a one-file edit; the readable
predictor classes (:class:`~heavecomp.control.reference.ARHeavePredictor`, the Kalman
predictor) train the predictors at :meth:`AHCController.engage` and hand their arrays
to the period. The twin checks of the tests (this class against the compiled one,
sample by sample) hold the state keeping and numba against CPython; the component
kernels have references of their own.
"""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING

import numpy as np

from heavecomp._validation import HeavecompInputError, require_positive, require_range
from heavecomp.control.gate import MRU_MAX_HEAVE, MRU_MAX_RATE, GateParams
from heavecomp.control.health import FaultRecovery
from heavecomp.control.kernels import (
    fade_weight,
    lowpass_coefficient,
    smoothstep,
)
from heavecomp.control.law import LawParams, LawState, initial_state
from heavecomp.control.period import (
    Inputs,
    MeasureParams,
    MeasureState,
    PeriodState,
    PredictorArrays,
    SmithModel,
    block_means,
    measure,
    period,
)
from heavecomp.control.pid import PIDGains
from heavecomp.control.reference import ARHeavePredictor, FilteredDifferentiator
from heavecomp.control.smith import smith_tuple
from heavecomp.controllers import (  # noqa: F401  (re-exported)
    CONTROLLERS,
    LIVE_CONTROLLERS,
    REFERENCES,
    ARReference,
    ControllerConfig,
    ControllerSpec,
    GainAdaptation,
    KalmanReference,
    controller_config,
)
from heavecomp.plant import DiscreteDrive

if TYPE_CHECKING:
    from heavecomp.predict.modal import KalmanHeavePredictor, ModalPredictor

__all__ = ["ControllerSpec", "ControllerConfig", "CONTROLLERS", "AHCController",
           "controller_config", "smoothstep"]

log = logging.getLogger(__name__)

SPEED_MARGIN = 0.02  # the hook speed is limited to 98 % of v_max (dynamic overshoot: <= 2 %)
DISTURBANCE_TIME = 0.1  # [s] low-pass of the measured-minus-model hook speed
POSITION_TIME = 30.0  # [s] speed mode: a drift of the load is paid back over this time
POSITION_FILTER = 2.0 / 3.0  # the residual's low-pass time, a fraction of POSITION_TIME

# how a fallback note names the fit that failed ("kalman -> ar: Kalman model fit: ...")
KALMAN_FIT, AR_FIT = "Kalman model fit:", "AR fit:"

# bits of a command's limit flags (as in heavecomp.simulation.traces.Traces.flags)
SPEED_LIMIT, STROKE_GUARD = 8, 16


class AHCController:
    """A heave compensation controller with ``step()``.

    Parameters
    ----------
    config : ControllerSpec
        What the controller is made of (:mod:`heavecomp.controllers`).
    model : DiscreteDrive
        Internal model of the drive and dead time (Smith predictor, stroke guard).
    gains : PIDGains
        PID gains (from :func:`heavecomp.control.tuning.tune_pid`).
    speed : bool
        Speed compensation (True) or displacement compensation (False).
    ramp : float or None
        Fade-in/out time of the compensation [s] (None: the spec's).
    stroke_margin : float or None
        Distance before the stroke limit over which the guard slows the hook [m]
        (None: the spec's).
    ar : ARHeavePredictor or None
        Predictor for an :class:`~heavecomp.controllers.ARReference` (a default one
        is made if None).
    modal : ModalPredictor or None
        The Kalman predictor's model; if None it is fitted to the training data
        at :meth:`engage`.
    speed_margin : float
        The hook speed is limited to (1 - speed_margin) v_max [-].
    position_time : float
        Speed mode: time constant over which a drift of the load is paid back [s]
        (the measured residual is low-passed over ``position_time`` x 2/3 first).
    mru_latency : float
        The MRU's lag [s]: its sample at t measures the motion at t - latency, so the
        predictors forecast :attr:`forecast_horizon` = tau + latency ahead.
    mru_max_heave : float
        The plausibility gate's range: a sample beyond +-this is refused [m]
        (:func:`heavecomp.control.health.mru_gate`; counted in :attr:`implausible`).
    mru_max_jump : float or None
        The gate's largest jump from the last good sample [m] (None: 10 m/s x dt + 0.5 m).
    recovery : FaultRecovery or None
        The self-check's limits and the fail-safe's times
        (:class:`heavecomp.control.health.FaultRecovery`; None: its defaults).
    """

    def __init__(
        self,
        config: ControllerSpec,
        model: DiscreteDrive,
        gains: PIDGains,
        speed: bool,
        ramp: float | None = None,
        stroke_margin: float | None = None,
        ar: ARHeavePredictor | None = None,
        modal: ModalPredictor | None = None,
        speed_margin: float = SPEED_MARGIN,
        position_time: float = POSITION_TIME,
        mru_latency: float = 0.0,
        mru_max_heave: float = MRU_MAX_HEAVE,
        mru_max_jump: float | None = None,
        recovery: FaultRecovery | None = None,
    ) -> None:
        ramp = config.ramp if ramp is None else ramp
        stroke_margin = config.stroke_margin if stroke_margin is None else stroke_margin
        require_positive("ramp [s]", ramp)
        require_positive("stroke_margin [m]", stroke_margin)
        require_range("speed_margin", speed_margin, 0.0, 0.5)
        require_positive("position_time [s]", position_time)
        require_range("mru_latency [s]", mru_latency, 0.0, 2.0)
        self.mru_latency = float(mru_latency)
        self.recovery = FaultRecovery() if recovery is None else recovery
        if mru_max_jump is not None:
            require_positive("mru_max_jump [m]", mru_max_jump)
        self.gate_params = GateParams.for_period(
            model.dt, z_max=require_positive("mru_max_heave [m]", mru_max_heave),
            jump_max=mru_max_jump, frozen_time=self.recovery.frozen_time)
        self.mru_max_heave = self.gate_params.z_max
        self.mru_max_jump = self.gate_params.jump_max
        self.requested = config
        self.config = config  # the spec in use: after a fallback at engage, its reference's
        self.fallback: str | None = None
        self.uses_kalman = config.uses_kalman(speed)  # a Kalman filter on the MRU samples
        self.prefilter = config.prefilters(speed)  # the AR takes the filtered motion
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
        self.gains = gains
        self.smith_model = SmithModel(smith_tuple(model), tuple(float(v) for v in model.x_hold),
                                      model.dead_time.fraction > 0.0)
        self.differentiator = FilteredDifferentiator(model.dt)  # (its coefficients)
        self.ar = ar
        if isinstance(config.reference, ARReference) and self.ar is None:
            self.ar = ARHeavePredictor(model.dt)
        self.modal = modal
        self.kalman: KalmanHeavePredictor | None = None
        self._training: list[float] = []
        self.k = 0
        self.engaged = False
        self._u_now = self.u_hold  # the command in the valve before engaging
        self.params = self.law_params()
        self.measure_params = self.measurement_params()
        self.meas = MeasureState.fresh()  # the measurement's state before engaging
        #: the period's scalar state, the Smith model's delay line and the predictors'
        #: arrays (:mod:`heavecomp.control.period`), from the engagement on (None before)
        self.period_state: PeriodState | None = None
        self.line: np.ndarray | None = None
        self.predictor_arrays: PredictorArrays | None = None

    def law_params(self, t_on: float = math.inf, w_on: float = 0.0, t_off: float = math.inf,
                   w_off: float = 0.0) -> LawParams:
        """The parameters of :func:`heavecomp.control.law.law` for this controller.

        ``t_on, w_on, t_off, w_off`` are the fade's (the defaults: not engaged).
        """
        g, model = self.gains, self.model
        ga = self.config.gain or GainAdaptation()  # (its values unused without adaptation)
        return LawParams(
            dt=float(model.dt), speed=bool(self.speed), smith=bool(self.config.smith),
            feedforward=bool(self.config.feedforward), adapt_gain=bool(self.config.adapt_gain),
            u_hold=float(self.u_hold), u_min=float(self.u_min), u_max=float(self.u_max),
            stroke=float(self.stroke), inv_margin=1.0 / self.stroke_margin,
            velocity_gain=float(self.velocity_gain),
            speed_per_command=float(self.speed_per_command), v_limit=float(self.v_limit),
            horizon=float(self.horizon), kp=float(g.kp), ti=float(g.ti), td=float(g.td),
            n_filter=float(g.n_filter), t_on=float(t_on), w_on=float(w_on),
            t_off=float(t_off), w_off=float(w_off), ramp=self.ramp,
            g_lam=math.exp(-model.dt / ga.memory), g_gate=float(ga.gate),
            g_prior=float(ga.prior), g_lo=float(ga.bounds[0]), g_hi=float(ga.bounds[1]),
            d_alpha=float(self._alpha_d),
            pos_alpha=float(self._alpha_pos), inv_pos_time=1.0 / self.position_time,
            inv_dt=1.0 / model.dt, stale_time=float(self.recovery.stale_time),
            hold_time=float(self.recovery.hold_time),
            fault_ramp=float(self.recovery.ramp_time),
            recover_time=float(self.recovery.recover_time), z_max=float(self.mru_max_heave),
            v_max=float(MRU_MAX_RATE))

    def measurement_params(self, k_on: int = 0, k_blk0: int = 0) -> MeasureParams:
        """The parameters of the period's measurement
        (:class:`heavecomp.control.period.MeasureParams`) for this controller, engaged at
        sample ``k_on`` with the period's AR acquisition from sample ``k_blk0``."""
        b0, b1, b2, a1, a2 = self.differentiator.coefficients
        ar = self.ar
        return MeasureParams(
            dt=float(self.model.dt), b0=b0, b1=b1, b2=b2, a1=a1, a2=a2,
            use_kf=bool(self.uses_kalman), prefilter=bool(self.prefilter), k_on=int(k_on),
            k_blk0=int(k_blk0), dec=1 if ar is None else ar.decimation,
            lam=1.0 if ar is None else ar.forgetting, horizon=float(self.forecast_horizon),
            ref=self.config.reference.code, **self.gate_params._asdict())

    @property
    def state(self) -> LawState:
        """The law's state (:class:`heavecomp.control.law.LawState`; before engaging, the
        one it would engage with)."""
        if self.period_state is None:
            return initial_state(self._u_now)
        return self.period_state.law

    @property
    def last_u(self) -> float:
        """The last command sent (the command in the valve before engaging) [-]."""
        return self._u_now if self.period_state is None else self.period_state.law.last_u

    @property
    def gate_state(self) -> MeasureState:
        """The measurement's state: the MRU gate's fields first
        (:class:`heavecomp.control.period.MeasureState`)."""
        return self.meas if self.period_state is None else self.period_state.meas

    @property
    def lost(self) -> int:
        """MRU samples lost (not finite) so far [-]."""
        return int(self.gate_state.lost)

    @property
    def implausible(self) -> int:
        """MRU samples refused by the plausibility gate so far [-]."""
        return int(self.gate_state.implausible)

    @property
    def biased(self) -> int:
        """MRU samples taken while the MRU carried an offset so far [-]."""
        return int(self.gate_state.biased_n)

    @property
    def gain_ratio(self) -> float:
        """True drive gain / model gain, estimated online (1 without adaptation) [-]."""
        return self.state.ratio

    @property
    def disturbance(self) -> float:
        """Measured hook speed less the model's, low-passed [m/s]."""
        return self.state.dist

    @property
    def limit_flags(self) -> int:
        """SPEED_LIMIT (8) | STROKE_GUARD (16) bits of the last command."""
        return int(self.state.limited) << 3

    @property
    def forecast_horizon(self) -> float:
        """How far ahead of its latest MRU sample a predictor forecasts [s]: tau plus the
        MRU's latency (that sample measured the motion latency ago)."""
        return self.horizon + self.mru_latency

    @property
    def horizon(self) -> float:
        """Preview of the reference [s]: the internal model's dead time tau.

        With the Smith predictor the loop is closed around the delay-free model, so
        a reference tau ahead arrives at the actuator on time.
        """
        return self.model.dead_time.delay

    def fade(self, t: float) -> float:
        """Compensation weight at ``t``, 0 (off) .. 1 (on)."""
        p = self.params
        return fade_weight(float(t), p.t_on, p.w_on, p.t_off, p.w_off, p.ramp)

    def engage(self, t: float, u_now: float | None = None) -> None:
        """Switch compensation on at ``t``: train the predictors, preset for no bump.

        ``u_now`` is the spool command the valve holds at that moment (the drive's
        load-holding command); the PID's integral and the Smith model's delay line
        start from it, so that the first command equals it (bumpless transfer).
        By default the model's holding spool is assumed.

        A predictor that cannot be trained on the data observed so far never makes
        this refuse: the controller steps down to a simpler reference
        (:data:`heavecomp.controllers.FALLBACK_RULE`: kalman -> the paper's AR;
        Kalman-prefiltered AR -> AR on the raw samples; AR -> measured), keeps the rest
        of its spec, and says so in :attr:`fallback` (``"<from> -> <to>: <reason>"``,
        None if nothing fell back); :attr:`config` is then the spec in use and
        :attr:`requested` the one it was built with.
        """
        if self.engaged:
            return
        if u_now is not None:
            self._u_now = float(u_now)
        if self.uses_kalman and self.kalman is None:
            self._train_kalman()
        if self.ar is not None and self.ar.model is None:
            self._train_ar()
        self.params = self.law_params(t_on=t, w_on=self.fade(t))
        self._start_period()
        self.engaged = True

    def _start_period(self) -> None:
        """The period's bundles at engagement (:mod:`heavecomp.control.period`): the
        measurement's state so far, the PID preset to the command in the valve, the
        Smith model at its holding equilibrium with that command in its line, and the
        trained predictors' arrays (copies: the predictor objects keep their training)."""
        u = float(self._u_now)  # the PID starts from the command in the valve (bumpless)
        self.measure_params = self.measurement_params(self.k, self.k)
        a = np.zeros(0)
        P = np.zeros((0, 0))
        hist = np.zeros(0)
        fc = np.zeros(2)
        acc, t_last = 0.0, 0.0
        if self.ar is not None:
            rar = self.ar.model
            a, P, hist = rar.coefficients, rar.covariance, rar.history
            acc, t_last = self.ar.block_sum, self.ar.t_last
            fc = self.ar.forecasts
        one = np.zeros(1)
        kf = (np.zeros((1, 1)), one, one, one, one, one)
        if self.uses_kalman:
            pr = self.kalman.predictor
            row_p, row_v = pr.preview_rows(self.forecast_horizon)
            kf = (pr.phi, pr.gain, pr.c, self.kalman.state, row_p, row_v)
        hold = self.smith_model.hold
        self.period_state = PeriodState(self.meas._replace(acc=acc, t_last=t_last),
                                        initial_state(u), 0, hold, hold)
        self.line = np.full(self.model.dead_time.whole + 1, u)
        self.predictor_arrays = PredictorArrays.build(a, P, hist, fc, *kf)

    def _train_kalman(self) -> None:
        """Fit the Kalman predictor's model to the training samples and warm it up; if
        the data support no model, fall back (the AR, if any, then takes the raw samples)."""
        from heavecomp.predict.modal import KalmanHeavePredictor, ModalPredictor, ModelFitError

        data = np.asarray(self._training)
        if self.modal is None:
            try:
                self.modal = ModalPredictor.from_series(data, self.model.dt)
            except ModelFitError as err:
                self._fall_back(f"{KALMAN_FIT} {err}")
                if self.ar is not None:  # the raw training samples, as measured
                    self._collect_training(data)
                return
        self.kalman = KalmanHeavePredictor(self.modal)
        if data.size:  # warm the filter up on the training data (compiled filter)
            states = self.modal.filter(data)
            self.kalman.reset(states[-1])
            if self.prefilter and self.ar is not None:  # AR data: filtered
                self._collect_training(states @ self.modal.c)

    def _collect_training(self, x: np.ndarray) -> None:
        """The AR's data acquisition over training samples ``x`` [m] numbered from 0, as
        :meth:`ARHeavePredictor.collect` of each: the whole blocks' means in one compiled
        call (:func:`heavecomp.control.period.block_means`, the same sums in the same
        order), the block in progress sample by sample."""
        ar = self.ar
        d, k0 = ar.decimation, 0
        if ar.block_mean and ar.block_sum == 0.0 and not ar.samples and ar.model is None:
            k0 = (x.size // d) * d
            if k0:
                ar.add_training(block_means(np.ascontiguousarray(x[:k0], dtype=float), d),
                                (k0 - 1 - 0.5 * (d - 1)) * self.model.dt)
        for k in range(k0, x.size):
            ar.collect(k, float(x[k]))

    def _train_ar(self) -> None:
        """AIC order and least squares on the AR's samples; too few: fall back."""
        assert self.ar is not None
        try:
            self.ar.train()
        except HeavecompInputError as err:  # its only failures: too few or degenerate data
            self._fall_back(f"{AR_FIT} {err}")

    def _fall_back(self, reason: str) -> None:
        """Step the reference down once (:meth:`ControllerSpec.fallen_back`) and rebuild
        the predictors to match: what :func:`heavecomp.control.compiled.pack` reads
        (``config.reference``, ``uses_kalman``, ``prefilter``, ``ar``, ``kalman``)."""
        self.config, note = self.config.fallen_back(self.speed, reason)
        self.fallback = note if self.fallback is None else f"{self.fallback}; {note}"
        self.uses_kalman = self.config.uses_kalman(self.speed)
        self.prefilter = self.config.prefilters(self.speed)
        self.kalman = None
        self.modal = None
        source = self.config.reference
        self.ar = None
        if isinstance(source, ARReference):  # a fresh AR: it has seen no samples yet
            self.ar = ARHeavePredictor(self.model.dt, decimation=source.decimation,
                                       max_order=source.max_order,
                                       max_horizon=self.forecast_horizon)
        log.info("controller %s: %s", self.config.name, note)

    def disengage(self, t: float) -> None:
        """Start fading compensation out at ``t`` (the winch keeps following the fade)."""
        p = self.params
        self.params = p._replace(t_off=float(t), w_off=self.fade(t))

    def preload(self, z_meas: np.ndarray) -> None:
        """Hand over the Kalman predictor's training data in one go (compiled engine).

        Only the samples are stored; the differentiator and the AR data acquisition
        are run by the compiled loop itself.
        """
        self._training.extend(np.asarray(z_meas, dtype=float).tolist())
        self.k += len(z_meas)

    def observe(self, z_meas: float) -> None:
        """Take one MRU sample while compensation is off (winch braked): the period's
        measurement (:func:`heavecomp.control.period.measure`: the gate, the
        differentiator) and the predictors' training data."""
        if self.engaged:
            raise RuntimeError("observe() is for the samples before engage(); use step()")
        _, z, self.meas = measure.py_func(self.measure_params, self.meas, float(z_meas))
        if self.uses_kalman:  # the Kalman model's training data
            self._training.append(z)
        if self.ar is not None and not self.prefilter:  # (prefiltered: at engage)
            self.ar.collect(self.k, z)
        self.k += 1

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
            Time [s]; informative only: the controller counts periods (sample k is
            time k dt), as the compiled one does.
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
        if not self.engaged:
            self.engage(t)
        pz, pv = (0.0, 0.0) if preview is None else preview
        source = self.config.reference
        if preview is None and source.needs_future:
            raise ValueError(f"the {source.kind} reference needs the preview"
                             " (z, dz/dt) at t + tau")
        s = Inputs(self.k, float(z_meas), float(y), float(v), float(operator_y),
                   float(operator_v), float(pz), float(pv))
        # the period of heavecomp.control.period, run in Python on this object's state
        u, self.period_state = period.py_func(self.params, self.measure_params,
                                              self.smith_model, self.period_state, self.line,
                                              self.predictor_arrays, s, True)
        self.k += 1
        return u

    @property
    def fault(self) -> int:
        """The fault being handled (:mod:`heavecomp.control.health` code, 0: none)."""
        return int(self.state.fault)

    @property
    def faults(self) -> int:
        """Faults declared so far [-]."""
        return int(self.state.faults)

    def inject_fault(self) -> None:
        """Corrupt the state (PID integral NaN): the next period declares a state fault."""
        if self.period_state is None:
            raise RuntimeError("inject_fault() needs an engaged controller")
        st = self.period_state
        self.period_state = st._replace(law=st.law._replace(integral=math.nan))

    @property
    def limited(self) -> bool:
        """Whether the last command was clipped by the speed limit or the stroke guard."""
        return self.limit_flags != 0
