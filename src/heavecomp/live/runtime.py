"""The controller loop in real time: MRU and winch datagrams in, spool commands out.

One period (default 10 ms, the controller's dt) of :class:`LiveRuntime`:

1. wait for the period's scheduled start (:class:`~heavecomp.live.timing.DeadlineSchedule`);
2. drain the non-blocking MRU and winch sockets (at most ``max_drain`` datagrams
   each), decode, count the anomalies, keep the newest usable sample of each;
3. hand what it observed to the supervisor, a pure state machine
   (:func:`heavecomp.live.supervisor.transition`, where the modes TRAINING,
   ENGAGING, ENGAGED, HOLD, RAMP, SAFE, RETRAIN, FAULT and STOPPING are
   described), making the controller calls it asks for
   (:func:`~heavecomp.live.supervisor.controller_calls`) and passing their replies;
4. send the command it returns (finite, within [u_min, u_max]); count and log
   its events, start the background engage when it says so.

The background engage (ENGAGING) runs in a thread: fitting the AR and Kalman
models takes 10-500 ms, which would otherwise cost up to 50 deadlines. On a stop
request (after ``duration``, on SIGINT/SIGTERM or :meth:`LiveRuntime.request_stop`)
the loop waits for it to end (never leaving the controller half-engaged), ramps
to ``u_hold`` over ``stop_ramp``, sends the final holding command (three times,
one sequence number) and stops. A second Ctrl-C skips the ramp.

The controller's own clock is its sample count times dt (``t = n dt`` after n
calls of ``observe``/``step``), as in the offline simulation: its AR model
time-stamps samples by their index, so wall-clock time must not be mixed in.
"""

from __future__ import annotations

import gc
import logging
import math
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from heavecomp._validation import (
    HeavecompInputError,
    require_choice,
    require_nonnegative,
    require_positive,
    require_range,
)
from heavecomp.control.gate import (
    BIASED,
    CODE_NAMES,
    FROZEN,
    IMPLAUSIBLE,
    LOST,
    TAKEN,
    MRUGate,
)
from heavecomp.live.protocol import (
    MAX_DATAGRAM,
    MRU_FORMATS,
    NO_SEQ,
    Command,
    CommandFlag,
    Malformed,
    WinchFlag,
    decode_mru_datagram,
    decode_winch,
    encode_command,
)
from heavecomp.live.results import LiveResult, LiveSummary, LiveTrace
from heavecomp.live.safety import WinchGate
from heavecomp.live.sockets import LiveSockets
from heavecomp.live.supervisor import (
    COMMAND_COUNTERS,
    SAFETY_COUNTERS,
    ControllerCall,
    ControllerReply,
    Count,
    EngageResult,
    Event,
    Log,
    Mode,
    ModeChange,
    Observe,
    Renew,
    SpoolCommand,
    StartEngage,
    Step,
    SupervisorInputs,
    SupervisorSettings,
    SupervisorState,
    controller_calls,
    initial_state,
    transition,
)
from heavecomp.live.timing import (
    DeadlineSchedule,
    RateLimitedLog,
    RingStats,
    set_normal,
    set_realtime,
)
from heavecomp.live.tracking import StreamTracker, Verdict
from heavecomp.system import System

__all__ = [
    "Controller",
    "LiveConfig",
    "Mode",
    "LIVE_CONTROLLERS",
    "min_training",
    "make_controller",
    "warm_up",
    "LiveRuntime",
]

log = logging.getLogger("heavecomp.live")

#: Controllers that can run live: every one whose reference comes from the MRU alone
#: (the others need the true future or the true spectrum); the default one.
from heavecomp.controllers import (  # noqa: E402  (the registry's live set and default)
    DEFAULT_CONTROLLER,
    LIVE_CONTROLLERS,
)


@runtime_checkable
class Controller(Protocol):
    """What the live loop needs of a controller (:class:`heavecomp.control.ahc.AHCController`).

    Attributes ``u_hold``, ``u_min``, ``u_max``: holding spool and command limits
    [-]. ``observe(z)`` takes an MRU sample [m] before engaging (training data);
    ``engage(t, u_now)`` is called once, from a background thread, to train and
    switch on, fading compensation in from the command ``u_now`` in the valve;
    ``step(t, z, y, v)`` returns the command [-] from the MRU sample [m] and the
    winch displacement [m] and speed [m/s], once per period after engaging. ``t``
    is the controller's sample clock (n dt after n calls). ``disengage(t)`` is
    part of the controller family's interface but not called by the loop. An
    optional ``ramp`` attribute gives the fade-in time [s] (default
    :attr:`LiveConfig.resume_fade`).
    """

    u_hold: float
    u_min: float
    u_max: float

    def observe(self, z_meas: float) -> None: ...

    def engage(self, t: float, u_now: float) -> None: ...

    def step(self, t: float, z_meas: float, y: float, v: float) -> float: ...

    def disengage(self, t: float) -> None: ...


def min_training(name: str) -> float:
    """Shortest training time [s] controller ``name`` can be engaged after.

    The AR model needs at least 8 AR samples (0.8 s at 10 Hz, more for a useful
    order); the Kalman predictor fits a spectrum, which needs a few wave periods.
    """
    from heavecomp.controllers import controller_config

    cfg = controller_config(name)
    kalman = 10.0 if cfg.uses_kalman(True) or cfg.uses_kalman(False) else 0.0
    return max(cfg.reference.min_training, kalman)


def make_controller(name: Any = DEFAULT_CONTROLLER, mode: str = "displacement",
                    system: System | None = None) -> Controller:
    """A fresh controller for the live loop: the one swap point for another implementation.

    Parameters
    ----------
    name : str or ControllerSpec
        One of :data:`LIVE_CONTROLLERS`, or a spec that needs no true future (e.g. a
        rig's, :meth:`heavecomp.rig.ControllerChoice.spec`).
    mode : str
        "displacement" or "speed" compensation.
    system : System or None
        The system it is designed for (its drive, dead time, period and MRU lag: the
        predictors forecast the dead time plus the lag ahead; None: the default one).

    Returns
    -------
    Controller
        A :class:`~heavecomp.control.compiled.CompiledController` (one compiled call
        per period) tuned by section 4.2 for this loop, with a perfect internal
        model of the winch (:func:`heavecomp.control.build.build_controller`).
    """
    from heavecomp.control.build import build_controller
    from heavecomp.controllers import ControllerSpec

    if isinstance(name, ControllerSpec):
        if name.needs_future:
            raise HeavecompInputError(
                f"controller {name.name!r} needs the true future; it cannot run a winch")
    else:
        require_choice("controller", name, LIVE_CONTROLLERS)
    return build_controller(System() if system is None else system, name, mode, compiled=True)


def warm_up(controller: Controller, dt: float = 0.01, seconds: float = 15.0, seed: int = 0) -> None:
    """Run a throwaway controller through observe/engage/step on a synthetic sea.

    Compiles the numba kernels (or loads them from the cache) before the
    real-time loop starts, where a first-call compilation would cost seconds.
    """
    rng = np.random.default_rng(seed)
    n = int(round(seconds / dt))
    t = np.arange(n + 100) * dt
    z = 0.8 * np.sin(2 * np.pi * t / 8.0) + 0.4 * np.sin(2 * np.pi * t / 6.1 + 1.0)
    z += 0.02 * rng.standard_normal(z.size)
    for k in range(n):
        controller.observe(float(z[k]))
    controller.engage(n * dt, controller.u_hold)
    for k in range(n, n + 100):
        controller.step(k * dt, float(z[k]), 0.0, 0.0)


@dataclass(frozen=True)
class LiveConfig:
    """Timing and safety settings of the live loop.

    Attributes
    ----------
    period : float
        Loop period [s]; must equal the controller's dt.
    mode : str
        "displacement" or "speed" (bumpless offset in displacement mode only).
    fmt : str
        MRU datagram format, "heavecomp" or "tss1".
    train : float
        Training time before compensation is engaged [s].
    duration : float or None
        Stop after this long [s] (None: until SIGINT/SIGTERM or ``stop``).
    stale_after : float
        An input older than this is missing [s]; a younger one is reused (held).
    hold_time : float
        Inputs missing up to this age: the last command is held [s].
    ramp_time : float
        Then the command ramps linearly to ``u_hold`` over this time [s].
    retrain : float or None
        After a loss longer than ``hold_time``, fresh MRU samples a fresh
        controller observes before it is engaged [s] (None: ``train``).
    resume_fade : float
        Fade-out time of the displacement offset on engaging [s], used when the
        controller has no ``ramp`` attribute (its fade-in time).
    late_after : float
        A datagram delivered this much later than the fastest recent one is late
        and not used [s].
    stop_ramp : float
        Ramp to ``u_hold`` on stopping [s].
    spin : float
        Busy-wait before each period's start [s].
    log_interval : float
        At most one log line per anomaly kind per this interval [s].
    tss1_ok_status : str
        TSS1 status codes whose data are used.
    max_drain : int
        Most datagrams read from one socket per period [-].
    trace_capacity : int
        Periods kept in the trace and the timing percentiles [-].
    switch_interval : float or None
        Python's thread switch interval during the run [s] (None: unchanged); small
        keeps the loop's jitter low while the engage thread computes.
    realtime : bool
        Run the loop's thread under SCHED_FIFO (Linux, with the privilege; see
        :func:`heavecomp.live.timing.set_realtime`); the engage thread stays normal.
    mru_source, winch_source : tuple of (str, int or None) or None
        Accept MRU (winch) datagrams only from this sender: IP address and port
        (None: any port); others are dropped and counted ``foreign`` (None: any sender).
    winch_range : float
        Largest plausible winch displacement |y| [m] (the stroke plus a margin).
    winch_speed : float
        Largest plausible winch speed [m/s] (the rated speed plus a margin), for
        the jump check (:class:`~heavecomp.live.safety.WinchGate`).
    train_gap : float
        A longer gap between two training samples restarts the training [s].
    max_faults : int
        Controller faults within ``fault_window`` after which a fault is final [-].
    fault_window : float
        Window of ``max_faults`` [s].
    """

    period: float = 0.01
    mode: str = "displacement"
    fmt: str = "heavecomp"
    train: float = 20.0
    duration: float | None = None
    stale_after: float = 0.035
    hold_time: float = 0.2
    ramp_time: float = 2.0
    retrain: float | None = None
    resume_fade: float = 10.0
    late_after: float = 0.05
    stop_ramp: float = 2.0
    spin: float = 1e-3
    log_interval: float = 1.0
    tss1_ok_status: str = "UGHF"
    max_drain: int = 64
    trace_capacity: int = 360_000
    switch_interval: float | None = 5e-4
    realtime: bool = False
    mru_source: tuple[str, int | None] | None = None
    winch_source: tuple[str, int | None] | None = None
    winch_range: float = 3.5
    winch_speed: float = 1.5
    train_gap: float = 0.5
    max_faults: int = 3
    fault_window: float = 60.0

    def __post_init__(self) -> None:
        require_range("period [s]", self.period, 1e-4, 0.1)
        require_choice("mode", self.mode, ("displacement", "speed"))
        require_choice("format", self.fmt, MRU_FORMATS)
        require_nonnegative("train [s]", self.train)
        if self.duration is not None:
            require_positive("duration [s]", self.duration)
        require_range("stale_after [s]", self.stale_after, self.period, 10.0)
        require_range("hold_time [s]", self.hold_time, self.stale_after, 10.0)
        require_nonnegative("ramp_time [s]", self.ramp_time)
        if self.retrain is None:
            object.__setattr__(self, "retrain", self.train)
        require_nonnegative("retrain [s]", self.retrain)
        require_positive("resume_fade [s]", self.resume_fade)
        require_positive("late_after [s]", self.late_after)
        require_nonnegative("stop_ramp [s]", self.stop_ramp)
        require_range("spin [s]", self.spin, 0.0, self.period)
        require_positive("log_interval [s]", self.log_interval)
        if not self.tss1_ok_status.isalpha():
            raise HeavecompInputError(
                f"tss1_ok_status must be status letters, got {self.tss1_ok_status!r}"
            )
        if self.max_drain < 1 or self.trace_capacity < 1:
            raise HeavecompInputError("max_drain and trace_capacity must be >= 1")
        require_positive("winch_range [m]", self.winch_range)
        require_positive("winch_speed [m/s]", self.winch_speed)
        require_range("train_gap [s]", self.train_gap, self.period, 1e3)
        require_positive("fault_window [s]", self.fault_window)
        if not isinstance(self.max_faults, int) or self.max_faults < 1:
            raise HeavecompInputError(f"max_faults must be an integer >= 1, got"
                                      f" {self.max_faults!r}")


@dataclass
class _Latest:
    """Newest usable sample of a stream and when it arrived."""

    value: tuple[float, ...] = ()
    seq: int = NO_SEQ
    stamp: float | None = None  # sender's timestamp [s] (None: the format has none)
    arrival: float = -math.inf  # start of the period that received it [s]
    fresh: bool = False  # arrived during the current period


class _EngageJob:
    """The background engage (mode ENGAGING): one thread at a time, its error and duration."""

    def __init__(self) -> None:
        self.thread: threading.Thread | None = None
        self.error: BaseException | None = None
        self.seconds = 0.0

    def start(self, ctrl: Controller, t: float, u_now: float, normal_priority: bool) -> None:
        """Start ``ctrl.engage(t, u_now)`` in a thread (under SCHED_OTHER if asked)."""
        self.error, self.seconds = None, 0.0
        self.thread = threading.Thread(target=self._work, args=(ctrl, t, u_now, normal_priority),
                                       daemon=True, name="heavecomp-engage")
        self.thread.start()

    def _work(self, ctrl: Controller, t: float, u_now: float, normal_priority: bool) -> None:
        if normal_priority:
            set_normal()  # the fitting must not compete with the loop at its priority
        a = time.perf_counter()
        try:
            ctrl.engage(t, u_now)
        except BaseException as exc:  # reported through the supervisor
            self.error = exc
        self.seconds = time.perf_counter() - a

    def join(self) -> None:
        """Wait for a running engage to end."""
        if self.thread is not None and self.thread.is_alive():
            self.thread.join()

    def result(self) -> EngageResult | None:
        """The finished engage (None: running, or none started)."""
        if self.thread is None or self.thread.is_alive():
            return None
        err = self.error
        return EngageResult(self.seconds, None if err is None else f"{type(err).__name__}: {err}")


class _Record:
    """What a run records: the trace, timing statistics, counters, commands sent."""

    def __init__(self, capacity: int) -> None:
        self.t, self.u, self.age = np.zeros(capacity), np.zeros(capacity), np.zeros(capacity)
        self.mode = np.zeros(capacity, dtype=np.int8)
        self.k = 0
        self.jitter, self.steps, self.work, self.ages = (RingStats(capacity) for _ in range(4))
        self.counts = dict.fromkeys(SAFETY_COUNTERS + COMMAND_COUNTERS, 0)
        self.implausible = 0  # MRU samples the stream's plausibility gate refused
        self.biased = 0  # MRU samples the gate coded biased (the MRU carried an offset)
        self.offsets = 0  # times the MRU began to carry an offset
        self.implausible_winch = 0  # winch samples the runtime's gate refused
        self.mode_periods = dict.fromkeys((m.name for m in Mode), 0)
        self.seq = self.sent = self.send_errors = 0
        self.u_lo, self.u_hi = math.inf, -math.inf

    def period(self, t: float, u: float, mode: Mode, mru_age: float) -> None:
        """One period: start ``t`` [s], command ``u`` [-], mode, MRU sample age [s]."""
        self.u_lo, self.u_hi = min(self.u_lo, u), max(self.u_hi, u)
        self.mode_periods[mode.name] += 1
        if self.k < self.t.size:
            self.t[self.k], self.u[self.k], self.mode[self.k] = t, u, mode
            self.age[self.k] = mru_age
            self.k += 1

    def trace(self) -> LiveTrace:
        k = self.k
        return LiveTrace(self.t[:k], self.u[:k], self.mode[:k], self.age[:k])


#: names of the controller's self-check codes (:mod:`heavecomp.control.health`)
_FAULT_NAMES = {1: "MRU", 2: "winch", 3: "state"}


def _as_float(out: object) -> float:
    """The controller's output as a float; NaN if it is not a number."""
    try:
        return float(out)
    except (TypeError, ValueError):
        return math.nan


# --- the loop -------------------------------------------------------------
class LiveRuntime:
    """The fixed-period real-time loop around one controller.

    Parameters
    ----------
    controller : Controller
        A fresh controller (not yet trained).
    config : LiveConfig
        Timing and safety settings.
    sockets : LiveSockets
        Bound sockets (the caller closes them).
    name : str
        Controller name for the summary.
    settings : dict or None
        Extra settings recorded in the summary (ports, sea, ...).
    factory : callable or None
        Makes a fresh controller like ``controller`` (retraining after a long loss
        of inputs); None: after such a loss the winch stays at ``u_hold``.
    """

    def __init__(
        self,
        controller: Controller,
        config: LiveConfig,
        sockets: LiveSockets,
        name: str = "controller",
        settings: dict | None = None,
        factory: Callable[[], Controller] | None = None,
    ) -> None:
        if not isinstance(controller, Controller):
            raise HeavecompInputError(
                "the controller lacks observe/engage/step/disengage or u_hold/u_min/u_max")
        self.ctrl = controller
        self.factory = factory
        self.cfg = config
        self.sockets = sockets
        self.name = name
        self.settings = dict(settings or {})
        self.u_hold = float(controller.u_hold)
        self.u_min = float(controller.u_min)
        self.u_max = float(controller.u_max)
        if not (self.u_min <= self.u_hold <= self.u_max) or not all(
            math.isfinite(v) for v in (self.u_min, self.u_hold, self.u_max)
        ):
            raise HeavecompInputError(
                f"controller limits must satisfy u_min <= u_hold <= u_max, got"
                f" {self.u_min}, {self.u_hold}, {self.u_max}"
            )
        self.fade = float(getattr(controller, "ramp", config.resume_fade))
        self.ratelog = RateLimitedLog(log, config.log_interval)
        # the MRU gate of the stream: the same kernel as the controller's, but it lives
        # as long as the loop, so that a fresh controller never starts on (or trains on)
        # a level the gate has classed as an offset; a refused or biased sample is not
        # handed on (the supervisor sees no fresh MRU sample)
        self.mru_gate = MRUGate(config.period)
        MRUGate(config.period).offer(math.nan)  # compiled (or loaded) now, not in period 0
        p = config.period
        self.mru_tracker = StreamTracker(p, config.late_after)
        self.winch_tracker = StreamTracker(p, config.late_after)
        self.winch_gate = WinchGate(config.winch_range, config.winch_speed, p)
        self.ok_status = frozenset(config.tss1_ok_status)
        self._buf = bytearray(MAX_DATAGRAM)
        self._stop: str | None = None
        self._immediate = False

    # -- stopping ------------------------------------------------------------
    def request_stop(self, reason: str = "stop requested", immediate: bool = False) -> None:
        """Ask the loop to stop (ramp to u_hold first unless ``immediate``); thread-safe."""
        if self._stop is not None or immediate:
            self._immediate = self._immediate or immediate or self._stop is not None
        self._stop = self._stop or reason

    def _on_signal(self, signum: int, frame: object) -> None:
        self.request_stop("interrupt" if signum == signal.SIGINT else "signal")

    def _emergency_stop(self) -> None:
        """Best effort: the holding command, flagged FINAL and FAULT, three times."""
        cmd = Command(0xFFFFFFFF, time.perf_counter(), self.u_hold, NO_SEQ,
                      CommandFlag.FINAL | CommandFlag.FAULT)
        for _ in range(3):
            try:
                self.sockets.command.sendto(encode_command(cmd), self.sockets.command_addr)
            except OSError:
                pass
        log.error("live loop ended abnormally: holding command sent")

    # -- input ---------------------------------------------------------------
    def _drain(self, sock: socket.socket, mru: bool, latest: _Latest, now: float) -> None:
        tracker = self.mru_tracker if mru else self.winch_tracker
        what = "MRU" if mru else "winch"
        source = self.cfg.mru_source if mru else self.cfg.winch_source
        latest.fresh = False
        for _ in range(self.cfg.max_drain):
            try:
                n, sender = sock.recvfrom_into(self._buf)
            except BlockingIOError:
                return
            except OSError as exc:
                self.ratelog.warn(f"{what} socket", str(exc))
                return
            if source is not None and (sender[0] != source[0] or (
                    source[1] is not None and sender[1] != source[1])):
                tracker.stats.foreign += 1
                self.ratelog.warn(f"{what} foreign", f"datagram from {sender[0]}:{sender[1]}"
                                  " dropped (not the configured source)")
                continue
            data = bytes(self._buf[:n])
            msg = decode_mru_datagram(data, self.cfg.fmt, self.ok_status) if mru else (
                decode_winch(data))
            if isinstance(msg, Malformed):
                tracker.stats.malformed += 1
                self.ratelog.warn(f"{what} malformed", msg.reason)
                continue
            if mru:
                valid = msg.valid
                value: tuple[float, ...] = (msg.heave,)
            else:
                valid = bool(msg.flags & WinchFlag.VALID)
                value = (msg.y, msg.v)
            verdict = tracker.offer(msg.seq, msg.timestamp, now, valid, data)
            if verdict == Verdict.NEW and not mru and not self.winch_gate.check(*value, now):
                tracker.stats.used -= 1  # refused by the gate (implausible_winch)
                self.ratelog.warn("winch implausible", f"seq {msg.seq}: y {msg.y:.4g} m,"
                                  f" v {msg.v:.4g} m/s refused")
                continue
            if verdict == Verdict.NEW:
                latest.value, latest.arrival, latest.fresh = value, now, True
                latest.seq = NO_SEQ if msg.seq is None else msg.seq
                latest.stamp = msg.timestamp
            else:
                status = f" (status {msg.status!r})" if mru and msg.status else ""
                self.ratelog.warn(f"{what} {verdict}", f"seq {msg.seq}{status}")
        self.ratelog.warn(f"{what} flood", f"more than {self.cfg.max_drain} datagrams a period")

    # -- the run -------------------------------------------------------------
    def run(self, t0: float | None = None, stop: Callable[[], bool] | None = None) -> LiveResult:
        """Run until ``duration``, a signal, :meth:`request_stop` or ``stop()`` is true.

        Parameters
        ----------
        t0 : float or None
            Start of period 0 on :func:`time.perf_counter` [s] (default: now + 1 ms).
        stop : callable or None
            Polled every period; True asks for a stop.

        Returns
        -------
        LiveResult
        """
        main = threading.current_thread() is threading.main_thread()
        old_handlers = {}
        if main:
            for sig in (signal.SIGINT, signal.SIGTERM):
                old_handlers[sig] = signal.signal(sig, self._on_signal)
        old_switch = sys.getswitchinterval()
        if self.cfg.switch_interval is not None:
            sys.setswitchinterval(self.cfg.switch_interval)
        gc.collect()
        gc.freeze()
        if self.cfg.realtime:
            self.settings["realtime"] = set_realtime()
            if not self.settings["realtime"].startswith("SCHED"):
                log.warning("--realtime: %s; running at normal priority",
                            self.settings["realtime"])
        try:
            return self._run(time.perf_counter() + 1e-3 if t0 is None else t0, stop)
        except BaseException:  # a bug, or an interrupt outside the main thread: stop the winch
            self._emergency_stop()
            raise
        finally:
            if self.cfg.realtime:
                set_normal()
            gc.unfreeze()
            sys.setswitchinterval(old_switch)
            for sig, h in old_handlers.items():
                signal.signal(sig, h)

    def _run(self, t0: float, stop: Callable[[], bool] | None) -> LiveResult:
        cfg = self.cfg
        cap = cfg.trace_capacity
        if cfg.duration is not None:
            cap = min(cap, int(math.ceil((cfg.duration + cfg.stop_ramp) / cfg.period)) + 10)
        rec = _Record(cap)
        sched = DeadlineSchedule(cfg.period, t0, cfg.spin)
        mru, winch, job = _Latest(), _Latest(), _EngageJob()
        ctrl = self.ctrl
        state = initial_state(self._supervisor_settings())
        k_prev = -1
        while True:
            k, target, now = sched.next()
            rec.jitter.add(abs(now - target))
            prev = (mru.value, mru.seq, mru.stamp, mru.arrival)
            self._drain(self.sockets.mru, True, mru, now)
            self._gate_mru(mru, prev, k - k_prev - 1, rec)
            k_prev = k
            self._drain(self.sockets.winch, False, winch, now)
            if stop is not None and self._stop is None and stop():
                self.request_stop("stop requested")
            if cfg.duration is not None and self._stop is None and now - t0 >= cfg.duration:
                self.request_stop("duration")
            if self._stop is not None:
                job.join()  # never leave the controller half-engaged
            seen = {"mru_z": mru.value[0] if mru.value else None, "mru_arrival": mru.arrival,
                    "mru_new": mru.fresh, "mru_seq": mru.seq, "winch": winch.value or None,
                    "winch_arrival": winch.arrival, "engage": job.result(),
                    "stop": self._stop, "immediate": self._immediate}
            reply = None
            calls = controller_calls(state, SupervisorInputs(**seen), now)
            if calls:
                reply, ctrl = self._ask(ctrl, calls, now, mru, rec)
            state, command, events = transition(state, SupervisorInputs(**seen, reply=reply), now)
            for event in events:
                self._handle(event, ctrl, job, rec)
            self._send(command, now, rec)
            rec.period(now - t0, command.u, state.mode, now - mru.arrival)
            sched.finish()
            rec.work.add(time.perf_counter() - now)
            if command.final:
                return self._result(state, rec, sched, t0)

    def _gate_mru(self, mru: _Latest, prev: tuple, skipped: int, rec: _Record) -> None:
        """This period's MRU sample (if one arrived) through the stream's gate.

        ``prev`` is the newest sample before this period's drain, ``skipped`` the periods
        the schedule skipped since the last (no sample reached the gate in them). A
        sample the gate refuses, or takes while the MRU carries an offset, is not
        handed on: the period keeps ``prev``, not fresh. A taken one is handed on as
        the gate has it (less a re-based offset, which only a biased sample has).
        """
        gate = self.mru_gate
        was_biased = gate.biased
        if skipped > 0:
            gate.skip(skipped)
        code = gate.offer(mru.value[0] if mru.fresh else math.nan)
        if code in (IMPLAUSIBLE, FROZEN):
            rec.implausible += 1
        elif code == BIASED:
            rec.biased += 1
        if gate.biased and not was_biased:
            rec.offsets += 1
            self.ratelog.warn("MRU offset", "the MRU carries an offset (re-based"
                              f" {gate.offset:+.3g} m, level {gate.level:+.3g} m): its"
                              " samples are not used until it ends", logging.ERROR)
        elif was_biased and not gate.biased:
            log.warning("the MRU's offset has ended: its samples are used again")
        if not mru.fresh:
            return
        if code == TAKEN:
            mru.value = (gate.z,)
            return
        if code != LOST:
            self.ratelog.warn(f"MRU {CODE_NAMES[code]}", f"seq {mru.seq}: heave"
                              f" {mru.value[0]:.4g} m not used")
        mru.value, mru.seq, mru.stamp, mru.arrival = prev
        mru.fresh = False

    def _supervisor_settings(self) -> SupervisorSettings:
        cfg = self.cfg
        return SupervisorSettings(
            period=cfg.period, u_hold=self.u_hold, u_min=self.u_min, u_max=self.u_max,
            train=cfg.train, retrain=cfg.retrain, stale_after=cfg.stale_after,
            hold_time=cfg.hold_time, ramp_time=cfg.ramp_time, stop_ramp=cfg.stop_ramp,
            fade=self.fade, displacement=cfg.mode == "displacement",
            can_retrain=self.factory is not None, train_gap=cfg.train_gap,
            max_faults=cfg.max_faults, fault_window=cfg.fault_window)

    def _ask(self, ctrl: Controller, calls: tuple[ControllerCall, ...], now: float,
             mru: _Latest, rec: _Record) -> tuple[ControllerReply, Controller]:
        """Make the supervisor's controller calls in order; stop at the first that raises."""
        out: object = None
        for i, call in enumerate(calls):
            a = time.perf_counter()
            try:
                if isinstance(call, Observe):
                    ctrl.observe(call.z)
                elif isinstance(call, Renew):
                    ctrl = self.factory()
                else:
                    ret = ctrl.step(call.t, call.z, call.y, call.v)
                    code = int(getattr(ctrl, "fault", 0))  # the controller's self-check
                    if code:
                        name = _FAULT_NAMES.get(code, "unknown")
                        return ControllerReply(raised=f"self-check: {name} fault ({code})",
                                               failed_at=i, fault=code), ctrl
            except Exception as exc:  # never crash on the controller: a safe stop instead
                return ControllerReply(raised=f"{type(exc).__name__}: {exc}", failed_at=i), ctrl
            if isinstance(call, Step) and not call.catch_up:
                out = ret
                rec.steps.add(time.perf_counter() - a)
                if mru.stamp is not None:
                    rec.ages.add(now - mru.stamp)
        return ControllerReply(output=_as_float(out)), ctrl

    def _handle(self, event: Event, ctrl: Controller, job: _EngageJob, rec: _Record) -> None:
        """Count, log or act on one of the supervisor's events."""
        if isinstance(event, Count):
            rec.counts[event.name] += 1
        elif isinstance(event, Log):
            if event.kind is None:
                log.log(event.level, "%s", event.message)
            else:
                self.ratelog.warn(event.kind, event.message, event.level)
        elif isinstance(event, StartEngage):
            job.start(ctrl, event.t, event.u_now, self.cfg.realtime)
        elif isinstance(event, ModeChange):
            log.debug("mode %s -> %s", event.old.name, event.new.name)

    def _send(self, command: SpoolCommand, now: float, rec: _Record) -> None:
        """Send the command (the final one three times, one sequence number)."""
        data = encode_command(Command(rec.seq, now, command.u, command.mru_seq, command.flags))
        for _ in range(3 if command.final else 1):
            try:
                self.sockets.command.sendto(data, self.sockets.command_addr)
                rec.sent += 1
            except OSError as exc:
                rec.send_errors += 1
                self.ratelog.warn("command send", str(exc))
        rec.seq += 1

    def _result(self, state: SupervisorState, rec: _Record, sched: DeadlineSchedule,
                t0: float) -> LiveResult:
        wall = time.perf_counter() - t0
        from heavecomp import __version__

        cfg, c = self.cfg, rec.counts
        summary = LiveSummary(
            controller=self.name,
            settings={"mode": cfg.mode, "format": cfg.fmt, "period_s": cfg.period,
                      "train_s": cfg.train, "stale_after_s": cfg.stale_after,
                      "hold_time_s": cfg.hold_time, "ramp_time_s": cfg.ramp_time,
                      "retrain_s": cfg.retrain, **self.settings},
            wall_s=wall,
            periods=sched.k + 1 - sched.skipped,
            skipped_periods=sched.skipped,
            deadline_misses=sched.misses,
            jitter_us=rec.jitter.summary(1e6),
            step_us=rec.steps.summary(1e6),
            work_us=rec.work.summary(1e6),
            mru_age_ms=rec.ages.summary(1e3),
            engage_ms=None if state.engage_s is None else 1e3 * state.engage_s,
            engaged_at_s=None if state.engaged_at is None else state.engaged_at - t0,
            mru=self.mru_tracker.stats.as_dict(),
            winch=self.winch_tracker.stats.as_dict(),
            commands={"sent": rec.sent, "send_errors": rec.send_errors,
                      "clipped": c["clipped"], "nonfinite_replaced": c["nonfinite_replaced"],
                      "u_min_sent": rec.u_lo, "u_max_sent": rec.u_hi,
                      "u_min": self.u_min, "u_max": self.u_max, "u_hold": self.u_hold},
            safety={**{k: c[k] for k in SAFETY_COUNTERS}, "implausible_mru": rec.implausible,
                    "mru_biased": rec.biased, "mru_offsets": rec.offsets,
                    "implausible_winch": self.winch_gate.refused,
                    "fault_reason": state.fault_reason,
                    "mode_periods": rec.mode_periods},
            stop_reason="immediate" if self._immediate else str(self._stop),
            version=__version__,
        )
        return LiveResult(summary, rec.trace())
