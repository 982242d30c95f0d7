"""``heavecomp live --simulate`` as processes: the simulator dies with the controller.

Issue 17: a controller killed with SIGKILL left its simulator running, holding the
command port, so that the next run failed. These tests run the real command line
(``sys.executable -m heavecomp live``) and look at the processes through Linux's
``/proc``; elsewhere they are skipped. A session start costs 3 s with the numba
cache warm and 20-40 s without it, so only one full session is started, and the
port-in-use checks fail before any controller is built.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable

import pytest

from heavecomp.live.sockets import port_holders

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="looks at processes and sockets through Linux's /proc")

START_TIMEOUT = 240.0  # [s] for a session to start with a cold numba cache on 2 cores
GONE_TIMEOUT = 5.0  # [s] for the simulator to go after its parent was killed


def _free_ports(n: int) -> list[int]:
    """``n`` distinct UDP ports free on 127.0.0.1 just now."""
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(n)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def _stat(pid: int) -> tuple[str, int] | None:
    """(state, ppid) of process ``pid`` from ``/proc/<pid>/stat``; None if it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rpartition(")")[2].split()  # after "pid (comm)"
    except OSError:
        return None
    return fields[0], int(fields[1])


def _simulators(ppid: int) -> list[int]:
    """The multiprocessing (spawn) children of ``ppid``: the simulator, not the resource tracker."""
    found = []
    for d in os.listdir("/proc"):
        if d.isdigit() and (_stat(int(d)) or ("", 0))[1] == ppid:
            try:
                with open(f"/proc/{d}/cmdline", "rb") as f:
                    if b"multiprocessing.spawn" in f.read():
                        found.append(int(d))
            except OSError:
                continue
    return found


def _gone(pid: int) -> bool:
    """Whether ``pid`` has exited (a zombie that no one reaped yet holds no socket)."""
    st = _stat(pid)
    return st is None or st[0] in ("Z", "X")


def _eventually(ready: Callable[[], bool]) -> bool:
    """Whether ``ready()`` holds within :data:`GONE_TIMEOUT`."""
    deadline = time.monotonic() + GONE_TIMEOUT
    while not ready():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)
    return True


def _bindable(ports: list[int]) -> list[int]:
    """Those of ``ports`` that 127.0.0.1 can bind now."""
    ok = []
    for port in ports:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            s.bind(("127.0.0.1", port))
            ok.append(port)
        except OSError:
            pass
        finally:
            s.close()
    return ok


def _live(*args: str) -> list[str]:
    return [sys.executable, "-m", "heavecomp", "live", "--simulate", "--controller", "pid",
            "--train", "0", *args]


def test_simulator_dies_with_a_killed_controller() -> None:
    ports = _free_ports(3)
    p = subprocess.Popen(
        _live("--duration", "60", "--mru-port", str(ports[0]), "--winch-port", str(ports[1]),
              "--command-port", str(ports[2])),
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    sim = None
    try:
        # the banner: the simulator has bound the command port and both loops are starting
        banner = p.stderr.readline()
        assert banner.startswith("heavecomp live:"), banner + p.stderr.read()
        sims = _simulators(p.pid)
        assert len(sims) == 1, sims
        sim = sims[0]
        with open(f"/proc/{sim}/comm") as f:
            assert f.read().strip() == "heavecomp-sim"  # its prctl calls took effect
        assert port_holders(ports[2], "127.0.0.1") == [(sim, "heavecomp-sim")]
        time.sleep(0.5)  # into the 100 Hz loops
        assert not _gone(sim)
        os.kill(p.pid, signal.SIGKILL)
        p.wait(10.0)
        assert _eventually(lambda: _gone(sim)), f"simulator {sim} runs {GONE_TIMEOUT:g} s on"
        # its main thread may be a zombie while its other threads still hold its sockets
        assert _eventually(lambda: _bindable(ports) == ports), [
            port_holders(port, "127.0.0.1") for port in ports]
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(10.0)
        if sim is not None and not _gone(sim):
            os.kill(sim, signal.SIGKILL)
        p.stderr.close()


#: A controller stand-in that starts the simulator with the parent-death signal out of
#: reach (``ctypes.CDLL(None)`` fails in it and, through spawn's re-run of this file as
#: ``__mp_main__``, in the simulator), so that only the parent watch thread can stop it.
NO_PRCTL = textwrap.dedent("""\
    import ctypes
    import multiprocessing
    import sys
    import time

    class _NoMainProgram(ctypes.CDLL):
        def __init__(self, name, *args, **kwargs):
            if name is None:
                raise OSError("prctl hidden for the test")
            super().__init__(name, *args, **kwargs)

    ctypes.CDLL = _NoMainProgram

    if __name__ == "__main__":
        from heavecomp.live.simulator import SimConfig, simulator_process
        from heavecomp.scenarios import AHC_BENCH, bench_scenario

        ctx = multiprocessing.get_context("spawn")
        conn, child = ctx.Pipe()
        stop = ctx.Event()
        port = int(sys.argv[1])
        sim = SimConfig(bench_scenario(AHC_BENCH.cases[3], "displacement", 0))
        p = ctx.Process(target=simulator_process, daemon=True,
                        args=(sim, ("127.0.0.1", 9), ("127.0.0.1", 9), "127.0.0.1", port,
                              child, stop))
        p.start()
        child.close()  # a simulator that dies before it is ready: EOF, not a hang
        print(p.pid, conn.recv() if conn.poll(float(sys.argv[2])) else "no answer",
              flush=True)
        conn.send(("start", time.perf_counter() + 0.1))  # into its loop: no conn.recv()
        time.sleep(120)
""")


def test_parent_watch_alone_stops_the_simulator(tmp_path) -> None:
    port = _free_ports(1)[0]
    script = tmp_path / "controller.py"
    script.write_text(NO_PRCTL)
    p = subprocess.Popen([sys.executable, str(script), str(port), str(START_TIMEOUT)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    sim = None
    try:
        line = p.stdout.readline()
        assert "'ready'" in line, line + p.stderr.read()
        sim = int(line.split()[0])
        with open(f"/proc/{sim}/comm") as f:
            assert f.read().strip() != "heavecomp-sim"  # prctl was not reached
        assert [pid for pid, _ in port_holders(port, "127.0.0.1")] == [sim]
        time.sleep(0.5)  # into the 100 Hz loop
        assert not _gone(sim)
        os.kill(p.pid, signal.SIGKILL)
        p.wait(10.0)
        assert _eventually(lambda: _gone(sim)), f"simulator {sim} runs {GONE_TIMEOUT:g} s on"
        assert _eventually(lambda: _bindable([port]) == [port]), port_holders(port, "127.0.0.1")
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(10.0)
        if sim is not None and not _gone(sim):
            os.kill(sim, signal.SIGKILL)
        p.stdout.close()
        p.stderr.close()


@pytest.mark.parametrize("option", ["--mru-port", "--command-port"])
def test_port_in_use_names_its_holder_in_one_line(option: str) -> None:
    # the MRU port fails in the controller's own bind, the command port in the simulator's
    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    busy.bind(("127.0.0.1", 0))
    try:
        port = busy.getsockname()[1]
        ports = {"--mru-port": "0", "--winch-port": "0", "--command-port": "0",
                 option: str(port)}
        r = subprocess.run(_live("--duration", "1", *(x for kv in ports.items() for x in kv)),
                           capture_output=True, text=True, timeout=START_TIMEOUT)
    finally:
        busy.close()
    lines = r.stderr.splitlines()
    assert r.returncode == 2, r.stderr
    assert len(lines) == 1, r.stderr
    assert f"127.0.0.1:{port} ({option}): Address already in use" in lines[0]
    assert f"held by process {os.getpid()} " in lines[0]  # this test's socket
    assert f"kill {os.getpid()}, or choose another {option}" in lines[0]
