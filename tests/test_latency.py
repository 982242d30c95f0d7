"""The MRU's latency: its samples measure the motion late, and the predictors reach further.

Twin checks: the tests here that compare the compiled engine with the readable loop
(``run_reference``, ``REFERENCE``) or the compiled controller with the readable one run
the same kernels on both sides (:mod:`heavecomp.simulation.reference`), so they check
the loop and the state keeping, not the maths; the references that share no code are
in ``tests/test_independent_references.py``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from heavecomp._validation import HeavecompInputError
from heavecomp.cli import main
from heavecomp.io import HeaveRecord
from heavecomp.rig import load_rig
from heavecomp.scenarios import AHC_BENCH, bench_scenario
from heavecomp.simulation import simulate
from heavecomp.simulation.measured import record_motion
from heavecomp.simulation.reference import run_reference
from heavecomp.simulation.setup import prepare
from heavecomp.simulation.signals import synthesize_tip_motion

S4 = AHC_BENCH.cases[3]


def test_synthetic_mru_samples_lag_the_motion() -> None:
    sc = bench_scenario(S4, "displacement", 1)
    lag = 0.25  # 25 samples
    m = synthesize_tip_motion(sc.sea, 1, 0.01, 4000, 0.0, 0.5, None, latency=lag)
    # the same components a quarter second earlier: equal to the phases' rounding
    np.testing.assert_allclose(m.z_meas[25:], m.z[:-25], rtol=0, atol=1e-12)
    assert m.latency == lag
    same = synthesize_tip_motion(sc.sea, 1, 0.01, 4000, 0.0, 0.5, None)
    np.testing.assert_array_equal(same.z, m.z)  # the truth does not move


def test_record_mru_samples_lag_the_motion() -> None:
    t = np.arange(0.0, 300.0, 0.5)
    record = HeaveRecord(t=t, z=np.sin(0.7 * t), dt=0.5, source="test", notes=())
    mm = record_motion(record, 0.01, 0.0, 0.5, 0, latency=0.3)
    z, zm = mm.motion.z, mm.motion.z_meas
    np.testing.assert_allclose(zm[30:], z[:-30], rtol=0, atol=1e-12)
    assert np.all(zm[:30] == z[0])  # before the record: its first value


@pytest.mark.parametrize("mode", ["displacement", "speed"])
def test_bound_ordering_holds_with_latency(mode: str) -> None:
    # oracle >= information limit >= every realisable controller, with a 0.3 s MRU lag
    sc = bench_scenario(S4, mode, 0, mru_latency=0.3)
    oracle = simulate(sc, "oracle").metrics
    limit = oracle.information_limit
    assert oracle.accuracy >= limit
    for name in ("pid-smith", "pid-smith-ar", "recommended"):
        assert simulate(sc, name).metrics.accuracy <= limit
    # the lag costs the realisable controllers, not the oracle (true future; in speed
    # mode only its slow position hold reads the MRU, which costs it 0.02 %)
    base = bench_scenario(S4, mode, 0)
    tol = 1e-12 if mode == "displacement" else 1e-3
    assert simulate(base, "oracle").metrics.accuracy == pytest.approx(oracle.accuracy,
                                                                       abs=tol)
    assert simulate(base, "recommended").metrics.information_limit > limit


@pytest.mark.parametrize(("mode", "name"), [("displacement", "recommended"),
                                             ("speed", "kalman")])
def test_readable_equals_the_engine_with_latency(mode: str, name: str) -> None:
    sc = bench_scenario(S4, mode, 2, t_on=30.0, t_metric=40.0, t_end=60.0, mru_latency=0.15)
    setup = prepare(sc, name)
    assert setup.new_controller().forecast_horizon == pytest.approx(sc.system.delay + 0.15)
    fast = simulate(sc, name, keep_traces=True).traces
    slow = run_reference(setup, setup.new_controller()).u
    np.testing.assert_allclose(slow, fast.u, rtol=0, atol=1e-9)


def test_rig_and_command_line_latency(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                      ) -> None:
    rig = tmp_path / "r.toml"
    rig.write_text("[mru]\nlatency = 0.2\n")
    assert load_rig(rig).system().mru.latency == 0.2
    rig.write_text("[mru]\nlatency = -0.1\n")
    with pytest.raises(HeavecompInputError, match=r"mru.latency: must be in \[0, 2\] s"):
        load_rig(rig)
    assert main(["simulate", "--mode", "displacement", "--hs", "2", "--mru-latency", "3"]) == 2
    assert "--mru-latency must be in [0, 2] s, got 3 s" in capsys.readouterr().err
