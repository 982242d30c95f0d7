"""One run's files replace the previous run's as a whole, or not at all.

A command that writes several files into ``--out`` (``reproduce``, ``compare``,
``simulate``, ``predict``, ``bench``) writes them into a staging folder inside it,
``OUT/.heavecomp-staging-COMMAND-PID/``, through :func:`staged_run`. Only when the
command has finished does :func:`publish` move them into ``OUT``, with SIGINT and SIGTERM
held off for those few renames:

1. the manifest ``OUT/.heavecomp-run-COMMAND.json`` is written with ``"complete":
   false``: the files of the new run, the command, its options and the version;
2. the files the previous run of the same command listed in its manifest, and that the
   new run does not write, are removed (a 1-seed run leaves no figure of a 5-seed one);
3. each new file is renamed into ``OUT`` (:func:`os.replace`, atomic per file);
4. the manifest is rewritten with ``"complete": true``.

An interrupted or failed run removes its staging folder and leaves ``OUT`` as it was.
Files of other commands, and the user's own files, are never touched: only a file that
the same command's manifest names is removed. A staging folder left by a killed run
(its process gone) is removed by the next run.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from heavecomp._validation import HeavecompInputError

__all__ = ["staged_run", "publish", "manifest_path", "read_manifest", "STAGING_PREFIX"]

STAGING_PREFIX = ".heavecomp-staging-"
_MANIFEST = ".heavecomp-run-{command}.json"


def manifest_path(out: Path, command: str) -> Path:
    """Where ``command``'s manifest lives in folder ``out``."""
    return Path(out) / _MANIFEST.format(command=command)


def read_manifest(out: Path, command: str) -> dict[str, Any] | None:
    """The manifest of ``command``'s last run in ``out`` (None: none, or unreadable)."""
    try:
        doc = json.loads(manifest_path(out, command).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove_abandoned(out: Path) -> None:
    """Staging folders of runs whose process is gone (killed with SIGKILL, power cut)."""
    for d in out.glob(STAGING_PREFIX + "*"):
        pid = d.name.rsplit("-", 1)[-1]
        if d.is_dir() and pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
            shutil.rmtree(d, ignore_errors=True)


@contextlib.contextmanager
def staged_run(out: Path, command: str, meta: dict[str, Any] | None = None) -> Iterator[Path]:
    """A staging folder for ``command``'s files; published into ``out`` on success.

    Parameters
    ----------
    out : Path
        The ``--out`` folder (created if missing).
    command : str
        The command that writes (one manifest per command, so that ``reproduce``,
        ``bench`` and the others may share a folder).
    meta : dict, optional
        What the manifest records besides the files (options, seeds, version).

    Yields
    ------
    Path
        The staging folder: write every file of the run into it (subfolders allowed).

    Notes
    -----
    On any exception (an interruption included) the staging folder is removed and
    ``out`` is unchanged; the exception propagates.
    """
    from heavecomp import _interrupt

    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        _remove_abandoned(out)
        stage = out / f"{STAGING_PREFIX}{command}-{os.getpid()}"
        shutil.rmtree(stage, ignore_errors=True)
        stage.mkdir()
    except OSError as exc:
        raise HeavecompInputError(f"cannot write into {out}: {exc.strerror}") from None
    _interrupt.set_note(f"no results written; the previous results in {out} are unchanged")
    try:
        yield stage
    except BaseException:  # the note stays: it is what an interruption has left
        shutil.rmtree(stage, ignore_errors=True)
        raise
    try:
        with _signals_held():  # a signal now is delivered once the results are complete
            publish(stage, out, command, meta or {})
            _interrupt.set_note(f"the results in {out} are complete")
    finally:
        shutil.rmtree(stage, ignore_errors=True)


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM held off (delivered after the block, not lost)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []
    prev = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}

    def hold(signum: int, frame: object) -> None:
        held.append(signum)

    for s in prev:
        signal.signal(s, hold)
    try:
        yield
    finally:
        for s, handler in prev.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)
        for s in dict.fromkeys(held):  # re-deliver to the handler now in place
            h = prev[s]
            if callable(h):
                h(s, None)
            elif h == signal.SIG_DFL:
                os.kill(os.getpid(), s)


def _files(folder: Path) -> list[str]:
    """Every file under ``folder``, as POSIX paths relative to it, sorted."""
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())


def publish(stage: Path, out: Path, command: str, meta: dict[str, Any]) -> list[Path]:
    """Move the files in ``stage`` into ``out``, replacing ``command``'s previous run.

    The steps of the module's description (:func:`staged_run` holds SIGINT and SIGTERM
    off around it). Returns the paths written in ``out``.

    Raises
    ------
    HeavecompInputError
        One line if a file cannot be moved (the manifest then says ``complete: false``).
    """
    from heavecomp import __version__
    from heavecomp._files import write_text_atomic

    stage, out = Path(stage), Path(out)
    new = _files(stage)
    old = read_manifest(out, command) or {}
    old_files = [f for f in old.get("files", []) if isinstance(f, str)]
    doc = {"command": command, "heavecomp_version": __version__, **meta, "files": new,
           "complete": False, "written_at": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    mpath = manifest_path(out, command)
    write_text_atomic(mpath, json.dumps(doc, indent=2) + "\n")
    for f in sorted(set(old_files) - set(new)):
        if ".." in Path(f).parts or Path(f).is_absolute():
            continue  # a manifest only ever names files inside out
        with contextlib.suppress(OSError):
            (out / f).unlink()
    try:
        for f in new:
            target = out / f
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(stage / f, target)
    except OSError as exc:
        raise HeavecompInputError(f"cannot move the results into {out}: {exc.strerror}"
                                  f" ({mpath.name} says complete: false)") from None
    doc["complete"] = True
    write_text_atomic(mpath, json.dumps(doc, indent=2) + "\n")
    return [out / f for f in new]
