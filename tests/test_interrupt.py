"""Ctrl-C and SIGTERM end ``heavecomp reproduce`` at once: one line, 130/143, no traceback,
no worker left behind and the previous results untouched (issue 11, section 4)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from heavecomp._staging import staged_run

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="reads process groups from /proc")


def _group(pgid: int) -> list[int]:
    """Live (not zombie) processes of process group ``pgid``, from /proc."""
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rfind(")") + 2:].split()  # state, ppid, pgrp, ...
        if int(fields[2]) == pgid and fields[0] not in "ZX":
            pids.append(int(d.name))
    return pids


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _previous_results(out: Path) -> dict[str, bytes]:
    """A complete earlier reproduce run in ``out`` (fake files, a real manifest)."""
    with staged_run(out, "reproduce", {"seeds": [0, 1]}) as stage:
        for name in ("table1.csv", "table2.csv", "summary.json", "fig4_prediction.png"):
            (stage / name).write_text(f"earlier run: {name}\n", encoding="utf-8")
    (out / "my-notes.txt").write_text("kept\n", encoding="utf-8")
    return _snapshot(out)


def _start_reproduce(tmp_path: Path) -> tuple[subprocess.Popen[bytes], Path, Path]:
    """``reproduce --seeds 1`` in its own session, returned once its pool workers exist."""
    out_f, err_f = tmp_path / "stdout.txt", tmp_path / "stderr.txt"
    with out_f.open("wb") as so, err_f.open("wb") as se:
        proc = subprocess.Popen(
            [sys.executable, "-m", "heavecomp", "reproduce", "--seeds", "1",
             "--out", str(tmp_path / "results")],
            stdout=so, stderr=se, start_new_session=True,
            env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})
    t0 = time.monotonic()
    while len(_group(proc.pid)) < 2:  # the main process and at least one worker
        if proc.poll() is not None or time.monotonic() - t0 > 120:  # numba may compile first
            proc.kill()
            pytest.fail(f"no pool workers started: {err_f.read_text()}")
        time.sleep(0.05)
    time.sleep(0.5)  # the workers are running their first runs
    return proc, out_f, err_f


def _wait_gone(pgid: int, timeout: float = 0.5) -> list[int]:
    t0 = time.monotonic()
    while (left := _group(pgid)) and time.monotonic() - t0 < timeout:
        time.sleep(0.02)
    return left


@pytest.mark.parametrize(
    ("sig", "to_group", "status"),
    [(signal.SIGINT, True, 130), (signal.SIGTERM, False, 143)],
    ids=["SIGINT-to-group", "SIGTERM-to-main"],
)
def test_reproduce_ends_at_once(tmp_path: Path, sig: int, to_group: bool, status: int) -> None:
    out = tmp_path / "results"
    before = _previous_results(out)
    proc, out_f, err_f = _start_reproduce(tmp_path)
    try:
        t_sig = time.monotonic()
        if to_group:
            os.killpg(proc.pid, sig)  # Ctrl-C in a terminal: the whole process group
        else:
            os.kill(proc.pid, sig)  # a service manager's stop: the main process alone
        try:
            rc = proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            pytest.fail("reproduce did not exit within 5 s of the signal")
        took = time.monotonic() - t_sig
        left = _wait_gone(proc.pid)
    finally:
        if _group(proc.pid):
            os.killpg(proc.pid, signal.SIGKILL)
    stderr, stdout = err_f.read_text(), out_f.read_text()
    assert took < 2.0, f"exited {took:.2f} s after the signal"
    assert rc == status, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("heavecomp: interrupted") and "unchanged" in lines[0]
    assert "Traceback" not in stderr + stdout
    assert left == [], f"processes of the group still alive: {left}"
    assert _snapshot(out) == before  # no partial file, the earlier run intact


def test_workers_die_with_a_killed_parent(tmp_path: Path) -> None:
    proc, _, _ = _start_reproduce(tmp_path)
    try:
        os.kill(proc.pid, signal.SIGKILL)  # no handler runs: prctl(PR_SET_PDEATHSIG)
        proc.wait(timeout=5.0)
        left = _wait_gone(proc.pid, timeout=2.0)
    finally:
        if _group(proc.pid):
            os.killpg(proc.pid, signal.SIGKILL)
    assert left == []
