"""Interruptions that hang nothing: SIGINT and SIGTERM end a command at once, quietly.

* :func:`install` (called by :func:`heavecomp._entry.run_guarded`) makes SIGTERM raise
  :class:`Terminated` in the main thread, as SIGINT raises :class:`KeyboardInterrupt`.
  :class:`Terminated` *is* a :class:`KeyboardInterrupt`, so every ``except
  KeyboardInterrupt`` clean-up (a Dask campaign's, ``subprocess.run``'s) runs for both;
  the entry point tells them apart for the exit status (130 or 143).
* Worker processes (:func:`worker_init`, the pools' initializer) ignore SIGINT (a Ctrl-C
  reaches the whole process group; the parent owns it), take SIGTERM's default action
  (die) and, on Linux, are killed when their parent dies, even by SIGKILL
  (``prctl(PR_SET_PDEATHSIG)``).
* :func:`stop_pool` ends a :class:`concurrent.futures.ProcessPoolExecutor` without waiting
  on its work: cancel, terminate, kill what is left, join.
* :func:`set_note` says what an interruption leaves on disk, for the one line the entry
  point prints.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Iterable
from concurrent.futures import Future
from typing import Any

__all__ = ["Terminated", "install", "quiet", "prepare_fork", "worker_init", "stop_pool",
           "set_note", "note", "exit_status", "mark_interrupted", "exit_if_interrupted"]

#: ``prctl`` option: the signal a process gets when its parent dies (linux/prctl.h).
_PR_SET_PDEATHSIG = 1

_state: dict[str, Any] = {"note": "", "at_fork": False}


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread by the handler :func:`install` sets."""


def _raise_terminated(signum: int, frame: object) -> None:
    raise Terminated()


def install() -> None:
    """SIGTERM raises :class:`Terminated`; SIGINT raises :class:`KeyboardInterrupt`.

    Only from the main thread (Python runs signal handlers there alone); a SIGINT that
    the parent shell set to be ignored (``nohup``, ``&`` in a script) stays ignored.
    """
    if threading.current_thread() is not threading.main_thread():
        return
    signal.signal(signal.SIGTERM, _raise_terminated)
    if signal.getsignal(signal.SIGINT) is signal.SIG_DFL:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def quiet() -> None:
    """Ignore further SIGINT and SIGTERM: the clean-up after the first one is not cut
    short, and a second Ctrl-C prints no traceback."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)


def exit_status(exc: KeyboardInterrupt) -> int:
    """128 + the signal's number: 143 for SIGTERM, 130 for SIGINT (Ctrl-C)."""
    return 128 + (signal.SIGTERM if isinstance(exc, Terminated) else signal.SIGINT)


def mark_interrupted(status: int | None) -> None:
    """Record that the command ended on a signal with exit ``status`` (None: it did not)."""
    _state["interrupted"] = None if status is None else int(status)


def exit_if_interrupted() -> None:
    """After an interruption: flush stdout and stderr and end the process at once.

    The clean-up (workers ended, staging removed, the line printed) is done by then;
    what is skipped is the interpreter's teardown, which takes a second or more with
    numba's compiled code, Dask and the references loaded, and would break the 2 s
    promise. Only for the process's own command line (never inside a test or a caller's
    process: :func:`heavecomp.cli.main` calls it only when given no ``argv``).
    """
    status = _state.get("interrupted")
    if status is None:
        return
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, AttributeError):
            pass
    os._exit(status)


def set_note(text: str) -> None:
    """What an interruption from now on leaves on disk ('' for nothing to say)."""
    _state["note"] = text


def note() -> str:
    """The text of :func:`set_note` ('' if none)."""
    return str(_state["note"])


def _child_signals() -> None:
    """In a forked child: SIGINT ignored, SIGTERM's default action (no Python handler
    inherited from the parent that would raise :class:`Terminated` in a worker)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def prepare_fork() -> None:
    """Reset the signals in every child forked from now on, right after the fork (the
    pools' initializer runs later; a signal in between would raise in the child)."""
    if not _state["at_fork"] and hasattr(os, "register_at_fork"):
        os.register_at_fork(after_in_child=_child_signals)
        _state["at_fork"] = True


def worker_init(parent_pid: int) -> None:
    """Initializer of a pool's worker processes.

    SIGINT ignored, SIGTERM default; on Linux the worker is killed (SIGKILL) when its
    parent dies, and exits at once if the parent already died before that was set.

    Parameters
    ----------
    parent_pid : int
        The process id of the process that starts the pool.
    """
    _child_signals()
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # no prctl: the parent's stop_pool still runs
            pass
    if os.getppid() != parent_pid:  # the parent died before the prctl: nobody to serve
        os._exit(1)


def stop_pool(executor: Any, futures: Iterable[Future[Any]] = (), timeout: float = 1.0) -> None:
    """End a :class:`~concurrent.futures.ProcessPoolExecutor` now, its work abandoned.

    Cancels the futures, terminates (SIGTERM) the worker processes, shuts the executor
    down without waiting, then joins the workers, killing (SIGKILL) any still alive after
    ``timeout`` [s]. SIGINT and SIGTERM are ignored while it runs (a second Ctrl-C must not
    cut it short and leave workers running), and their handlers restored after.
    """
    main = threading.current_thread() is threading.main_thread()
    saved = [(s, signal.getsignal(s)) for s in (signal.SIGINT, signal.SIGTERM)] if main else []
    for s, _ in saved:
        signal.signal(s, signal.SIG_IGN)
    try:
        _stop_pool(executor, futures, timeout)
    finally:
        for s, handler in saved:
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)


def _stop_pool(executor: Any, futures: Iterable[Future[Any]], timeout: float) -> None:
    for fut in futures:
        fut.cancel()
    procs = list((getattr(executor, "_processes", None) or {}).values())
    for p in procs:
        try:
            p.terminate()
        except (OSError, ValueError, AttributeError):  # already gone / closed
            pass
    executor.shutdown(wait=False, cancel_futures=True)
    import time

    deadline = time.monotonic() + timeout
    for p in procs:
        try:
            p.join(max(0.0, deadline - time.monotonic()))
            if p.is_alive():
                p.kill()
                p.join(0.5)
        except (OSError, ValueError, AttributeError):
            pass
