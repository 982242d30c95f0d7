"""AHC-Bench's batch (heavecomp.simulation.batch.run_bench): the same rows, in the same
order and with the same numbers, in one process and on two workers (which run the heavier
seas first)."""

from __future__ import annotations

from heavecomp.scenarios import AHC_BENCH, MODES
from heavecomp.simulation.batch import run_bench


def test_rows_are_the_same_in_one_process_and_on_two_workers() -> None:
    kw = dict(seeds=(1, 0), controllers=("pid", "pid-smith-ar"), cases=AHC_BENCH.cases[2:4])
    one, two = run_bench(**kw, workers=1), run_bench(**kw, workers=2)
    key = [(r.case.case, r.mode, r.seed, r.controller) for r in one]
    # case, mode, seed as given, then the controllers
    assert key == [(c.case, m, s, k) for c in AHC_BENCH.cases[2:4] for m in MODES
                   for s in (1, 0) for k in ("pid", "pid-smith-ar")]
    assert [(r.case.case, r.mode, r.seed, r.controller) for r in two] == key
    for a, b in zip(one, two, strict=True):  # seeded: bitwise the same wherever it ran
        assert a.result.metrics.accuracy.hex() == b.result.metrics.accuracy.hex()
        assert a.result.metrics.information_limit.hex() == b.result.metrics.information_limit.hex()
