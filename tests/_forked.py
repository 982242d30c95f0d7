"""Independent real-time jobs of a test module, run side by side in forked children.

A live session runs in real time (its controller in this process, its simulator in a
child) and uses about a third of one core: run one after the other, the sessions of the
live tests took most of their minute and a half waiting on the clock. :class:`Forked`
starts each job in a child forked from the test process (``width`` at a time), and
:meth:`Forked.get` hands a test its job's result (or raises the job's error with its
traceback). The tests' assertions are those they had when each ran its own session.
"""

from __future__ import annotations

import multiprocessing
import time
import traceback
from collections.abc import Callable
from multiprocessing.connection import wait
from typing import Any


def _child(conn, fn: Callable[..., Any], args: tuple, kwargs: dict) -> None:
    try:
        out = ("ok", fn(*args, **kwargs))
    except BaseException:  # the test that asks for it gets the traceback
        out = ("error", traceback.format_exc())
    conn.send(out)
    conn.close()


class Forked:
    """Jobs ``{name: (fn, args, kwargs)}`` started at once, ``width`` at a time.

    ``fn`` and its arguments are inherited by the fork (no pickling); the result
    comes back pickled through a pipe.
    """

    def __init__(self, jobs: dict[str, tuple[Callable[..., Any], tuple, dict]],
                 width: int = 2, timeout: float = 600.0) -> None:
        self._ctx = multiprocessing.get_context("fork")
        self._pending = list(jobs.items())
        self._running: dict[Any, tuple[str, Any]] = {}
        self._done: dict[str, tuple[str, Any]] = {}
        self._width = width
        self._deadline = time.monotonic() + timeout
        self._fill()

    def _fill(self) -> None:
        while self._pending and len(self._running) < self._width:
            name, (fn, args, kwargs) = self._pending.pop(0)
            recv, send = self._ctx.Pipe(duplex=False)
            p = self._ctx.Process(target=_child, args=(send, fn, args, kwargs), daemon=False)
            p.start()
            send.close()
            self._running[recv] = (name, p)

    def get(self, name: str) -> Any:
        """The result of job ``name`` (waiting for it; the other jobs keep running)."""
        while name not in self._done:
            left = self._deadline - time.monotonic()
            if left <= 0 or not self._running:
                raise RuntimeError(f"job {name!r} did not finish")
            for conn in wait(list(self._running), timeout=left):
                job, p = self._running.pop(conn)
                try:
                    self._done[job] = conn.recv()
                except EOFError:
                    self._done[job] = ("error", f"job {job!r} died (exit {p.exitcode})")
                p.join()
            self._fill()
        status, value = self._done[name]
        if status != "ok":
            raise RuntimeError(f"job {name!r} failed in its child:\n{value}")
        return value

    def get_all(self) -> dict[str, Any]:
        """Every job's result, ``{name: result}`` (waiting for all of them)."""
        names = [n for n, _ in self._pending] + [n for n, _ in self._running.values()]
        names += list(self._done)
        return {n: self.get(n) for n in names}
