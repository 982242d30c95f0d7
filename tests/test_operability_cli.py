"""``heavecomp operability`` end to end on a small diagram: outputs, JSON, resume, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from heavecomp.cli import main

SMALL = "hs,tp,probability\n1.0,7.0,0.4\n2.0,8.0,0.3\n5.0,10.0,0.2\n9.0,12.0,0.1\n"


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict]:
    root = tmp_path_factory.mktemp("op")
    scatter = root / "small.csv"
    scatter.write_text(SMALL)
    out = root / "study"
    argv = ["operability", "--scatter", str(scatter), "--headings", "150,180", "--method",
            "both", "--duration", "240", "--workers", "1", "--out", str(out), "--json"]
    return scatter, out, argv


def test_a_study_writes_its_outputs_and_resumes(study, capsys: pytest.CaptureFixture[str]
                                               ) -> None:
    scatter, out, argv = study
    assert main(argv) == 0
    first = json.loads(capsys.readouterr().out)
    for key in ("operability_pct", "cells", "runs", "reused_runs", "wall_s"):
        assert key in first
    assert first["cells"] == 4 and first["combinations"] == 16
    assert set(first["operability_pct"]) == {"pid-smith-ar", "recommended", "overall"}
    assert first["runs"] > 0 and first["reused_runs"] == 0
    assert first["comparison"]["verified"] > 0
    for name in ("report.html", "summary.json", "cells.csv", "spectral.csv"):
        assert (out / name).is_file()
    assert list((out / "runs").glob("*.parquet"))
    # the 9 m cell's tip motion exceeds the stroke: never operable; the 1 m one always
    import csv

    cells = list(csv.DictReader((out / "cells.csv").open()))
    assert len(cells) == 16
    assert all(c["operable"] == "False" for c in cells if float(c["hs"]) == 9.0)
    assert all(c["operable"] == "True" for c in cells if float(c["hs"]) == 1.0)
    # resumed: every run is found on disk, the same verdicts
    assert main([*argv, "--resume"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["reused_runs"] == again["runs"] == first["runs"]
    assert again["operability_pct"] == first["operability_pct"]
    # not resumed: one line, nothing overwritten
    assert main(argv) == 2
    assert "pass --resume" in capsys.readouterr().err


@pytest.mark.parametrize(("extra", "message"), [
    (["--headings", "north"], "--headings: 'north' is not a number of degrees"),
    (["--controllers", "pidd"], "--controllers"),
    (["--duration", "10"], "--duration must be >= 180 s"),
    (["--scatter", "/no/such.csv"], "no/such.csv"),
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "not both"),
    (["--criteria", "/no/such.toml"], "such.toml"),
])  # fmt: skip
def test_bad_operability_input_gets_one_line(tmp_path: Path, extra: list[str], message: str,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["operability", "--out", str(tmp_path / "o"), *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_resume_refuses_another_study_and_rows_carry_the_study_id(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Issue 17.5: --resume with another rig is refused in one line naming both studies;
    every row (Parquet, spectral.csv, cells.csv) carries the study id of the manifest."""
    import csv

    import pyarrow.parquet as pq

    from heavecomp.rig import Rig

    pytest.importorskip("distributed")
    scatter = tmp_path / "one.csv"
    scatter.write_text("hs,tp,probability\n2.0,8.0,1.0\n")
    rig_a, rig_b = tmp_path / "rigA.toml", tmp_path / "rigB.toml"
    rig_a.write_text("[winch]\nload_mass = 150000.0\n")
    rig_b.write_text("[winch]\nload_mass = 120000.0\n")
    out = tmp_path / "study"
    argv = ["operability", "--scatter", str(scatter), "--headings", "180", "--controllers",
            "pid-smith", "--method", "time", "--duration", "180", "--workers", "1",
            "--out", str(out), "--json"]
    assert main([*argv, "--rig", str(rig_a)]) == 0
    first = json.loads(capsys.readouterr().out)
    sid = first["study_id"]
    assert len(sid) == 8 and first["runs"] == 1
    manifest = json.loads((out / "runs" / "_manifest.json").read_text())
    assert manifest["study"]["id"] == sid
    assert manifest["study"]["labels"]["rig"] == f"rig {rig_a}"
    table = pq.read_table(out / "runs")
    assert set(table.column("study_id").to_pylist()) == {sid}
    for name in ("spectral.csv", "cells.csv"):
        rows = list(csv.DictReader((out / name).open()))
        assert rows and {r["study_id"] for r in rows} == {sid}, name
    before = sorted(p.name for p in (out / "runs").iterdir())
    # another rig: refused before any work, one line naming both studies, nothing written
    assert main([*argv, "--rig", str(rig_b), "--resume"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert f"holds study {sid} (rig {rig_a}), not this one" in err[0]
    assert f"(rig {rig_b}): pass another --out or remove" in err[0]
    assert sorted(p.name for p in (out / "runs").iterdir()) == before
    # the same file edited: its name is the same, its values are not
    rig_a.write_text("[winch]\nload_mass = 100000.0\n")
    assert main([*argv, "--rig", str(rig_a), "--resume"]) == 2
    assert f"(rig {rig_a} as it is now)" in capsys.readouterr().err
    # the same values in another file (comments, the defaults written out): the same study
    rig_c = tmp_path / "rigC.toml"
    rig_c.write_text(Rig.default().to_toml().replace("load_mass = 200000.0",
                                                     "load_mass = 150000.0  # 150 t"))
    assert main([*argv, "--rig", str(rig_c), "--resume"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["study_id"] == sid and again["reused_runs"] == again["runs"] == 1
    # another option (the seeds): refused too, naming it
    assert main([*argv, "--rig", str(rig_c), "--resume", "--seeds", "2"]) == 2
    assert "(2 seed(s))" in capsys.readouterr().err
