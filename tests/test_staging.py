"""A run's files replace the previous run's as a whole, or not at all (heavecomp._staging)."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import pytest

from heavecomp import _interrupt
from heavecomp._staging import STAGING_PREFIX, manifest_path, read_manifest, staged_run


def _fake_run(stage: Path, names: list[str], tag: str) -> None:
    """A stand-in for a command's writers: one small file per name."""
    for name in names:
        (stage / name).parent.mkdir(parents=True, exist_ok=True)
        (stage / name).write_text(tag, encoding="utf-8")


def _snapshot(folder: Path) -> dict[str, str]:
    return {p.relative_to(folder).as_posix(): p.read_text(encoding="utf-8")
            for p in sorted(folder.rglob("*")) if p.is_file()}


FIVE = ["table1.csv", "table2.csv", "summary.json", *(f"fig{i}.png" for i in range(10))]
ONE = ["table1.csv", "table2.csv", "summary.json", "fig0.png"]


def test_a_new_run_replaces_the_old_one_as_a_whole(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("mine", encoding="utf-8")  # the user's own file
    (tmp_path / "compare").mkdir()
    (tmp_path / "compare" / "compare.csv").write_text("other command", encoding="utf-8")
    with staged_run(tmp_path, "reproduce", {"seeds": [0, 1, 2, 3, 4]}) as stage:
        _fake_run(stage, FIVE, "five")
    assert read_manifest(tmp_path, "reproduce")["complete"] is True
    with staged_run(tmp_path, "reproduce", {"seeds": [0]}) as stage:
        assert (tmp_path / "table1.csv").read_text(encoding="utf-8") == "five"  # not yet
        _fake_run(stage, ONE, "one")
    snap = _snapshot(tmp_path)
    assert {k: v for k, v in snap.items() if not k.startswith(".heavecomp")} == {
        **dict.fromkeys(ONE, "one"), "notes.txt": "mine", "compare/compare.csv": "other command"}
    doc = read_manifest(tmp_path, "reproduce")
    assert doc["complete"] is True and doc["seeds"] == [0] and doc["files"] == sorted(ONE)
    assert doc["command"] == "reproduce" and "heavecomp_version" in doc
    assert not list(tmp_path.glob(STAGING_PREFIX + "*"))


@pytest.mark.parametrize("exc", [KeyboardInterrupt, _interrupt.Terminated, RuntimeError])
def test_an_interrupted_run_changes_nothing(tmp_path: Path, exc: type[BaseException]) -> None:
    with staged_run(tmp_path, "reproduce", {"seeds": [0, 1]}) as stage:
        _fake_run(stage, FIVE, "old")
    before = _snapshot(tmp_path)
    with pytest.raises(exc), staged_run(tmp_path, "reproduce", {"seeds": [0]}) as stage:
        _fake_run(stage, ONE, "new")
        assert "unchanged" in _interrupt.note()
        raise exc()
    assert _snapshot(tmp_path) == before
    assert not list(tmp_path.glob(STAGING_PREFIX + "*"))


def test_commands_keep_their_own_files(tmp_path: Path) -> None:
    with staged_run(tmp_path, "simulate") as stage:
        _fake_run(stage, ["timeseries.parquet", "run.json"], "s")
    with staged_run(tmp_path, "predict") as stage:
        _fake_run(stage, ["predict.json"], "p")
    with staged_run(tmp_path, "simulate") as stage:  # --format csv this time
        _fake_run(stage, ["timeseries.csv", "run.json"], "s2")
    names = {k for k in _snapshot(tmp_path) if not k.startswith(".heavecomp")}
    assert names == {"timeseries.csv", "run.json", "predict.json"}


def test_an_abandoned_staging_folder_is_removed(tmp_path: Path) -> None:
    dead = tmp_path / f"{STAGING_PREFIX}reproduce-{2**22 + 12345}"  # above pid_max's default
    dead.mkdir()
    (dead / "table1.csv").write_text("half", encoding="utf-8")
    with staged_run(tmp_path, "reproduce") as stage:
        _fake_run(stage, ["table1.csv"], "x")
    assert not dead.exists()


def test_a_signal_while_publishing_waits_for_the_complete_results(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real = os.replace

    def replace_then_interrupt(a: str | Path, b: str | Path) -> None:
        real(a, b)
        if Path(b).name == "table1.csv":  # mid-publish: the rest must still be moved
            os.kill(os.getpid(), signal.SIGINT)

    try:
        with pytest.raises(KeyboardInterrupt), staged_run(tmp_path, "reproduce") as stage:
            _fake_run(stage, ONE, "new")
            monkeypatch.setattr(os, "replace", replace_then_interrupt)
        monkeypatch.undo()
        doc = json.loads(manifest_path(tmp_path, "reproduce").read_text(encoding="utf-8"))
        assert doc["complete"] is True and set(doc["files"]) == set(ONE)
        assert all((tmp_path / n).read_text(encoding="utf-8") == "new" for n in ONE)
        assert "complete" in _interrupt.note()
    finally:
        _interrupt.set_note("")
