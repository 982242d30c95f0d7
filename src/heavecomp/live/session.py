"""A live session: the controller loop, and with ``--simulate`` the simulator process.

:func:`run_session` binds the sockets, starts the simulator (a separate process,
``multiprocessing`` with the spawn method, so that the two deadline schedules do
not share an interpreter lock), builds and warms up the controller meanwhile, and
then starts both schedules from one instant t0: the simulator's periods at
``t0 + k dt``, the controller's half a period later, so that each period the
controller finds the MRU sample and winch feedback the simulator has just sent
and its command reaches the simulator before the simulator's next period.
Without a simulator the loop starts at once and serves whatever MRU and winch
are on the other side.

The simulator process dies with this one, however it ends (SIGKILL included):
see :func:`heavecomp.live.simulator.simulator_process`. A port in use is one
line naming the process that holds it (:func:`heavecomp.live.sockets.bind_error`).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

from heavecomp._validation import HeavecompInputError
from heavecomp.live.results import LiveResult
from heavecomp.live.runtime import LiveConfig, LiveRuntime, make_controller, warm_up
from heavecomp.live.simulator import SimConfig
from heavecomp.live.sockets import LiveSockets, open_sockets
from heavecomp.system import System

__all__ = ["SessionResult", "run_session"]

log = logging.getLogger("heavecomp.live")

START_DELAY = 0.2  # [s] from the start message to the first period
READY_TIMEOUT = 120.0  # [s] for the simulator process to get ready


@dataclass(frozen=True)
class SessionResult:
    """The controller loop's result, and the simulator's report (None without one)."""

    live: LiveResult
    simulator: dict | None


def run_session(
    controller: Any,
    config: LiveConfig,
    simulator: SimConfig | None = None,
    host: str = "127.0.0.1",
    mru_port: int = 5601,
    winch_port: int = 5602,
    command_port: int = 5603,
    system: System | None = None,
    warm: bool = True,
    settings: dict | None = None,
    on_start: Callable[[LiveSockets], None] | None = None,
) -> SessionResult:
    """Run one live session; see the module docstring.

    Parameters
    ----------
    controller : str or ControllerSpec
        Controller name (:data:`heavecomp.live.runtime.LIVE_CONTROLLERS`) or spec.
    config : LiveConfig
        Loop settings (its ``duration`` ends the session).
    simulator : SimConfig or None
        Run this simulated vessel and winch on the other side.
    host : str
        Address everything binds to and sends to.
    mru_port, winch_port, command_port : int
        UDP ports (0: any free one; with a simulator the command port may be 0 too).
    system : System or None
        The system the controller is designed for (its drive, dead time, MRU lag;
        None: with a simulator, the simulated one's; else the default system at the
        loop's period).
    warm : bool
        Run a throwaway controller first (compiles the numba kernels).
    settings : dict or None
        Extra entries for the summary's settings.
    on_start : callable or None
        Called with the bound sockets just before the loop starts (a banner).
    """
    import multiprocessing as mp

    if command_port == 0 and simulator is None:
        raise HeavecompInputError("--command-port 0 (any free port) needs --simulate")
    # with a simulator, the command port is the one it binds (it says which)
    name = getattr(controller, "name", controller)
    if system is None:
        system = (simulator.scenario.system if simulator is not None
                  else System(dt=config.period))
    spec = system.winch.spec  # the winch gate's range and speed from the drive
    config = replace(config, winch_range=max(config.winch_range, spec.stroke + 0.5),
                     winch_speed=max(config.winch_speed, 1.5 * spec.max_speed))
    sockets = open_sockets(host, mru_port, winch_port, command_port or 1)
    proc = conn = stop = None
    started = False
    try:
        if simulator is not None:
            ctx = mp.get_context("spawn")
            conn, child = ctx.Pipe()
            stop = ctx.Event()
            from heavecomp.live.simulator import simulator_process

            # on Linux the child dies when the thread that starts it ends (its parent-death
            # signal), so this thread stays here until the child is joined (finally below)
            p = ctx.Process(
                target=simulator_process, name="heavecomp-simulator", daemon=True,
                args=(simulator, sockets.mru_addr, sockets.winch_addr, sockets.mru_addr[0],
                      command_port, child, stop),
            )
            p.start()
            proc = p
        ctrl = make_controller(controller, config.mode, system)
        if warm:
            try:
                warm_up(make_controller(controller, config.mode, system), config.period)
            except Exception as exc:  # only a compile-ahead: the real run reports problems
                log.debug("warm-up failed: %s", exc)
        t0 = None
        if proc is not None:
            if not conn.poll(READY_TIMEOUT):
                raise HeavecompInputError("the simulator did not start within"
                                          f" {READY_TIMEOUT:g} s")
            msg = conn.recv()
            if msg[0] != "ready":
                raise HeavecompInputError(f"simulator: {msg[1]}")
            sockets.command_addr = (sockets.command_addr[0], int(msg[1]))
            t0 = time.perf_counter() + START_DELAY
            conn.send(("start", t0))
            started = True
            t0 += 0.5 * config.period
        info = {"host": sockets.mru_addr[0], "mru_port": sockets.mru_addr[1],
                "winch_port": sockets.winch_addr[1], "command_port": sockets.command_addr[1],
                "simulate": simulator is not None, **(settings or {})}
        log.info("live: %s; MRU on %s:%d, winch feedback on %s:%d, commands to %s:%d",
                 name, *sockets.mru_addr, *sockets.winch_addr, *sockets.command_addr)
        def factory():
            return make_controller(controller, config.mode, system)

        runtime = LiveRuntime(ctrl, config, sockets, name=name, settings=info,
                              factory=factory)
        if on_start is not None:
            on_start(sockets)
        result = runtime.run(t0)
        report = None
        if proc is not None:
            time.sleep(3 * config.period)  # the simulator reads the final command first
            stop.set()
            if conn.poll(30.0):
                msg = conn.recv()
                report = msg[1] if msg[0] == "report" else {"error": msg[1]}
            else:
                report = {"error": "the simulator sent no report"}
        return SessionResult(result, report)
    finally:
        if stop is not None:
            stop.set()
        if proc is not None:
            if not started and proc.is_alive():
                try:
                    conn.send(("quit",))
                except OSError:
                    pass
            proc.join(5.0)
            if proc.is_alive():
                proc.terminate()
                proc.join(1.0)
        sockets.close()
