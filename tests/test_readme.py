"""The README's result tables are generated from ``results/``: they must agree."""

from __future__ import annotations

from pathlib import Path

import pytest

from heavecomp import readme
from heavecomp.reporting import read_csv

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"


def test_readme_tables_equal_the_results() -> None:
    # every generated block (drive arithmetic from the code, Tables 1-2, compare, sweep,
    # robustness, bench from results/) is exactly what `heavecomp readme` would write
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert readme.update(text, readme.blocks(RESULTS)) == text


def test_results_keep_the_hook_within_one_percent_of_its_rated_speed() -> None:
    # every run of reproduce and compare: at most 63.1 m/min (62.5 + 1 %)
    for path in (RESULTS / "table1.csv", RESULTS / "table2.csv",
                 RESULTS / "compare" / "compare.csv"):
        rows = read_csv(path)
        assert rows
        for r in rows:
            assert float(r["max_speed_m_per_min"]) <= 63.1, (path.name, r["controller"])


def test_update_refuses_a_block_without_generator_and_a_missing_block() -> None:
    from heavecomp._validation import HeavecompInputError

    with pytest.raises(HeavecompInputError, match="no generator"):
        readme.update("<!-- BEGIN generated:nope -->\nx\n<!-- END generated:nope -->", {})
    with pytest.raises(HeavecompInputError, match="lacks"):
        readme.update("nothing here", {"table1": "x"})
    out = readme.update("a\n<!-- BEGIN generated:t -->\nold\n<!-- END generated:t -->\nb",
                        {"t": "new"})
    assert out == "a\n<!-- BEGIN generated:t -->\nnew\n<!-- END generated:t -->\nb"


def test_the_readme_python_example_runs() -> None:
    # the worked API example of "Your own rig and your own motion", as written
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    start = text.index("```python", text.index("The same in Python:")) + len("```python\n")
    code = text[start:text.index("```", start)]
    record = ROOT.parent / "shared" / "data" / "real" / "spotter30857c_FLT.csv"
    if not record.is_file():
        pytest.skip(f"the example reads {record}, which this checkout has not got")
    import os

    here = os.getcwd()
    os.chdir(ROOT)
    try:
        scope: dict[str, object] = {}
        exec(compile(code, "README.md", "exec"), scope)  # noqa: S102 - our own README
    finally:
        os.chdir(here)
    res = scope["res"]  # the measured record's run, the last in the example
    assert res.controller == "pid-smith-ar" and res.scenario.t_end == scope["mm"].duration
    assert -1.0 < res.metrics.accuracy <= 1.0


def test_printed_tables_lead_with_metres_the_readme_tables_do_not(capsys) -> None:
    # issue 19.8: reproduce/compare print the load's residual [m] in each cell and the
    # tip's significant height; the README's and the CSVs' tables keep their columns
    from heavecomp import reporting

    row = {"mode": "speed", "hs_m": 2.0, "tp_s": 8.0, "controller": "pid-smith-ar",
           "paper_pct": 91.61, "information_limit_pct": 96.9, "mean_pct": 89.03,
           "worst_pct": 89.03, "limit_fraction": 0.0, "residual_significant_m": 0.119,
           "tip_significant_m": 1.145}
    header, rows = reporting.table_rows([row], "speed", ["pid-smith-ar"])
    assert header == ["h1/3 [m]", "Tp [s]", "paper [%]", "information limit [%]",
                      "pid-smith-ar"] and rows[0][-1] == "89.03 / 89.03 (0.0)"
    reporting.print_table([row], "speed", "Table 1", ["pid-smith-ar"])
    out = capsys.readouterr().out
    assert "0.119 m" in out and "1.145" in out and "Hc (speed accuracy)" in out
