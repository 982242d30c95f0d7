"""The live loop's supervisor: a pure state machine, one transition per period.

:class:`~heavecomp.live.runtime.LiveRuntime` does the input and output (sockets,
clocks, the engage thread, the controller itself); everything it decides lives
here, in :func:`transition`::

    state, command, events = transition(state, inputs, now)

``state`` (:class:`SupervisorState`) is the mode and everything the supervisor
remembers; ``inputs`` (:class:`SupervisorInputs`) is what the loop observed this
period; ``command`` (:class:`SpoolCommand`) is the spool command to send; ``events``
are small records (:class:`Count`, :class:`Log`, :class:`ModeChange`,
:class:`StartEngage`) that the loop counts, logs or acts on. No I/O, threads,
clocks or sockets: ``now`` [s] comes in as an argument.

Modes (the command datagram's flags say which one is active, :data:`MODE_FLAGS`):

- ``TRAINING``: the controller observes the MRU samples (the AR model's training
  data) for ``train`` seconds while the winch is held at ``u_hold``. Training data
  must have no gaps: when a training sample follows more than ``train_gap``
  seconds (default 0.5 s, 50 periods) of periods without a fresh MRU sample (an
  MRU outage; a sample younger than ``stale_after`` is reused, as when engaged;
  periods the loop itself skipped, a stall of this machine, are not counted), the
  samples before the gap are thrown away with the controller (:class:`Renew`) and
  training restarts from the first sample after it (counted
  ``training_restarts``, logged), so that an outage is never spliced into the AR
  model's data;
- ``ENGAGING``: the controller is trained and engaged in the background (fitting
  the AR and Kalman models takes 10-500 ms, which would otherwise cost up to 50
  deadlines); the command is held and the inputs are buffered, and handed to
  ``step()`` once the engage is done (outputs discarded: the valve held the
  command meanwhile, and the fade-in weight is still about zero), so that the
  controller's sample clock stays in step with the MRU. The period in which the
  engage is seen done is not buffered: its sample is stepped once, by that
  period's own step, so that the controller's clock equals the MRU sample count;
- ``ENGAGED``: ``step()`` every period, with the newest MRU sample (held for a
  period or two if none arrived) and winch feedback;
- ``HOLD`` / ``RAMP`` / ``SAFE``: inputs older than ``stale_after``: the last
  command is held until ``hold_time``, then ramped linearly to ``u_hold`` over
  ``ramp_time`` (:func:`~heavecomp.live.safety.failsafe_command`). Inputs back
  within ``hold_time``: compensation simply goes on;
- ``RETRAIN``: inputs back after that: the old controller's state (predictor
  regressors, Kalman state, PID, Smith model) is stale, so a fresh controller
  (:class:`Renew`) observes ``retrain`` seconds of fresh MRU samples while the
  winch comes to a stand at ``u_hold``, and is then engaged as at the start:
  bumplessly, from the command in the valve, with its reference fading in from
  zero and the winch's position at that moment as a displacement offset that
  fades out (:mod:`heavecomp.live.safety`). Without ``can_retrain`` the winch
  stays at ``u_hold``;
- ``FAULT``: the controller raised, returned a non-finite value, or reported a
  failed self-check (its ``fault`` attribute nonzero, read by the loop after every
  step and passed in as a raised reply): the last command is held for
  ``hold_time``, then ramped to ``u_hold`` over ``ramp_time`` (flagged FAULT
  throughout, counted ``controller_faults``, logged). Then a fresh controller is
  made (:class:`Renew`, counted ``fault_recoveries`` and ``retrains``) and trained
  as in RETRAIN, and compensation comes back bumplessly: FAULT -> hold -> ramp ->
  RETRAIN -> ENGAGING -> ENGAGED. The fault is final (the winch stays at
  ``u_hold``) when there is no factory (``can_retrain`` False), when making the
  fresh controller fails, or when this is the ``max_faults``-th fault (default 3)
  within ``fault_window`` seconds (default 60 s): a controller that keeps failing
  is not restarted for ever. Faults its self-check puts down to its inputs (codes
  :data:`INPUT_FAULTS`: MRU or encoders stale, refused or frozen) always recover
  and do not count towards ``max_faults``, as a loss of inputs never is final;
- ``STOPPING``: on a stop request: ramp to ``u_hold`` over ``stop_ramp`` (at once,
  in the request's own period, if ``immediate`` or ``stop_ramp`` is 0); the
  command that reaches ``u_hold`` is flagged FINAL.

Whatever happens, the command sent is finite and within [u_min, u_max]
(:func:`~heavecomp.live.safety.clip_command`, counted as ``clipped``).

The controller's own clock is its sample count times the period
(``t = n dt`` after n calls of ``observe``/``step``), as in the offline
simulation: its AR model time-stamps samples by their index.

Design: who calls the controller
--------------------------------
The controller is called by the loop, not from here, and its replies come back
in ``inputs.reply``. A period is two pure calls around the loop's controller
calls::

    calls = controller_calls(state, inputs, now)      # what to ask of it
    reply = ...the loop makes the calls in order, stopping at the first that raises...
    state, command, events = transition(state, replace(inputs, reply=reply), now)

The replies decide this period's command (a step's output is the command; an
exception is a FAULT at once), so they cannot wait for the next period.
:func:`controller_calls` and :func:`transition` run the same code
(:func:`_period`), the first assuming every call returns, so the calls asked for
and the transition that consumes their replies cannot drift apart (the calls
never depend on an earlier call's output: catch-up outputs are discarded, and
no call follows a step of the period). Handing the controller in as a callable
was the alternative: but it learns from every call (the AR model's regressors,
the PID's integrator), so :func:`transition` would no longer be pure, a test
could not simply state "step raised here" or "step returned NaN", and the
step's compute time (a clock) would have to be measured in here. The price is
running :func:`_period` twice a period, some tens of microseconds.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from enum import IntEnum
from typing import NamedTuple

from heavecomp._validation import (
    HeavecompInputError,
    require_finite,
    require_nonnegative,
    require_positive,
    require_range,
)
from heavecomp.live.protocol import NO_SEQ, CommandFlag
from heavecomp.live.safety import clip_command, fading_offset, failsafe_command

__all__ = [
    "Mode",
    "MODE_FLAGS",
    "SAFETY_COUNTERS",
    "COMMAND_COUNTERS",
    "SupervisorSettings",
    "SupervisorState",
    "EngageResult",
    "ControllerReply",
    "INPUT_FAULTS",
    "SupervisorInputs",
    "Observe",
    "Step",
    "Renew",
    "ControllerCall",
    "SpoolCommand",
    "Count",
    "Log",
    "ModeChange",
    "StartEngage",
    "Event",
    "initial_state",
    "controller_calls",
    "transition",
]


class Mode(IntEnum):
    """What the loop is doing (see the module docstring)."""

    TRAINING = 0
    ENGAGING = 1
    ENGAGED = 2
    HOLD = 3
    RAMP = 4
    SAFE = 5
    STOPPING = 6
    FAULT = 7
    RETRAIN = 8


#: The command datagram's flags in each mode.
MODE_FLAGS = {
    Mode.TRAINING: CommandFlag.TRAINING,
    Mode.ENGAGING: CommandFlag.TRAINING,
    Mode.ENGAGED: CommandFlag.ENGAGED,
    Mode.HOLD: CommandFlag.HOLD,
    Mode.RAMP: CommandFlag.RAMP,
    Mode.SAFE: CommandFlag.SAFE,
    Mode.STOPPING: CommandFlag.STOPPING,
    Mode.FAULT: CommandFlag.FAULT,
    Mode.RETRAIN: CommandFlag.SAFE | CommandFlag.TRAINING,
}

#: :class:`Count` names of the run summary's ``safety`` dictionary, in its order.
SAFETY_COUNTERS = ("hold", "ramp", "safe", "retrains", "resumes", "controller_faults",
                   "fault_recoveries", "training_restarts", "mru_reused")
#: Self-check codes of the controller that are faults of its inputs, not of itself
#: (:mod:`heavecomp.control.health`: 1 MRU, 2 winch encoders stale, refused or frozen
#: for longer than its stale time). They do not count towards ``max_faults``.
INPUT_FAULTS = (1, 2)

#: :class:`Count` names of the run summary's ``commands`` dictionary.
COMMAND_COUNTERS = ("clipped", "nonfinite_replaced")


# --- settings and state ------------------------------------------------------
@dataclass(frozen=True, slots=True)
class SupervisorSettings:
    """What the supervisor is told once: limits, timeouts, the controller's needs.

    Attributes
    ----------
    period : float
        Loop period, the controller's dt [s].
    u_hold, u_min, u_max : float
        Holding spool (zero hook speed) and command limits [-],
        ``u_min <= u_hold <= u_max``.
    train : float
        MRU samples observed before the first engage, as a time [s].
    retrain : float
        The same for a fresh controller after a long loss of inputs [s].
    stale_after : float
        An input older than this is missing [s]; a younger one is reused.
    hold_time : float
        Inputs missing up to this age: the last command is held [s], >= ``stale_after``.
    ramp_time : float
        Then (and after a fault) the command ramps linearly to ``u_hold`` over this [s].
    stop_ramp : float
        Ramp to ``u_hold`` on a stop request [s].
    fade : float
        Fade-out time of the displacement offset after an engage [s] (the
        controller's fade-in time).
    displacement : bool
        Displacement compensation (the bumpless offset applies); False: speed.
    can_retrain : bool
        A fresh controller can be made (:class:`Renew`) after a long loss or a
        fault; False: the winch stays at ``u_hold``.
    train_gap : float
        Longest time between two training samples [s]; a longer gap restarts the
        training (needs ``can_retrain``; without it the gap is only logged).
    max_faults : int
        This many controller faults within ``fault_window`` make the last one
        final [-], >= 1.
    fault_window : float
        Window of ``max_faults`` [s].
    """

    period: float
    u_hold: float
    u_min: float
    u_max: float
    train: float = 20.0
    retrain: float = 20.0
    stale_after: float = 0.035
    hold_time: float = 0.2
    ramp_time: float = 2.0
    stop_ramp: float = 2.0
    fade: float = 10.0
    displacement: bool = True
    can_retrain: bool = False
    train_gap: float = 0.5
    max_faults: int = 3
    fault_window: float = 60.0

    def __post_init__(self) -> None:
        require_positive("period [s]", self.period)
        for name in ("u_min", "u_hold", "u_max"):
            require_finite(name, getattr(self, name))
        if not self.u_min <= self.u_hold <= self.u_max:
            raise HeavecompInputError(
                f"controller limits must satisfy u_min <= u_hold <= u_max, got"
                f" {self.u_min}, {self.u_hold}, {self.u_max}")
        for name in ("train", "retrain", "ramp_time", "stop_ramp"):
            require_nonnegative(f"{name} [s]", getattr(self, name))
        require_positive("stale_after [s]", self.stale_after)
        require_range("hold_time [s]", self.hold_time, self.stale_after, math.inf)
        require_positive("fade [s]", self.fade)
        require_range("train_gap [s]", self.train_gap, self.period, math.inf)
        if not isinstance(self.max_faults, int) or self.max_faults < 1:
            raise HeavecompInputError(f"max_faults must be an integer >= 1, got"
                                      f" {self.max_faults!r}")
        require_nonnegative("fault_window [s]", self.fault_window)


class SupervisorState(NamedTuple):
    """The mode and everything the supervisor remembers between periods.

    Start from :func:`initial_state`. A NamedTuple, not a frozen dataclass: a period
    makes a few new states, and ``_replace`` costs about a microsecond where
    :func:`dataclasses.replace` costs ten.

    Attributes
    ----------
    settings : SupervisorSettings
        The constant part.
    mode : Mode
        Current mode.
    u : float
        Command in the valve (the last one sent) [-].
    u_ref : float
        Command the hold/ramp, fault ramp or stop ramp starts from [-].
    t_lost, t_fault, t_stop : float
        When the inputs were last fresh before a loss, when the fault happened,
        when the stop began [s] (-inf: not yet).
    clock : int
        The controller's sample count: its time is ``clock * period`` [-].
    trained : int
        MRU samples the current controller has observed [-].
    target : int
        Samples it must observe before it is engaged [-].
    y0 : float
        Winch position when compensation (re)started: the fading offset [m].
    t_r : float
        Controller time the offset fade starts [s].
    buffer : tuple of (float, float, float)
        (z [m], y [m], v [m/s]) of the periods spent engaging, stepped once engaged.
    fault_reason : str
        Reason of the first fault ("" : none).
    engaged_at : float or None
        ``now`` of the first engage [s] (None: never engaged).
    engage_s : float or None
        How long the first engage took [s].
    missing : int
        Periods since the last training sample without a fresh MRU sample [-].
    faults : tuple of float
        When the controller faults within the last ``fault_window`` happened [s].
    fault_final : bool
        The current FAULT is final (no fresh controller follows).
    """

    settings: SupervisorSettings
    mode: Mode = Mode.TRAINING
    u: float = 0.0
    u_ref: float = 0.0
    t_lost: float = -math.inf
    t_fault: float = -math.inf
    t_stop: float = -math.inf
    clock: int = 0
    trained: int = 0
    target: int = 0
    y0: float = 0.0
    t_r: float = 0.0
    buffer: tuple[tuple[float, float, float], ...] = ()
    fault_reason: str = ""
    engaged_at: float | None = None
    engage_s: float | None = None
    missing: int = 0
    faults: tuple[float, ...] = ()
    fault_final: bool = False


def _samples(seconds: float, period: float) -> int:
    """Number of periods in ``seconds`` [-]."""
    return int(round(seconds / period))


def initial_state(settings: SupervisorSettings) -> SupervisorState:
    """The state before the first period: TRAINING at ``u_hold``.

    Parameters
    ----------
    settings : SupervisorSettings
        Limits and timeouts.

    Returns
    -------
    SupervisorState
    """
    return SupervisorState(settings, u=settings.u_hold, u_ref=settings.u_hold,
                           target=_samples(settings.train, settings.period))


# --- inputs ------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class EngageResult:
    """A finished background engage.

    Attributes
    ----------
    seconds : float
        How long ``engage()`` took [s].
    error : str or None
        "ExceptionType: message" if it raised.
    """

    seconds: float
    error: str | None = None


@dataclass(frozen=True, slots=True)
class ControllerReply:
    """What the controller did with this period's :func:`controller_calls`.

    Attributes
    ----------
    output : float
        Output of the period's own :class:`Step` (not a catch-up one) as a float
        [-]; NaN when it returned something that is not a number, or there was none.
    raised : str or None
        "ExceptionType: message" of the call that raised (the calls after it were
        not made); None: every call returned.
    failed_at : int
        Index of that call in the tuple of calls [-].
    fault : int
        The controller's self-check code if that is why the call failed (its
        ``fault`` attribute after the call; 0: it raised) [-]: 1 and 2 are faults of
        its inputs (:data:`INPUT_FAULTS`), 3 of its own state.
    """

    output: float = math.nan
    raised: str | None = None
    failed_at: int = 0
    fault: int = 0


@dataclass(frozen=True, slots=True)
class SupervisorInputs:
    """What the loop observed in one period.

    Attributes
    ----------
    mru_z : float or None
        Newest usable MRU heave sample [m] (None: none yet).
    mru_arrival : float
        Start of the period that received it [s] (-inf: none yet).
    mru_new : bool
        It arrived in this period (else a step reuses an older one).
    mru_seq : int
        Its sequence number (``NO_SEQ``: the format has none) [-].
    winch : (float, float) or None
        Newest winch feedback: displacement [m] and speed [m/s] (None: none yet).
    winch_arrival : float
        Start of the period that received it [s] (-inf: none yet).
    engage : EngageResult or None
        The background engage, once finished (None: running, or none started).
    reply : ControllerReply or None
        The controller's reply to :func:`controller_calls` (None: no calls made).
    stop : str or None
        Why a stop was requested (None: no request).
    immediate : bool
        Stop without the ramp (a second Ctrl-C).
    """

    mru_z: float | None = None
    mru_arrival: float = -math.inf
    mru_new: bool = False
    mru_seq: int = NO_SEQ
    winch: tuple[float, float] | None = None
    winch_arrival: float = -math.inf
    engage: EngageResult | None = None
    reply: ControllerReply | None = None
    stop: str | None = None
    immediate: bool = False

    def __post_init__(self) -> None:
        if (self.mru_z is None) != (self.mru_arrival == -math.inf):
            raise HeavecompInputError("mru_z and mru_arrival must be given together")
        if (self.winch is None) != (self.winch_arrival == -math.inf):
            raise HeavecompInputError("winch and winch_arrival must be given together")


# --- what the loop is asked to do ---------------------------------------------
@dataclass(frozen=True, slots=True)
class Observe:
    """Call ``observe(z)`` (a training sample) [m]."""

    z: float


@dataclass(frozen=True, slots=True)
class Step:
    """Call ``step(t, z, y, v)``: controller time [s], heave [m], winch [m, m/s].

    ``y`` and ``v`` already carry the fading displacement offset. A ``catch_up``
    step replays a period spent engaging; its output is discarded.
    """

    t: float
    z: float
    y: float
    v: float
    catch_up: bool = False


@dataclass(frozen=True, slots=True)
class Renew:
    """Replace the controller by a fresh, untrained one (the factory)."""


ControllerCall = Observe | Step | Renew


@dataclass(frozen=True, slots=True)
class SpoolCommand:
    """The command of one period.

    Attributes
    ----------
    u : float
        Spool command [-], finite, within [u_min, u_max].
    flags : CommandFlag
        The mode's flags, plus FINAL on the last command.
    mru_seq : int
        Sequence number of the MRU sample a step computed it from (``NO_SEQ``
        unless the mode is ENGAGED) [-].
    final : bool
        The last command of the run: the loop sends it three times and stops.
    """

    u: float
    flags: CommandFlag
    mru_seq: int = NO_SEQ
    final: bool = False


@dataclass(frozen=True, slots=True)
class Count:
    """Add one to the counter ``name`` (:data:`SAFETY_COUNTERS`, :data:`COMMAND_COUNTERS`)."""

    name: str


@dataclass(frozen=True, slots=True)
class Log:
    """A log line at ``level``; with a ``kind``, rate-limited per kind."""

    level: int
    message: str
    kind: str | None = None


@dataclass(frozen=True, slots=True)
class ModeChange:
    """The mode at the end of the period differs from the one at its start."""

    old: Mode
    new: Mode


@dataclass(frozen=True, slots=True)
class StartEngage:
    """Start ``engage(t, u_now)`` in the background: controller time [s], command [-]."""

    t: float
    u_now: float


Event = Count | Log | ModeChange | StartEngage


# --- one period -----------------------------------------------------------------
@dataclass(slots=True)
class _Period:
    """One period's inputs and what it produced so far (local to one :func:`_period`)."""

    inputs: SupervisorInputs
    now: float
    fresh_m: bool
    fresh_w: bool
    planning: bool  # asking which calls to make: assume every call returns
    events: list[Event] = field(default_factory=list)
    calls: list[ControllerCall] = field(default_factory=list)

    def call(self, c: ControllerCall) -> str | None:
        """Record call ``c``; the error it raised (None: it returned)."""
        self.calls.append(c)
        if self.planning:
            return None
        r = self.inputs.reply
        if r is None:
            raise ValueError("this period calls the controller: pass its reply in"
                             " inputs.reply (see controller_calls)")
        return r.raised if r.raised is not None and r.failed_at == len(self.calls) - 1 else None

    def fault_code(self) -> int:
        """The self-check code of the failed call (0: none, or it raised)."""
        r = self.inputs.reply
        return 0 if self.planning or r is None else r.fault

    def output(self, default: float) -> float:
        """Output of the period's step [-] (``default`` while planning)."""
        r = self.inputs.reply
        return default if self.planning or r is None else r.output

    def count(self, name: str) -> None:
        self.events.append(Count(name))

    def log(self, level: int, message: str, kind: str | None = None) -> None:
        self.events.append(Log(level, message, kind))


def _fault(s: SupervisorState, p: _Period, reason: str,
           final: bool = False) -> SupervisorState:
    """FAULT: hold the command in the valve, ramp to u_hold; a fresh controller unless final."""
    cfg = s.settings
    p.count("controller_faults")
    recent = tuple(t for t in s.faults if p.now - t < cfg.fault_window)
    if p.fault_code() not in INPUT_FAULTS:  # the controller's own fault: counted
        recent = (*recent, p.now)
    many = len(recent) >= cfg.max_faults
    final = final or not cfg.can_retrain or many
    if not final:
        then = "then training a fresh controller"
    elif many:
        then = (f"for good ({len(recent)} faults within {cfg.fault_window:g} s)")
    else:
        then = "for good"
    p.log(logging.ERROR, f"controller fault: {reason}; holding, ramping to the holding spool,"
                         f" {then}")
    return s._replace(mode=Mode.FAULT, fault_reason=s.fault_reason or reason, t_fault=p.now,
                      u_ref=s.u, faults=recent, fault_final=final)


def _renew(s: SupervisorState, p: _Period, why: str) -> SupervisorState:
    """RETRAIN: a fresh, untrained controller to observe ``retrain`` seconds; a final FAULT
    if making it fails."""
    cfg = s.settings
    err = p.call(Renew())
    if err is not None:
        return _fault(s, p, f"new controller: {err}", final=True)
    p.count("retrains")
    p.log(logging.WARNING, f"{why}: training a fresh controller for {cfg.retrain:g} s")
    return s._replace(mode=Mode.RETRAIN, trained=0, clock=0, missing=0,
                      target=_samples(cfg.retrain, cfg.period))


def _recover(s: SupervisorState, p: _Period) -> SupervisorState:
    """FAULT: once held and ramped to u_hold, a fresh controller (RETRAIN) unless final."""
    cfg = s.settings
    if s.fault_final or p.now - s.t_fault < cfg.hold_time + cfg.ramp_time:
        return s
    new = _renew(s._replace(u=cfg.u_hold), p, "after the controller fault")
    if new.mode == Mode.RETRAIN:
        p.count("fault_recoveries")
        # RETRAIN's own hold and ramp start from u_hold: the winch already stands
        new = new._replace(u=cfg.u_hold, u_ref=cfg.u_hold, t_lost=p.now)
    return new


def _step_call(s: SupervisorState, clock: int, z: float, y: float, v: float,
               catch_up: bool) -> Step:
    """``step`` at controller time ``clock * period`` with the fading displacement offset."""
    cfg = s.settings
    t = clock * cfg.period
    if cfg.displacement:
        off, rate = fading_offset(s.y0, t, s.t_r, cfg.fade)
        y, v = y - off, v - rate
    return Step(t, z, y, v, catch_up)


def _step_now(s: SupervisorState, p: _Period) -> SupervisorState:
    """ENGAGED: the command from this period's step, clipped; a fault if it fails."""
    cfg, inp = s.settings, p.inputs
    y, v = inp.winch
    err = p.call(_step_call(s, s.clock, inp.mru_z, y, v, catch_up=False))
    if err is not None:
        return _fault(s, p, err)
    s = s._replace(clock=s.clock + 1)
    if not inp.mru_new:
        p.count("mru_reused")
    out = p.output(s.u)
    if not math.isfinite(out):
        p.count("nonfinite_replaced")
        return _fault(s, p, f"non-finite command {out!r}")
    u, changed = clip_command(out, cfg.u_min, cfg.u_max, s.u)
    if changed:
        p.count("clipped")
    return s._replace(u=u)


def _begin_engage(s: SupervisorState, p: _Period) -> SupervisorState:
    """ENGAGING: the engage starts in the background, from the command in the valve."""
    winch = p.inputs.winch
    t_r = s.clock * s.settings.period  # the controller's fade-in starts here
    p.events.append(StartEngage(t_r, s.u))
    p.log(logging.INFO, f"training done ({s.trained} samples): engaging")
    return s._replace(mode=Mode.ENGAGING, buffer=(), y0=winch[0] if winch else 0.0, t_r=t_r)


def _train(s: SupervisorState, p: _Period) -> SupervisorState:
    """TRAINING, RETRAIN: observe fresh MRU samples; engage after enough of them."""
    cfg = s.settings
    if s.mode == Mode.TRAINING:
        u = cfg.u_hold
    else:  # a fresh controller learns while the winch comes to a stand
        u = failsafe_command(s.u_ref, cfg.u_hold, p.now - s.t_lost, cfg.hold_time,
                             cfg.ramp_time)
    s = s._replace(u=u)
    if p.fresh_m:
        gap = s.missing * cfg.period
        if s.trained and gap > cfg.train_gap:  # never splice an outage into the data
            if cfg.can_retrain:
                err = p.call(Renew())
                if err is not None:
                    return _fault(s, p, f"new controller: {err}", final=True)
                s = s._replace(trained=0, clock=0)
                p.count("training_restarts")
                p.log(logging.WARNING, f"MRU gap of {1e3 * gap:.0f} ms in the training data"
                                       f" (> {1e3 * cfg.train_gap:.0f} ms): training restarts")
            else:
                p.log(logging.WARNING, f"MRU gap of {1e3 * gap:.0f} ms in the training data"
                                       " (no factory: cannot restart the training)",
                      kind="training gap")
            s = s._replace(missing=0)
        err = p.call(Observe(p.inputs.mru_z))
        if err is not None:
            return _fault(s, p, f"observe: {err}")
        s = s._replace(clock=s.clock + 1, trained=s.trained + 1, missing=0)
        if s.trained >= s.target and p.fresh_w and s.u == cfg.u_hold:
            s = _begin_engage(s, p)
    elif s.mode == Mode.RETRAIN and p.now - p.inputs.mru_arrival > cfg.hold_time:
        s = s._replace(mode=Mode.SAFE if s.u == cfg.u_hold else Mode.RAMP)  # lost again
    else:
        s = s._replace(missing=s.missing + 1)
    return s


def _engaging(s: SupervisorState, p: _Period) -> SupervisorState:
    """ENGAGING: buffer the inputs; once the engage is done, catch up and engage."""
    inp = p.inputs
    res = inp.engage
    if res is None:
        if p.fresh_m and p.fresh_w:
            y, v = inp.winch
            s = s._replace(buffer=(*s.buffer, (inp.mru_z, y, v)))
        return s
    # done: this period's sample is not buffered but stepped once, by _engaged
    s = s._replace(engage_s=res.seconds if s.engage_s is None else s.engage_s)
    if res.error is not None:
        return _fault(s, p, f"engage failed: {res.error}")
    clock = s.clock
    for z, y, v in s.buffer:  # the valve held u meanwhile, and the fade-in weight is still ~0
        err = p.call(_step_call(s, clock, z, y, v, catch_up=True))
        if err is not None:
            return _fault(s._replace(clock=clock), p, f"step after engage: {err}")
        clock += 1
    s = s._replace(mode=Mode.ENGAGED, clock=clock)
    if s.engaged_at is None:
        s = s._replace(engaged_at=p.now)
    else:
        p.count("resumes")
        p.log(logging.WARNING, "compensation resumed after retraining")
    p.log(logging.INFO, f"compensation engaged (engage took {1e3 * res.seconds:.0f} ms,"
                        f" {len(s.buffer)} periods caught up)")
    return s


def _engaged(s: SupervisorState, p: _Period) -> SupervisorState:
    """ENGAGED: step with fresh inputs; HOLD when either is missing."""
    if p.fresh_m and p.fresh_w:
        return _step_now(s, p)
    inp = p.inputs
    s = s._replace(mode=Mode.HOLD, u_ref=s.u, t_lost=min(inp.mru_arrival, inp.winch_arrival))
    p.count("hold")
    which = " and ".join(w for w, f in (("MRU", p.fresh_m), ("winch", p.fresh_w)) if not f)
    p.log(logging.WARNING, f"{which} data missing: holding the command", kind="inputs lost")
    return s


def _failsafe(s: SupervisorState, p: _Period) -> SupervisorState:
    """HOLD, RAMP, SAFE: hold, ramp, stand; resume after a short gap, retrain after a long one."""
    cfg = s.settings
    age = p.now - s.t_lost
    if s.mode == Mode.HOLD and p.fresh_m and p.fresh_w:  # a short gap: go on
        return _step_now(s._replace(mode=Mode.ENGAGED), p)
    u = failsafe_command(s.u_ref, cfg.u_hold, age, cfg.hold_time, cfg.ramp_time)
    new = (Mode.HOLD if age <= cfg.hold_time else
           Mode.RAMP if age < cfg.hold_time + cfg.ramp_time else Mode.SAFE)
    if new != s.mode:
        p.count(new.name.lower())
        p.log(logging.WARNING, f"inputs missing for {1e3 * age:.0f} ms",
              kind=f"failsafe {new.name}")
    s = s._replace(u=u, mode=new)
    if s.mode != Mode.HOLD and p.fresh_m and p.fresh_w and cfg.can_retrain:
        s = _renew(s, p, "inputs back")  # the old controller's state is stale
    return s


def _command(s: SupervisorState, p: _Period) -> tuple[SupervisorState, SpoolCommand]:
    """FAULT and STOPPING ramps, then the safety net: a finite command within limits."""
    cfg = s.settings
    u, final = s.u, False
    if s.mode == Mode.FAULT:
        u = failsafe_command(s.u_ref, cfg.u_hold, p.now - s.t_fault, cfg.hold_time,
                             cfg.ramp_time)
    if s.mode == Mode.STOPPING:
        if p.inputs.immediate or cfg.stop_ramp <= 0.0:
            u = cfg.u_hold  # at once, in the request's own period
        else:
            u = failsafe_command(s.u_ref, cfg.u_hold, p.now - s.t_stop, 0.0, cfg.stop_ramp)
        final = u == cfg.u_hold
    u, changed = clip_command(u, cfg.u_min, cfg.u_max, cfg.u_hold)
    if changed:
        p.count("clipped")
    flags = MODE_FLAGS[s.mode] | (CommandFlag.FINAL if final else CommandFlag(0))
    seq = p.inputs.mru_seq if s.mode == Mode.ENGAGED else NO_SEQ
    return s._replace(u=u), SpoolCommand(u, flags, seq, final)


def _period(
    state: SupervisorState, inputs: SupervisorInputs, now: float, planning: bool
) -> tuple[SupervisorState, SpoolCommand, tuple[Event, ...], tuple[ControllerCall, ...]]:
    """One period: the new state, the command, the events and the controller calls."""
    cfg = state.settings
    p = _Period(inputs, now, now - inputs.mru_arrival <= cfg.stale_after,
                now - inputs.winch_arrival <= cfg.stale_after, planning)
    s = state
    if inputs.stop is not None and s.mode != Mode.STOPPING:
        s = s._replace(mode=Mode.STOPPING, t_stop=now, u_ref=s.u)
        p.log(logging.INFO, f"stopping ({inputs.stop}): ramping to the holding spool")
    if s.mode in (Mode.TRAINING, Mode.RETRAIN):
        s = _train(s, p)
    elif s.mode == Mode.ENGAGING:
        s = _engaging(s, p)
    if s.mode == Mode.ENGAGED:  # also just engaged
        s = _engaged(s, p)
    if s.mode in (Mode.HOLD, Mode.RAMP, Mode.SAFE):  # also just lost
        s = _failsafe(s, p)
    if s.mode == Mode.FAULT and s.t_fault < now:  # held and ramped: a fresh controller
        s = _recover(s, p)
    s, command = _command(s, p)
    if s.mode != state.mode:
        p.events.append(ModeChange(state.mode, s.mode))
    return s, command, tuple(p.events), tuple(p.calls)


# --- the two public steps of a period ----------------------------------------------
def controller_calls(
    state: SupervisorState, inputs: SupervisorInputs, now: float
) -> tuple[ControllerCall, ...]:
    """The controller calls this period needs, in order (empty: none).

    The loop makes them one after the other, stops at the first that raises, and
    hands the outcome to :func:`transition` in ``inputs.reply``.

    Parameters
    ----------
    state : SupervisorState
        State at the start of the period.
    inputs : SupervisorInputs
        This period's observations (``reply`` is ignored).
    now : float
        Start of the period [s].

    Returns
    -------
    tuple of Observe, Step or Renew
    """
    return _period(state, inputs, now, planning=True)[3]


def transition(
    state: SupervisorState, inputs: SupervisorInputs, now: float
) -> tuple[SupervisorState, SpoolCommand, tuple[Event, ...]]:
    """One period of the supervisor: the next state, the command to send, the events.

    Parameters
    ----------
    state : SupervisorState
        State at the start of the period.
    inputs : SupervisorInputs
        This period's observations, with the reply to :func:`controller_calls`
        for the same ``state``, ``inputs`` and ``now`` (None if it asked for none).
    now : float
        Start of the period [s], on the clock of the arrival times.

    Returns
    -------
    state : SupervisorState
        State at the end of the period.
    command : SpoolCommand
        The command to send (one every period; finite, within the limits).
    events : tuple of Count, Log, ModeChange, StartEngage
        What the loop counts, logs and starts, in order.

    Raises
    ------
    ValueError
        If the period needs controller calls and ``inputs.reply`` is None, or
        the reply names a call that was not asked for.
    """
    s, command, events, calls = _period(state, inputs, now, planning=False)
    r = inputs.reply
    if r is not None and r.raised is not None and not 0 <= r.failed_at < len(calls):
        raise ValueError(f"the reply's failed_at {r.failed_at} is not one of the"
                         f" {len(calls)} calls of this period")
    return s, command, events
