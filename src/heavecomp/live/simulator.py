"""The other side of the sockets for ``heavecomp live --simulate``: a vessel and a winch.

:class:`Simulator` runs its own deadline schedule at the controller period
(100 Hz) and, every period k (t_k = k dt):

1. drains the command socket and keeps the newest valid command (zero-order
   hold); a command outside [u_min, u_max] is counted and clipped (it never
   should be); if no command arrives for ``watchdog`` seconds the winch ramps
   itself to its holding spool, as a winch PLC's watchdog would;
2. sends the MRU datagram of sample k: the crane-tip heave of the scenario's sea
   (the MRU's remote-heave output at P) with the benchmark's MRU noise, and the
   vessel's roll and pitch, in the heavecomp or TSS1 format, through the fault
   injector (:class:`FaultConfig`);
3. sends the winch feedback (y, v at t_k);
4. steps the drive as the offline engines do, through the same kernel
   (:func:`heavecomp.plant.drive_period`): command through the dead time, load
   m (g + a_P), relief valves, end stop.

The loop dead time: the command computed from sample k reaches the simulator one
period later (the controller runs half a period after the simulator, see
:mod:`heavecomp.live.session`), so the simulated drive delays commands by
``tau - dt`` and the total from measurement to valve is the scenario's tau, as
offline. The true loop latency is measured from the commands' ``mru_seq``.

The sea is synthesised in one-second chunks from the same wave components and
noise streams as :func:`heavecomp.motion.tip_motion` (the same
samples), so a run can go on as long as it is left running; each chunk is made
half a chunk ahead, after a period's datagrams are out (it takes a few
milliseconds, which would otherwise delay that period's MRU sample).

At the end, :meth:`Simulator.report` gives the compensation accuracy (eq. 29 or
30) over the window from ``metric_after`` seconds after the controller first
flagged ENGAGED to its last ENGAGED command (the stop ramp is left out), plus
counters and timing.
"""

from __future__ import annotations

import math
import signal
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from heavecomp._validation import HeavecompInputError, require_nonnegative, require_range
from heavecomp.live.protocol import (
    MAX_DATAGRAM,
    MRU_FORMATS,
    NO_SEQ,
    CommandFlag,
    Malformed,
    MRUSample,
    WinchFeedback,
    WinchFlag,
    decode_command,
    encode_mru,
    encode_tss1,
    encode_winch,
)
from heavecomp.live.safety import failsafe_command
from heavecomp.live.timing import DeadlineSchedule, RingStats, set_realtime
from heavecomp.live.tracking import StreamTracker, Verdict

__all__ = ["WINCH_FAULTS", "MRU_FAULTS", "FAULT_SIZES", "FaultConfig", "RecordMotion",
           "SimConfig", "Simulator", "simulator_process"]

CHUNK = 100  # [samples] sea synthesised per chunk (1 s at 100 Hz)
WINCH_FAULTS = ("dropout", "spike", "frozen", "bias")
#: the kinds of a timed MRU fault (:attr:`FaultConfig.mru`), the same as the winch's
MRU_FAULTS = WINCH_FAULTS
#: the default size of a timed fault of each kind: heave or y [m] of a spike, offset [m]
#: of a bias (MRU, winch)
FAULT_SIZES = {"mru": {"spike": 1e3, "bias": 2.0}, "winch": {"spike": 1e3, "bias": 0.2}}


@dataclass(frozen=True)
class FaultConfig:
    """Faults injected into the MRU stream (probabilities per datagram, independent draws),
    at given times into the MRU's numbering and clock, and into the winch feedback.

    Attributes
    ----------
    drop : float
        Not sent [-].
    malformed : float
        Replaced by a corrupted datagram (a flipped bit, a truncation, garbage, a
        NaN with a valid CRC, a bad character in a TSS1 sentence) [-].
    late : float
        Held back ``late_delay`` before sending (arrives late and out of order) [-].
    reorder : float
        Held back one period (arrives just after the next one) [-].
    duplicate : float
        Sent twice [-].
    bad_status : float
        Sent flagged not valid (heavecomp: VALID bit clear; TSS1: status "f") [-].
    late_delay : float
        Hold-back of late datagrams [s].
    outage : tuple of float or None
        (start, length) [s] since the simulator's start: no MRU datagrams at all.
    spike : tuple of float or None
        (time [s], heave [m]): the one datagram at that time carries this finite but
        absurd heave, with a valid checksum and the next sequence number.
    spikes : tuple of (float, float)
        More such (time [s], heave [m]) datagrams.
    seq_restart : float or None
        Time [s] the MRU reboots: from then on its sequence numbers count from 0 and
        its time stamps from 0 s again.
    seq_jump : tuple of (float, int) or None
        (time [s], n): from then on the MRU's sequence numbers are n higher [-].
    future_stamp : tuple of float or None
        (time [s], offset [s]): the one datagram at that time carries a time stamp
        ``offset`` ahead of the clock.
    winch : tuple of (str, float, float, float), a tuple of them, or None
        (kind, start [s], length [s], size) of a winch-feedback fault (or several, at
        different times): "dropout"
        (no feedback datagrams), "spike" (y replaced by ``size`` [m]), "frozen" (the
        (y, v) at the start repeated, with new sequence numbers) or "bias"
        (y + ``size`` [m]), from ``start`` for ``length``.
    mru : tuple of (str, float, float, float), a tuple of them, or None
        The same for the MRU stream (between the sea and the datagram: every other MRU
        fault acts on top): "dropout" (no MRU datagrams), "spike" (heave replaced by
        ``size`` [m]), "frozen" (the heave at the start repeated, with new sequence
        numbers and time stamps) or "bias" (heave + ``size`` [m]).
    """

    drop: float = 0.0
    malformed: float = 0.0
    late: float = 0.0
    reorder: float = 0.0
    duplicate: float = 0.0
    bad_status: float = 0.0
    late_delay: float = 0.1
    outage: tuple[float, float] | None = None
    spike: tuple[float, float] | None = None
    spikes: tuple[tuple[float, float], ...] = ()
    seq_restart: float | None = None
    seq_jump: tuple[float, int] | None = None
    future_stamp: tuple[float, float] | None = None
    winch: tuple | None = None
    mru: tuple | None = None

    def __post_init__(self) -> None:
        for name in ("drop", "malformed", "late", "reorder", "duplicate", "bad_status"):
            require_range(f"fault rate {name}", getattr(self, name), 0.0, 1.0)
        if self.drop + self.malformed + self.late + self.reorder + self.duplicate > 1.0:
            raise HeavecompInputError(
                "fault rates drop + malformed + late + reorder + duplicate must be <= 1")
        require_range("late_delay [s]", self.late_delay, 0.0, 10.0, lo_open=True)
        if self.outage is not None:
            start, length = self.outage
            require_nonnegative("outage start [s]", start)
            require_range("outage length [s]", length, 0.0, 1e7, lo_open=True)
        for spike in (() if self.spike is None else (self.spike,)) + tuple(self.spikes):
            require_nonnegative("spike time [s]", spike[0])
            if not math.isfinite(spike[1]):
                raise HeavecompInputError("spike heave must be finite (a NaN is malformed)")
        if self.seq_restart is not None:
            require_nonnegative("seq_restart time [s]", self.seq_restart)
        if self.seq_jump is not None:
            require_nonnegative("seq_jump time [s]", self.seq_jump[0])
            if not isinstance(self.seq_jump[1], int) or not 0 <= self.seq_jump[1] < 2**31:
                raise HeavecompInputError(f"seq_jump size must be an integer 0..2^31, got"
                                          f" {self.seq_jump[1]!r}")
        if self.future_stamp is not None:
            require_nonnegative("future_stamp time [s]", self.future_stamp[0])
            require_range("future_stamp offset [s]", self.future_stamp[1], -1e9, 1e9)
        for what in ("winch", "mru"):
            value = getattr(self, what)
            if value is not None and isinstance(value[0], str):  # one fault
                object.__setattr__(self, what, (tuple(value),))
            for kind, start, length, size in getattr(self, what) or ():
                if kind not in WINCH_FAULTS:
                    raise HeavecompInputError(f"unknown {what} fault {kind!r}; choose one of"
                                              f" {', '.join(WINCH_FAULTS)}")
                require_nonnegative(f"{what} fault start [s]", start)
                require_range(f"{what} fault length [s]", length, 0.0, 1e7, lo_open=True)
                require_range(f"{what} fault size", size, -1e300, 1e300)

    def all_spikes(self, dt: float) -> list[tuple[int, float]]:
        """(sample index, heave [m]) of every spike, in time order."""
        both = (() if self.spike is None else (self.spike,)) + tuple(self.spikes)
        return sorted((int(round(t / dt)), float(h)) for t, h in both)


@dataclass(frozen=True)
class RecordMotion:
    """A measured record as the simulated crane tip's motion (arrays at the loop period).

    Attributes
    ----------
    path : str
        Where it came from (for the report).
    z, vz, az : np.ndarray
        True displacement [m], speed [m/s] and acceleration [m/s^2] of the tip.
    z_meas : np.ndarray
        What the MRU sends [m] (the rig's noise and lag).
    duration : float
        Its usable length [s]; past it the tip holds its last position.
    """

    path: str
    z: np.ndarray
    vz: np.ndarray
    az: np.ndarray
    z_meas: np.ndarray
    duration: float


@dataclass(frozen=True)
class SimConfig:
    """The simulated vessel and winch.

    Attributes
    ----------
    scenario : Scenario
        The run (a :class:`heavecomp.scenarios.Scenario`, or anything with its ``sea``,
        ``mode``, ``seed``, ``system`` and ``speed_mode``; the live layer takes it as
        given and imports no simulation):
        Sea, mode, seed, winch, dead time tau, dt, MRU noise and vessel (its
        timeline fields are not used).
    fmt : str
        MRU datagram format, "heavecomp" or "tss1".
    faults : FaultConfig
        Faults injected into the MRU stream.
    duration : float or None
        Stop after this long [s] (None: when told to).
    transport : float
        Part of tau spent in transport (the command reaches the drive one period
        later than offline) [s]; the drive delays by tau - transport.
    metric_after : float
        Start of the accuracy window after the controller engaged [s] (AHC-Bench:
        20 s after switch-on).
    min_window : float
        Shortest accuracy window reported [s].
    watchdog : float
        No command for this long: the winch ramps itself to its holding spool [s].
    watchdog_ramp : float
        Duration of that ramp [s].
    spin : float
        Busy-wait before each period [s].
    realtime : bool
        Run the simulator process under SCHED_FIFO (see
        :func:`heavecomp.live.timing.set_realtime`).
    record : RecordMotion or None
        Replay a measured record instead of the scenario's sea: its motion as prepared
        by :func:`heavecomp.simulation.measured.record_motion` (``heavecomp live`` does
        that for ``--motion``; the rig's MRU
        noise added from the seed); the vessel's attitude is then level.
    """

    scenario: Any
    fmt: str = "heavecomp"
    faults: FaultConfig = field(default_factory=FaultConfig)
    duration: float | None = None
    transport: float | None = None
    metric_after: float = 20.0
    min_window: float = 5.0
    watchdog: float = 0.25
    watchdog_ramp: float = 2.0
    spin: float = 1e-3
    realtime: bool = False
    record: RecordMotion | None = None

    def __post_init__(self) -> None:
        from heavecomp.system import System

        missing = [a for a in ("sea", "mode", "seed", "system", "speed_mode")
                   if not hasattr(self.scenario, a)]
        if missing or not isinstance(self.scenario.system, System):
            raise HeavecompInputError("scenario must be a heavecomp.scenarios.Scenario (its"
                                      " sea, mode, seed and system)")
        if self.fmt not in MRU_FORMATS:
            raise HeavecompInputError(f"unknown format {self.fmt!r}; choose one of {MRU_FORMATS}")
        if self.duration is not None:
            require_range("simulator duration [s]", self.duration, 0.0, 1e7, lo_open=True)
        if self.transport is not None:
            require_range("transport [s]", self.transport, 0.0, self.scenario.system.delay)
        require_nonnegative("metric_after [s]", self.metric_after)
        require_nonnegative("min_window [s]", self.min_window)
        require_range("watchdog [s]", self.watchdog, 0.0, 10.0, lo_open=True)
        require_nonnegative("watchdog_ramp [s]", self.watchdog_ramp)

    @property
    def drive_delay(self) -> float:
        """Dead time of the simulated drive, tau - transport [s]."""
        tr = self.scenario.system.dt if self.transport is None else self.transport
        return max(self.scenario.system.delay - tr, 0.0)


class _Sea:
    """Crane-tip motion and vessel attitude, synthesised chunk by chunk."""

    def __init__(self, sc: Any) -> None:
        from heavecomp.motion import N_COMPONENTS, sea_transfer, streams
        from heavecomp.sea import wave_components

        vessel = sc.system.crane_vessel()
        sea_rng, self.noise_rng = streams(sc.seed)  # the streams tip_motion uses
        comp = wave_components(sc.sea, sea_rng, n_components=N_COMPONENTS)
        a = comp.complex_amplitude()
        self.omega = comp.omega
        self.c_tip = a * sea_transfer(vessel, comp.omega, sc.sea)
        raos = getattr(vessel, "raos", None)  # a heave-only stand-in has no attitude
        if raos is None:
            self.c_roll = self.c_pitch = np.zeros_like(a)
        else:
            _, roll, pitch = raos.interpolate(comp.omega, sc.sea.heading)
            self.c_roll = a * roll
            self.c_pitch = -a * pitch  # body frame: bow down +; MRU convention: bow up +
        self.dt = sc.system.dt
        self.noise_std = sc.system.mru.white_noise
        self.latency = sc.system.mru.latency
        # an inertial MRU: its filter warmed up on the same sea, its state carried on, so
        # that the chunks give the outputs of heavecomp.motion.tip_motion's one call
        self.instrument = sc.system.mru.inertial(self.dt)
        self.mru_state = None
        self.mru_next = 0  # the first sample the inertial MRU has not measured yet
        if self.instrument is not None:
            from heavecomp.motion import warmed_up

            self.mru_state = warmed_up(self.instrument, self.omega, self.c_tip, self.dt,
                                       self.noise_rng)

    def chunk(self, k0: int, n: int) -> dict[str, np.ndarray]:
        """Samples k0 .. k0 + n (n + 1 of the true signals, n of the measured heave)."""
        from heavecomp.sea import synthesize

        t0, dt, m = k0 * self.dt, self.dt, n + 1
        out = {
            "z": synthesize(self.omega, self.c_tip, t0, dt, m, derivative=0),
            "vz": synthesize(self.omega, self.c_tip, t0, dt, m, derivative=1),
            "az": synthesize(self.omega, self.c_tip, t0, dt, m, derivative=2),
            "roll": synthesize(self.omega, self.c_roll, t0, dt, m, derivative=0),
            "pitch": synthesize(self.omega, self.c_pitch, t0, dt, m, derivative=0),
        }
        if self.instrument is not None:
            from heavecomp.mru import mru_step

            if k0 > self.mru_next:  # a skipped stretch: the MRU measured it all the same
                skipped = synthesize(self.omega, self.c_tip, self.mru_next * dt, dt,
                                     k0 - self.mru_next, derivative=2)
                _, self.mru_state = mru_step(self.instrument, self.mru_state, skipped,
                                             self.noise_rng)
            elif k0 < self.mru_next:
                raise RuntimeError(f"MRU chunk at sample {k0} after {self.mru_next}: the"
                                   " inertial MRU's state runs forward only")
            self.mru_next = k0 + n
            mru, self.mru_state = mru_step(self.instrument, self.mru_state, out["az"][:n],
                                           self.noise_rng)
            out["z_meas"] = mru.heave
            return out
        measured = out["z"][:n]
        if self.latency > 0.0:  # the MRU's output lags the motion
            measured = synthesize(self.omega, self.c_tip, t0 - self.latency, dt, n,
                                  derivative=0)
        out["z_meas"] = measured + self.noise_std * self.noise_rng.standard_normal(n)
        return out


class _Record:
    """A measured record as the crane tip's motion, with :class:`_Sea`'s interface.

    Past the record's end the tip holds its last position (at rest).
    """

    def __init__(self, record: RecordMotion) -> None:
        self.arrays = {"z": record.z, "vz": record.vz, "az": record.az,
                       "z_meas": record.z_meas}
        self.duration = record.duration

    def chunk(self, k0: int, n: int) -> dict[str, np.ndarray]:
        """Samples k0 .. k0 + n (n + 1 of the true signals, n of the measured heave)."""
        out = {}
        for name, a in self.arrays.items():
            m = n if name == "z_meas" else n + 1
            idx = np.minimum(np.arange(k0, k0 + m), a.size - 1)
            piece = a[idx].copy()
            if name in ("vz", "az"):
                piece[np.arange(k0, k0 + m) >= a.size] = 0.0  # at rest after the end
            out[name] = piece
        out["roll"] = out["pitch"] = np.zeros(n + 1)
        return out


def _corrupt(data: bytes, fmt: str, rng: np.random.Generator) -> bytes:
    """A datagram that no decoder accepts, made from ``data``."""
    kind = int(rng.integers(4))
    if kind == 0:  # truncated
        return data[: int(rng.integers(0, len(data) - 3))]
    if kind == 1:  # garbage of a random length
        return b"#" + rng.bytes(int(rng.integers(0, 64)))
    if fmt == "tss1":  # a character that is valid nowhere in a sentence
        i = int(rng.integers(1, 25))
        return data[:i] + b"#" + data[i + 1:]
    if kind == 2:  # one bit flipped: CRC-32 catches every single-bit error
        i = int(rng.integers(len(data)))
        return data[:i] + bytes([data[i] ^ (1 << int(rng.integers(8)))]) + data[i + 1:]
    import struct
    import zlib

    bad = data[:16] + struct.pack("<d", math.nan) + data[24:-4]  # NaN heave, valid CRC
    return bad + struct.pack("<I", zlib.crc32(bad))


class Simulator:
    """Simulated vessel + winch exchanging datagrams with the live controller.

    Parameters
    ----------
    config : SimConfig
        What to simulate.
    mru_addr, winch_addr : tuple of (str, int)
        Where the MRU datagrams and the winch feedback go.
    host : str
        Address the command socket binds to.
    command_port : int
        Its port (0: any free one, see :attr:`command_port`).
    """

    def __init__(
        self,
        config: SimConfig,
        mru_addr: tuple[str, int],
        winch_addr: tuple[str, int],
        host: str = "127.0.0.1",
        command_port: int = 0,
    ) -> None:
        from heavecomp.delay import DeadTime
        from heavecomp.plant import Plant

        self.cfg = config
        sc = config.scenario
        self.mru_addr, self.winch_addr = tuple(mru_addr), tuple(winch_addr)
        # the true drive of every run (orifice valve, 1 ms sub-steps, limits at each one)
        sy = sc.system
        self.plant = Plant(sy.winch, DeadTime(config.drive_delay, sy.dt), kind=sy.plant_kind,
                           max_step=sy.plant_step, end_stop=sy.end_stop)
        from heavecomp.plant import DriveLoop, drive_period

        # compile (or load) the drive's period now, not in the first real-time period
        hold = sc.system.winch.hold_spool
        drive_period(self.plant.params(), self.plant.linear_stack, self.plant.x_hold,
                     np.full(2, hold), 0, DriveLoop(sy.dt, config.drive_delay, 0.0, 0.0), 0.0,
                     hold, 0.0, 0.0)
        self.u_min, self.u_max = sc.system.winch.command_limits()
        self.u_hold = sc.system.winch.hold_spool
        self.sea = _Sea(sc) if config.record is None else _Record(config.record)
        self.fault_rng = np.random.default_rng(np.random.SeedSequence(sc.seed).spawn(3)[2])
        from heavecomp.live.sockets import bind_error

        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, command_port))
        except OSError as exc:
            self.sock.close()
            raise bind_error(exc, host, command_port, "command", "--command-port") from None
        self.sock.setblocking(False)
        self.command_port = self.sock.getsockname()[1]
        self._report: dict = {}

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()

    def report(self) -> dict:
        """What the last :meth:`run` measured (JSON-ready)."""
        return dict(self._report)

    def run(self, t0: float, stop: Callable[[], bool] | None = None) -> dict:
        """Run from ``t0`` (:func:`time.perf_counter` clock) until ``stop()`` or ``duration``."""
        from heavecomp.plant import DriveLoop, drive_period

        cfg, sc, plant = self.cfg, self.cfg.scenario, self.plant
        dt = sc.system.dt
        n_max = None if cfg.duration is None else int(round(cfg.duration / dt))
        r_eff = plant.winch.effective_radius
        pp, lin = plant.params(), plant.linear_stack
        x = plant.x_hold
        ring, ip = np.full(plant.dead_time.whole + 1, self.u_hold), 0  # the drive's dead time
        loop = DriveLoop(dt, plant.dead_time.delay, 0.0, 0.0)  # (no operator travel)
        tracker = StreamTracker(dt, late_after=10.0)
        sched = DeadlineSchedule(dt, t0, cfg.spin)
        jitter = RingStats(360_000)
        commands = _Commands(self, tracker, t0)
        mru = _MRUInjector(cfg.faults, dt, cfg.fmt, self.fault_rng,
                           lambda data: self._send(data, self.mru_addr))
        winch = _WinchInjector(cfg.faults)
        chunks = _Chunks(self.sea)
        u_lo, u_hi = math.inf, -math.inf
        while True:
            k, target, now = sched.next()
            if n_max is not None and k >= n_max:
                break
            jitter.add(abs(now - target))
            j = chunks.at(k)  # (after skipped periods: a jump to another chunk)
            cur = chunks.cur
            # 1. commands
            commands.drain(k, now)
            age = now - commands.t
            u_app = failsafe_command(commands.u, self.u_hold, age, cfg.watchdog,
                                     cfg.watchdog_ramp)
            watchdog = age > cfg.watchdog
            commands.stats["watchdog_periods"] += watchdog
            u_lo, u_hi = min(u_lo, u_app), max(u_hi, u_app)
            # 2. MRU sample k, through the fault injector
            y, v = r_eff * x[2], r_eff * x[3]
            chunks.record(j, y, v, u_app)
            t_k = k * dt
            mru.send(k, now, t_k, float(cur["z_meas"][j]), float(cur["roll"][j]),
                     float(cur["pitch"][j]), float(cur["az"][j]))
            # 3. winch feedback, through its fault injector
            flags = WinchFlag.VALID | (WinchFlag.WATCHDOG if watchdog else WinchFlag(0))
            y_sent, v_sent, send = winch.feedback(t_k, y, v)
            if send:
                self._send(encode_winch(WinchFeedback(k, now, y_sent, v_sent, flags)),
                           self.winch_addr)
            # 4. the drive, as in run_reference (no operator travel)
            _, ip = drive_period(pp, lin, x, ring, ip, loop, t_k, u_app, cur["az"][j],
                                 cur["az"][j + 1])
            sched.finish()
            chunks.ahead(j)  # synthesise the next chunk in the slack
            if stop is not None and stop():
                break
        self._report = self._summarise(chunks.records(),
                                       (commands.engaged_k, commands.engaged_last), sched,
                                       jitter, commands.latency, mru.injected, tracker,
                                       commands.stats, (u_lo, u_hi))
        self._report["winch_injected"] = winch.injected
        self._report["mru_fault_periods"] = mru.timed
        return self.report()

    def _send(self, data: bytes, addr: tuple[str, int]) -> int:
        try:
            self.sock.sendto(data, addr)
            return 1
        except OSError:
            return 0

    def _summarise(self, a, engaged, sched, jitter, latency, injected, tracker, cmd_stats,
                   u_range) -> dict:
        from heavecomp.metrics import compensation_accuracy, rms_efficiency

        sc, dt = self.cfg.scenario, self.cfg.scenario.system.dt
        engaged_k, engaged_last = engaged
        run = np.isfinite(a["y"])  # periods that ran
        a = {key: v[run] for key, v in a.items()}
        n = a["y"].size
        out: dict = {
            "mode": sc.mode, "format": self.cfg.fmt, "seed": sc.seed,
            **({"hs_m": sc.sea.hs, "tp_s": sc.sea.tp} if self.cfg.record is None
               else {"motion_file": self.cfg.record.path}),
            "delay_s": sc.system.delay, "drive_delay_s": self.cfg.drive_delay,
            "periods": sched.k + 1 - sched.skipped, "skipped_periods": sched.skipped,
            "deadline_misses": sched.misses, "jitter_us": jitter.summary(1e6).as_dict(),
            "loop_latency_ms": latency.summary(1e3).as_dict(),
            "mru_injected": injected,
            "commands": {**tracker.stats.as_dict(), **cmd_stats,
                         "u_applied_min": u_range[0], "u_applied_max": u_range[1]},
            "engaged_at_s": None if engaged_k is None else engaged_k * dt,
            "accuracy_pct": None, "rms_efficiency_pct": None, "metric_window_s": None,
            "max_stroke_m": float(np.max(np.abs(a["y"]))) if n else None,
            "note": "",
        }
        if engaged_k is None:
            out["note"] = "the controller never engaged: no accuracy"
            return out
        # from metric_after after engaging to the last ENGAGED command (not the stop ramp)
        k_a = engaged_k + int(round(self.cfg.metric_after / dt))
        sel = (a["k"] >= k_a) & (a["k"] <= engaged_last)
        if not sel.any() or (engaged_last + 1 - k_a) * dt < self.cfg.min_window:
            out["note"] = (f"accuracy window shorter than {self.cfg.min_window:g} s"
                           f" ({self.cfg.metric_after:g} s after engaging): no accuracy")
            return out
        key, ref_key = ("v", "vz") if sc.speed_mode else ("y", "z")
        o, ref = a[key][sel], a[ref_key][sel]
        out["accuracy_pct"] = 100.0 * compensation_accuracy(o, ref)
        out["rms_efficiency_pct"] = 100.0 * rms_efficiency(o, ref)
        out["metric_window_s"] = [k_a * dt, (engaged_last + 1) * dt]
        out["accuracy_name"] = "Hc (eq. 29)" if sc.speed_mode else "Pc (eq. 30)"
        return out


class _Chunks:
    """The sea in chunks of :data:`CHUNK` periods (the next one made half a chunk ahead,
    in a period's slack), and the records of the periods that ran (NaN where one was
    skipped)."""

    def __init__(self, sea: _Sea | _Record) -> None:
        self.sea = sea
        self.rec: dict[str, list[np.ndarray]] = {key: [] for key in
                                                 ("k", "y", "v", "u", "z", "vz")}
        self.cur: dict[str, np.ndarray] = {}
        self.nxt: dict[str, np.ndarray] | None = None  # the next chunk, made ahead of time
        self.nxt_k0 = -1
        self.k0 = -CHUNK

    def at(self, k: int) -> int:
        """Period ``k``'s index in the current chunk (switching chunks where it is past)."""
        if k >= self.k0 + CHUNK:
            self._keep()
            self.k0 = k0 = k - (k % CHUNK)
            cur = self.nxt if self.nxt is not None and self.nxt_k0 == k0 else \
                self.sea.chunk(k0, CHUNK)
            self.nxt = None
            cur["k"] = np.arange(k0, k0 + CHUNK)
            for key in ("y", "v", "u"):
                cur[key] = np.full(CHUNK, np.nan)
            self.cur = cur
        return k - self.k0

    def record(self, j: int, y: float, v: float, u: float) -> None:
        """The winch's (y [m], v [m/s]) and the command applied [-] at index ``j``."""
        self.cur["y"][j], self.cur["v"][j], self.cur["u"][j] = y, v, u

    def ahead(self, j: int) -> None:
        """Past the middle of the chunk: make the next one now (once)."""
        if self.nxt is None and j >= CHUNK // 2:
            self.nxt_k0 = self.k0 + CHUNK
            self.nxt = self.sea.chunk(self.nxt_k0, CHUNK)

    def _keep(self) -> None:
        """The current chunk's records (the sea's true heave and speed with them)."""
        if self.cur:
            for key in ("z", "vz"):
                self.rec[key].append(self.cur[key][:CHUNK])
            for key in ("k", "y", "v", "u"):
                self.rec[key].append(self.cur[key])

    def records(self) -> dict[str, np.ndarray]:
        """Every record so far, one array each."""
        self._keep()
        self.cur = {}
        return {key: np.concatenate(v) if v else np.zeros(0) for key, v in self.rec.items()}


class _Commands:
    """The command socket's side: the newest valid command (zero-order hold), its time,
    the controller's ENGAGED periods, the loop latency and the command counts."""

    def __init__(self, sim: Simulator, tracker: StreamTracker, t0: float) -> None:
        self.sim, self.tracker = sim, tracker
        self.dt = sim.cfg.scenario.system.dt
        self.buf = bytearray(MAX_DATAGRAM)
        self.u, self.t = sim.u_hold, t0
        self.engaged_k: int | None = None
        self.engaged_last = -1  # last period an ENGAGED command arrived
        self.latency = RingStats(360_000)
        self.stats = {"malformed": 0, "out_of_limit": 0, "final_received": False,
                      "watchdog_periods": 0}

    def drain(self, k: int, now: float) -> None:
        """Read what arrived (64 datagrams at most) in period ``k`` at ``now``."""
        sim, stats = self.sim, self.stats
        for _ in range(64):
            try:
                nb = sim.sock.recv_into(self.buf)
            except (BlockingIOError, OSError):
                break
            msg = decode_command(bytes(self.buf[:nb]))
            if isinstance(msg, Malformed):
                stats["malformed"] += 1
                continue
            if self.tracker.offer(msg.seq, msg.timestamp, now) != Verdict.NEW:
                continue
            u = msg.u
            if not sim.u_min <= u <= sim.u_max:
                stats["out_of_limit"] += 1
                u = min(max(u, sim.u_min), sim.u_max)
            self.u, self.t = u, now
            if msg.flags & CommandFlag.ENGAGED:
                self.engaged_last = k
                if self.engaged_k is None:
                    self.engaged_k = k
            if msg.flags & CommandFlag.FINAL:
                stats["final_received"] = True
            if msg.mru_seq != NO_SEQ and msg.flags & CommandFlag.ENGAGED:
                self.latency.add((k - msg.mru_seq) * self.dt)


class _MRUInjector:
    """The MRU stream through :class:`FaultConfig`: the timed faults of the heave, an
    outage, spikes, the MRU's numbering and clock (restart, jump, a future stamp), then
    the datagram's faults (drop, malformed, late, reorder, duplicate, bad status), with
    their counts (``injected``; ``timed``: periods of each timed fault)."""

    def __init__(self, faults: FaultConfig, dt: float, fmt: str, rng: np.random.Generator,
                 send: Callable[[bytes], int]) -> None:
        self.faults, self.fmt, self.rng, self._send = faults, fmt, rng, send
        self.injected = dict.fromkeys(
            ("sent", "dropped", "malformed", "late", "reordered", "duplicated", "bad_status",
             "outage", "spike", "seq_restart", "seq_jump", "future_stamp"), 0)
        self.timed = dict.fromkeys(MRU_FAULTS, 0)
        self.frozen: float | None = None
        self.k_restart = (None if faults.seq_restart is None
                          else int(round(faults.seq_restart / dt)))
        self.t_restart = 0.0  # the rebooted MRU's clock starts here
        # one-shot events fire in the first period at or after their time (a period the
        # schedule skipped does not lose them)
        self.k_jump = None if faults.seq_jump is None else int(round(faults.seq_jump[0] / dt))
        self.k_future = (None if faults.future_stamp is None
                         else int(round(faults.future_stamp[0] / dt)))
        self.spikes = faults.all_spikes(dt)
        self.pending: list[tuple[int, bytes]] = []
        self.late_periods = max(int(round(faults.late_delay / dt)), 1)
        self.edges = np.cumsum([faults.drop, faults.malformed, faults.late, faults.reorder,
                                faults.duplicate])

    def send(self, k: int, now: float, t_k: float, z: float, roll: float, pitch: float,
             az: float) -> None:
        """Sample ``k`` (heave ``z`` [m], attitude [rad], vertical acceleration [m/s^2])
        through the faults, then what is due of the held-back datagrams."""
        z_sent = self._heave(t_k, z)
        outage = self.faults.outage
        if outage is not None and outage[0] <= t_k < outage[0] + outage[1]:
            self.injected["outage"] += 1
        elif not self._dropout(t_k):
            self._datagram(k, now, z_sent, roll, pitch, az)
        if self.pending:
            due = [d for kk, d in self.pending if kk <= k]
            self.pending = [(kk, d) for kk, d in self.pending if kk > k]
            for d in due:
                self.injected["sent"] += self._send(d)

    def _timed(self, t_k: float) -> tuple | None:
        """The timed MRU fault acting at ``t_k`` (None: none)."""
        return next((f for f in self.faults.mru or () if f[1] <= t_k < f[1] + f[2]), None)

    def _heave(self, t_k: float, z: float) -> float:
        """The heave as the MRU sends it at ``t_k`` under a timed fault [m]."""
        mf = self._timed(t_k)
        if mf is None:
            self.frozen = None
            return z
        self.timed[mf[0]] += 1
        if mf[0] == "spike":
            return float(mf[3])
        if mf[0] == "bias":
            return z + float(mf[3])
        if mf[0] == "frozen":  # the heave at the start, repeated
            self.frozen = z if self.frozen is None else self.frozen
            return self.frozen
        return z

    def _dropout(self, t_k: float) -> bool:
        """Whether a timed dropout keeps the datagram back at ``t_k``."""
        mf = self._timed(t_k)
        return mf is not None and mf[0] == "dropout"

    def _datagram(self, k: int, now: float, z: float, roll: float, pitch: float,
                  az: float) -> None:
        """Sample ``k``'s datagram: spikes, numbering and clock, format, datagram faults."""
        faults, rng, injected = self.faults, self.rng, self.injected
        valid = not (faults.bad_status and rng.random() < faults.bad_status)
        injected["bad_status"] += not valid
        if self.spikes and k >= self.spikes[0][0]:
            z = self.spikes.pop(0)[1]
            injected["spike"] += 1
        seq, stamp = k, now
        if self.k_restart is not None and k >= self.k_restart:  # rebooted: from 0, both
            if not injected["seq_restart"]:
                self.k_restart, self.t_restart = k, now
                injected["seq_restart"] += 1
            seq, stamp = k - self.k_restart, now - self.t_restart
        if self.k_jump is not None and k >= self.k_jump:
            seq = (seq + faults.seq_jump[1]) % 2**32
            injected["seq_jump"] = 1
        if self.k_future is not None and k >= self.k_future and not injected["future_stamp"]:
            stamp += faults.future_stamp[1]
            injected["future_stamp"] += 1
        if self.fmt == "tss1":
            data = encode_tss1(z, roll, pitch, "F" if valid else "f", az)
        else:
            data = encode_mru(MRUSample(seq, stamp, z, roll, pitch, valid))
        r = rng.random()
        edges = self.edges
        if r < edges[0]:
            injected["dropped"] += 1
            data = b""
        elif r < edges[1]:
            injected["malformed"] += 1
            data = _corrupt(data, self.fmt, rng)
        elif r < edges[2]:
            injected["late"] += 1
            self.pending.append((k + self.late_periods, data))
            data = b""
        elif r < edges[3]:
            injected["reordered"] += 1
            self.pending.append((k + 1, data))
            data = b""
        elif r < edges[4]:
            injected["duplicated"] += 1
            self._send(data)
        if data:
            injected["sent"] += self._send(data)


class _WinchInjector:
    """The winch feedback through :attr:`FaultConfig.winch` (``injected``: periods of each
    fault)."""

    def __init__(self, faults: FaultConfig) -> None:
        self.faults = faults
        self.frozen: tuple[float, float] | None = None
        self.injected = dict.fromkeys(WINCH_FAULTS, 0)

    def feedback(self, t_k: float, y: float, v: float) -> tuple[float, float, bool]:
        """``(y, v, send)`` as the winch sends them at ``t_k`` [m, m/s]."""
        wf = next((f for f in self.faults.winch or () if f[1] <= t_k < f[1] + f[2]), None)
        if wf is None:
            self.frozen = None
            return y, v, True
        self.injected[wf[0]] += 1
        if wf[0] == "dropout":
            return y, v, False
        if wf[0] == "spike":
            return wf[3], v, True
        if wf[0] == "bias":
            return y + wf[3], v, True
        self.frozen = (y, v) if self.frozen is None else self.frozen  # at the start
        return (*self.frozen, True)


def simulator_process(
    config: SimConfig,
    mru_addr: tuple[str, int],
    winch_addr: tuple[str, int],
    host: str,
    command_port: int,
    conn,
    stop_event,
) -> None:
    """Entry point of the simulator process (:mod:`multiprocessing`, spawn).

    Protocol on ``conn``: sends ``("ready", command_port)``, waits for
    ``("start", t0)`` (or ``("quit",)``), runs until ``stop_event`` is set, sends
    ``("report", dict)``. Any failure is sent as ``("error", one line)``. SIGINT is
    ignored: the parent stops the simulator, after its own clean stop.

    Run as a child process, it dies with its parent, the controller, however that
    ends (SIGKILL included), so that it never keeps the command port: on Linux the
    kernel kills it (the parent-death signal, set first thing; its command name is
    then ``heavecomp-sim``), and on every system a daemon thread that sees the
    parent's end of the spawn pipe close (or the parent pid change; it wakes twice
    a second, for microseconds) closes the socket and exits at once.
    """
    import multiprocessing
    import os
    import sys
    import threading
    from multiprocessing.connection import wait

    parent = multiprocessing.parent_process()  # None: called in-process, not a child
    held: list[socket.socket] = []  # what the parent watch closes before it exits
    if parent is not None:
        if sys.platform.startswith("linux"):
            import ctypes

            try:  # prctl(2): PR_SET_PDEATHSIG = 1, PR_SET_NAME = 15
                prctl = ctypes.CDLL(None, use_errno=True).prctl
                prctl.argtypes = [ctypes.c_int] + [ctypes.c_ulong] * 4
                prctl(1, signal.SIGKILL, 0, 0, 0)  # when the thread that spawned us ends
                name = ctypes.create_string_buffer(b"heavecomp-sim")
                prctl(15, ctypes.addressof(name), 0, 0, 0)
            except (OSError, AttributeError):  # no prctl: the watch below alone
                pass
        if os.getppid() != parent.pid:  # the parent died before the signal was set
            os._exit(1)

        def watch() -> None:
            while os.getppid() == parent.pid and not wait([parent.sentinel], 0.5):
                pass
            try:
                for s in held:
                    s.close()
            finally:
                os._exit(1)  # now: no cleanup that could wait on the dead parent

        threading.Thread(target=watch, name="heavecomp-parent-watch", daemon=True).start()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    sim = None
    try:
        sim = Simulator(config, mru_addr, winch_addr, host, command_port)
        held.append(sim.sock)
        conn.send(("ready", sim.command_port))
        msg = conn.recv()
        if msg[0] == "start":
            rt = set_realtime() if config.realtime else "off"
            report = sim.run(float(msg[1]), stop_event.is_set)
            report["realtime"] = rt
            conn.send(("report", report))
    except BaseException as exc:  # the parent reports it as one line
        try:
            conn.send(("error", f"{type(exc).__name__}: {exc}" if not isinstance(
                exc, HeavecompInputError) else str(exc)))
        except OSError:
            pass
    finally:
        if sim is not None:
            sim.close()
        time.sleep(0.01)
