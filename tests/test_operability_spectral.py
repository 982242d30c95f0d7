"""Spectral screening against the time domain, and the study's verdicts."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_toeplitz

from heavecomp.operability.criteria import Criteria
from heavecomp.operability.scatter import ScatterDiagram
from heavecomp.operability.spectral import _levinson, screen, spectral_loop
from heavecomp.operability.study import Study, judge, select_for_time, spectral_rows
from heavecomp.scenarios import AHC_BENCH, bench_scenario
from heavecomp.simulation import simulate

S4 = AHC_BENCH.cases[3]


def test_batched_levinson_is_scipy_solve_toeplitz() -> None:
    # 1e-10 relative: the same recursion, other rounding; these systems are well posed
    rng = np.random.default_rng(4)
    lags = np.arange(60) * 0.1
    col = np.exp(-0.3 * lags)[None] * np.cos(np.outer(rng.uniform(0.5, 1.5, 4), lags))
    col[:, 0] += 0.05
    b1, b2 = rng.normal(size=(4, 60)), rng.normal(size=(4, 60))
    x1, x2 = _levinson(col, b1, b2)
    for i in range(4):
        ref1, ref2 = solve_toeplitz(col[i], b1[i]), solve_toeplitz(col[i], b2[i])
        assert np.max(np.abs(x1[i] - ref1)) <= 1e-10 * np.max(np.abs(ref1))
        assert np.max(np.abs(x2[i] - ref2)) <= 1e-10 * np.max(np.abs(ref2))


@pytest.mark.parametrize(("mode", "name", "points"), [
    ("displacement", "oracle", 0.5), ("displacement", "pid-smith", 1.5),
    ("displacement", "pid-smith-ar", 1.5), ("displacement", "recommended", 1.0),
    ("speed", "pid-smith", 1.0), ("speed", "recommended", 1.5),
])  # fmt: skip
def test_spectral_matches_the_linear_time_domain(mode: str, name: str, points: float) -> None:
    # the linear plant (no orifice) and no limit acting at S4: the two methods differ by
    # the AR's finite data against the Wiener forecast, the seeds' scatter (two seeds)
    # and the fade-in's transient; the tolerances in points of Pc/Hc are the measured
    # gaps (0.1-0.9 points, session 5) with margin
    sc = bench_scenario(S4, mode, 0, plant_kind="linear")
    fig = screen(spectral_loop(sc.system, name, sc.mode), [sc.sea])
    runs = [simulate(sc.with_(seed=s), name).metrics for s in (0, 1)]
    acc = np.mean([m.accuracy for m in runs])
    assert 100 * abs(fig["accuracy"][0] - acc) < points
    # speed mode's residual position holds a fade-in offset; the oracle's is below a
    # millimetre, where the ZOH's sub-sample timing, not the loop, sets it
    if mode == "displacement" and name != "oracle":
        hs = np.mean([m.residual_significant for m in runs])
        assert fig["residual_hs_m"][0] == pytest.approx(hs, rel=0.2)
        peak = np.mean([m.peak_residual for m in runs])
        assert fig["peak_residual_m"][0] == pytest.approx(peak, rel=0.35)
        stroke = np.mean([m.max_stroke for m in runs])
        assert fig["max_stroke_m"][0] == pytest.approx(stroke, rel=0.2)


def test_the_bound_is_a_bound_in_the_spectral_method_too() -> None:
    sc = bench_scenario(S4, "displacement", 0)
    seas = [sc.sea, sc.sea.__class__(hs=1.0, tp=6.5), sc.sea.__class__(hs=3.0, tp=9.0)]
    oracle = screen(spectral_loop(sc.system, "oracle", sc.mode), seas)["accuracy"]
    for name in ("pid-smith", "pid-smith-ar", "recommended"):
        assert np.all(screen(spectral_loop(sc.system, name, sc.mode), seas)["accuracy"] <= oracle)


def _diagram() -> ScatterDiagram:
    # a calm cell and a storm cell: the storm's tip motion exceeds the 3 m stroke
    prob = np.array([[0.7, 0.0], [0.0, 0.3]])
    return ScatterDiagram(np.array([1.0, 12.0]), np.array([7.0, 13.0]), "tp", prob,
                          name="two cells", source="test")


def test_operability_weights_the_operable_cells_by_probability() -> None:
    study = Study(scatter=_diagram(), controllers=("recommended",), headings_deg=(150.0, 180.0),
                  mode="displacement", seeds=1, duration=700.0, criteria=Criteria())
    rows = spectral_rows(study)
    assert len(rows) == 4 and all(r["method"] == "spectral" for r in rows)
    res = judge(study, rows, [])
    by = {(v.heading_deg, v.hs): v for v in res.cells}
    assert by[(150.0, 1.0)].operable and not by[(150.0, 12.0)].operable
    assert by[(150.0, 12.0)].limiting == "max_end_stop_fraction"
    assert res.per_heading_pct["recommended"] == {150.0: pytest.approx(70.0),
                                                  180.0: pytest.approx(70.0)}
    assert res.summary()["operability_pct"]["overall"] == pytest.approx(70.0)
    # both: the storm cell is far beyond its limit, the calm one far within: neither is
    # near a boundary, so only the sample draws (0 of 4 at sample 0, all 4 at 1)
    assert select_for_time(study, rows) == []
    full = Study(**{**study.__dict__, "method": "both", "sample": 1.0})
    assert len(select_for_time(full, rows)) == 4
