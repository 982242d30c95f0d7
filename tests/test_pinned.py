"""Headline numbers, pinned: AHC-Bench S4 (Hs 2 m, Tp 8 s), seed 0, every controller.

A change that moves any of these by more than 0.05 points must change this file on
purpose (and regenerate results/ and the README with `heavecomp reproduce`,
`heavecomp compare --seeds 5` and `heavecomp readme`). The values are what the
code computed when they were pinned (AHC-Bench v2: orifice drive, 1 ms sub-steps; the
robust controllers' displacement values moved in session 4 with the robust detuning's
decay rule, heavecomp.simulation.setup.MIN_ROBUST_DECAY);
0.05 points is far above the run-to-run rounding (runs are deterministic to the
bit on one machine) and far below any change a reader of the tables would notice.
"""

from __future__ import annotations

import pytest

from heavecomp.scenarios import AHC_BENCH, bench_scenario
from heavecomp.simulation import simulate

#: (mode, controller) -> accuracy [%]: Hc in speed mode, Pc in displacement mode
PINNED = {
    ("speed", "pid"): 33.7746,
    ("speed", "pid-smith"): 33.4406,
    ("speed", "pid-smith-ar"): 89.0319,
    ("speed", "pid-smith-ar-ff"): 91.8929,
    ("speed", "ar-ff-robust"): 92.7582,
    ("speed", "kalman"): 88.0676,
    ("speed", "recommended"): 95.5164,
    ("speed", "wiener"): 96.7423,
    ("speed", "oracle"): 99.4045,
    ("displacement", "pid"): 35.1498,
    ("displacement", "pid-smith"): 57.7298,
    ("displacement", "pid-smith-ar"): 96.2438,
    ("displacement", "pid-smith-ar-ff"): 96.3709,
    ("displacement", "ar-ff-robust"): 96.3331,  # 93.4009 before the decay rule
    ("displacement", "kalman"): 95.3249,  # 91.1258 before the decay rule
    ("displacement", "recommended"): 97.0592,  # 95.1179 before the decay rule
    ("displacement", "wiener"): 97.8942,
    ("displacement", "oracle"): 99.6375,
}
#: mode -> the information limit [%] of S4, seed 0
INFORMATION_LIMIT = {"speed": 96.8955, "displacement": 98.1549}


@pytest.mark.parametrize(("mode", "name"), sorted(PINNED))
def test_headline_accuracy_is_pinned(mode: str, name: str) -> None:
    m = simulate(bench_scenario(AHC_BENCH.cases[3], mode, 0), name).metrics
    assert 100 * m.accuracy == pytest.approx(PINNED[(mode, name)], abs=0.05)
    assert 100 * m.information_limit == pytest.approx(INFORMATION_LIMIT[mode], abs=0.05)
