"""Every limit resolved and counted; step convergence; position held in speed mode."""

from __future__ import annotations

import numpy as np
import pytest

from heavecomp.scenarios import AHC_BENCH, Scenario, bench_scenario
from heavecomp.sea import SeaState
from heavecomp.simulation import simulate

S4 = AHC_BENCH.cases[3]
AHC_BENCH_WINCH_RELIEF = bench_scenario(S4, "speed", 0).system.winch.relief_pressure  # [Pa]
AHC_BENCH_STROKE = bench_scenario(S4, "speed", 0).system.winch.spec.stroke  # [m]


@pytest.mark.parametrize(("hs", "tp", "mode", "name"), [
    (2.0, 8.0, "displacement", "pid-smith"), (6.0, 10.0, "speed", "pid-smith-ar"),
    (6.0, 10.0, "displacement", "oracle"),
])  # fmt: skip
def test_halving_the_plant_step_moves_accuracy_by_less_than_005_points(hs, tp, mode, name
                                                                       ) -> None:
    # runs where limits act (pid-smith lags and slams the drive into its relief valves
    # at S4; at Hs 6 m the speed limit acts a fifth of the time, and the relief valves in
    # displacement mode): resolved at the sub-step, 1 ms and 0.5 ms agree to < 0.05 points
    sea = SeaState(hs=hs, tp=tp, heading=AHC_BENCH.heading)
    runs = [simulate(Scenario(sea=sea, mode=mode, seed=0).with_(plant_step=h), name).metrics
            for h in (1e-3, 5e-4)]
    assert runs[0].limit_fraction > 0.05 or runs[0].relief_fraction > 0.001
    assert abs(runs[0].accuracy - runs[1].accuracy) * 100 < 0.05
    assert abs(runs[0].rms_efficiency - runs[1].rms_efficiency) * 100 < 0.05


def test_limit_fractions_are_separate_and_any_covers_them() -> None:
    m = simulate(bench_scenario(S4, "displacement", 0), "pid-smith").metrics
    parts = [m.relief_fraction, m.end_stop_fraction, m.spool_saturation_fraction,
             m.speed_limit_fraction, m.stroke_guard_fraction]
    assert m.relief_fraction > 0.01  # this lagging loop slams the drive into its reliefs
    assert max(parts) <= m.limit_fraction <= sum(parts) + 1e-12
    # the relief valves pass a motor's full flow at 10 % over their setting
    assert AHC_BENCH_WINCH_RELIEF < m.max_pressure <= 1.1 * AHC_BENCH_WINCH_RELIEF



@pytest.mark.parametrize("name", ["pid", "pid-smith-ar", "recommended", "oracle"])
def test_hook_speed_stays_within_one_percent_of_the_rating_at_hs_6m(name: str) -> None:
    # Hs 6 m, Tp 10 s: the drive is at its speed limit a quarter of the time; the
    # controller's limiter (98 % of v_max less the measured excess over the model) keeps
    # the hook within 1 % of 62.5 m/min, over every plant sub-step
    sea = SeaState(hs=6.0, tp=10.0, heading=AHC_BENCH.heading)
    for mode in ("speed", "displacement"):
        m = simulate(Scenario(sea=sea, mode=mode, seed=0), name).metrics
        assert m.speed_limit_fraction > 0.05  # the limit really acts
        assert m.max_speed * 60.0 <= 63.1, (mode, m.max_speed * 60.0)


def test_the_stroke_guard_alone_keeps_the_hook_within_the_stroke() -> None:
    # end stop disabled: in a 9 m sea the stroke guard (the Smith model's predicted
    # displacement, slowed to zero over the last 0.3 m) is all that keeps the hook
    # within +-3 m; the dead time and the load make it overrun by a little only
    sea = SeaState(hs=9.0, tp=12.0, heading=AHC_BENCH.heading)
    for mode in ("speed", "displacement"):
        m = simulate(Scenario(sea=sea, mode=mode, seed=0).with_(end_stop=False),
                     "pid-smith-ar").metrics
        assert m.stroke_guard_fraction > 0.01
        assert m.end_stop_fraction == 0.0
        assert m.max_stroke < AHC_BENCH_STROKE + 0.05, (mode, m.max_stroke)



@pytest.mark.parametrize("name", ["pid", "pid-smith", "pid-smith-ar", "recommended", "oracle"])
def test_speed_mode_holds_the_load_where_the_operator_put_it(name: str) -> None:
    # speed mode compensates speed; the slow position hold pays a drift back over 30 s.
    # Over 20 min at S4 the load's 60 s running mean stays within 0.1 m and the stroke
    # used stays well inside the 3 m (without it, the README's 24 h run reached the end stop)
    sc = bench_scenario(S4, "speed", 1, t_end=1300.0)
    m = simulate(sc, name).metrics
    assert m.residual_drift < 0.1, m.residual_drift
    assert m.max_stroke < 2.0, m.max_stroke


def test_linear_plant_option_reproduces_the_papers_model() -> None:
    # plant="linear": eq. (1)-(4) as the controllers' model sees it, so a perfect-model
    # Smith loop in a calm sea is limit-free; the orifice plant differs from it
    sc = bench_scenario(AHC_BENCH.cases[1], "displacement", 0)
    lin = simulate(sc.with_(plant_kind="linear"), "pid-smith-ar").metrics
    ori = simulate(sc, "pid-smith-ar").metrics
    assert lin.accuracy != ori.accuracy
    assert 0.5 < lin.accuracy < 1.0 and 0.5 < ori.accuracy < 1.0
    assert np.isfinite(lin.information_limit)
    assert lin.information_limit == pytest.approx(ori.information_limit, rel=1e-12)


def test_bounds_are_bounds_oracle_information_limit_every_causal_controller() -> None:
    # S2 and S4, both modes, seeds 0-2: the oracle (true future, noise-free) >= the
    # information limit (the optimal causal forecast from the noisy MRU, tracked
    # perfectly) >= every causal controller, in the mean over the seeds.
    # Monte-Carlo tolerance 0.1 points: the information limit is a bound in expectation
    # (for Gaussian motion the conditional mean also minimises E|error|); on one
    # record a controller's score can exceed it by chance. Controllers and the limit
    # see the same sea and noise, so their difference varies little from seed to seed
    # (0.1-0.3 points here); the closest controller, `wiener`, is 0.18-0.34 points
    # below the limit in the 3-seed mean.
    from heavecomp.experiments import COMPARE_CONTROLLERS, run_bench

    causal = [c for c in COMPARE_CONTROLLERS if c != "oracle"]
    rows = run_bench(seeds=(0, 1, 2), controllers=COMPARE_CONTROLLERS,
                     cases=(AHC_BENCH.cases[1], S4), workers=1)
    for case in ("S2", "S4"):
        for mode in ("speed", "displacement"):
            sel = [r for r in rows if r.case.case == case and r.mode == mode]

            def mean(name: str, sel=sel) -> float:
                return 100 * float(np.mean([r.result.metrics.accuracy for r in sel
                                            if r.controller == name]))

            info = 100 * float(np.mean([r.result.metrics.information_limit for r in sel
                                        if r.controller == "oracle"]))
            assert mean("oracle") >= info, (case, mode)
            for name in causal:
                assert mean(name) <= info + 0.1, (case, mode, name, mean(name), info)


@pytest.mark.parametrize("mode", ["displacement", "speed"])
def test_the_information_limit_bounds_every_causal_controller_with_an_inertial_mru(mode
                                                                                   ) -> None:
    # S4 seed 0, the 5cm-5pct inertial MRU: the limit is the optimal forecast from its
    # heave output through its filter with its closed-form error spectrum
    # (WienerPredictor.from_measurement); it stays above every causal controller
    # (Monte-Carlo tolerance 0.1 points as above), `wiener` (the same forecast, tracked
    # by the real winch) included. The oracle is above every causal controller too, but
    # not above the limit: this MRU's error lies far below the wave band (periods of
    # ~1000 s), so the limit loses only 0.1-0.3 points to it, less than the oracle loses
    # to the plant (0.4-0.7 points); the two measure different losses and need no order.
    from heavecomp.experiments import COMPARE_CONTROLLERS

    sc = bench_scenario(S4, mode, 0, mru_model="inertial")
    runs = {name: simulate(sc, name).metrics for name in COMPARE_CONTROLLERS}
    info = 100 * runs["oracle"].information_limit
    assert 99.0 < info < 100.0
    for name, m in runs.items():
        if name != "oracle":
            assert 100 * m.accuracy <= info + 0.1, (mode, name, 100 * m.accuracy, info)
            assert m.accuracy <= runs["oracle"].accuracy, (mode, name)
            assert m.information_limit == runs["oracle"].information_limit
