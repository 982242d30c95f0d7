"""Tests of heavecomp.simulation: compiled engine vs readable loop (twin checks), limits, seeds,
the oracle bound, bumpless engagement, scenario validation.

The crane-tip motion is made with the ``tip_vessel`` fixture (conftest.py), passed to
every scenario: the real default vessel if its data files are shipped, else a
heave-only parametric stand-in.

Twin checks: the tests here that compare the compiled engine with the readable loop
(``run_reference``, ``REFERENCE``) or the compiled controller with the readable one run
the same kernels on both sides (:mod:`heavecomp.simulation.reference`), so they check
the loop and the state keeping, not the maths; the references that share no code are
in ``tests/test_independent_references.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import heavecomp.caches as caches
from heavecomp._validation import HeavecompInputError
from heavecomp.hydraulics import HydraulicWinch
from heavecomp.scenarios import AHC_BENCH, CONTROLLER_NAMES, MODES, Scenario, bench_scenario
from heavecomp.simulation import simulate
from heavecomp.simulation.run import REFERENCE
from heavecomp.simulation.setup import prepare
from heavecomp.vessel import CraneVessel

S2 = AHC_BENCH.cases[1]
# 60 s run, compensation from 30 s: the AR gets 300 decimated training samples (>= 80)
SHORT = {"t_on": 30.0, "t_metric": 40.0, "t_end": 60.0}
OP_SPEED = 0.1  # [m/s] operator lowering the hook during compensation
WINCH = HydraulicWinch()


def _short(vessel: CraneVessel, mode: str, seed: int = 0, **changes) -> Scenario:
    return bench_scenario(S2, mode, seed, vessel=vessel, **SHORT, **changes)


@pytest.fixture(scope="module")
def short_runs(tip_vessel):
    """(mode, controller, operator_speed) -> (fast RunResult, reference RunResult)."""
    out = {}
    for mode in MODES:
        for ctrl in CONTROLLER_NAMES:
            for op in (0.0, OP_SPEED):
                sc = _short(tip_vessel, mode, operator_speed=op)
                fast = simulate(sc, ctrl, keep_traces=True)
                ref = simulate(sc, ctrl, engine=REFERENCE, keep_traces=True)
                out[(mode, ctrl, op)] = (fast, ref)
    return out


CASES = [(m, c, op) for m in MODES for c in CONTROLLER_NAMES for op in (0.0, OP_SPEED)]
CASE_IDS = [f"{m}-{c}-op{op}" for m, c, op in CASES]


@pytest.mark.parametrize(("mode", "ctrl", "op"), CASES, ids=CASE_IDS)
def test_twin_engine_equals_readable_loop(short_runs, mode: str, ctrl: str, op: float) -> None:
    fast, ref = short_runs[(mode, ctrl, op)]
    a, b = fast.traces, ref.traces
    assert len(a.y) == len(b.y) == int(round(SHORT["t_end"] / AHC_BENCH.system.dt)) + 1
    # same operations in the same order; the only differences are the association of a
    # few sums (matrix products, expm splits): ~1e-14 observed, 1e-9 is the contract
    np.testing.assert_allclose(a.y, b.y, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.v, b.v, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.p, b.p, rtol=1e-9, atol=1e-3)  # [Pa], of order 3e7
    np.testing.assert_array_equal(a.limited, b.limited)
    assert fast.ar_order == ref.ar_order
    if ctrl == "pid-smith-ar":
        assert fast.ar_order >= 1
    for key, value in fast.metrics.as_dict().items():
        assert value == pytest.approx(ref.metrics.as_dict()[key], rel=1e-9, abs=1e-9)


def test_the_comparison_is_not_vacuous(short_runs) -> None:
    # the runs actually compensate: the hook follows most of the tip motion
    fast, _ = short_runs[("displacement", "oracle", 0.0)]
    assert np.max(np.abs(fast.traces.y)) > 0.1
    assert fast.metrics.accuracy > 0.5


# Runs that hit the speed limit or the stroke guard, so that the limited flags and the
# clipped commands are compared too: S6 (Hs = 3 m), and an operator lowering at 0.9 m/s
# (the top speed is 1.04 m/s).
S6 = AHC_BENCH.cases[5]
LIMIT_CASES = [
    ("displacement", "pid-smith", 0.0),
    ("speed", "pid-smith-ar", 0.9),
    ("displacement", "pid", 0.9),
    ("speed", "oracle", 0.9),
]


@pytest.mark.parametrize(("mode", "ctrl", "op"), LIMIT_CASES,
                         ids=[f"S6-{m}-{c}-op{op}" for m, c, op in LIMIT_CASES])  # fmt: skip
def test_twin_engine_equals_readable_loop_at_the_limits(
    tip_vessel, mode: str, ctrl: str, op: float
) -> None:
    sc = bench_scenario(S6, mode, 0, **SHORT, operator_speed=op, vessel=tip_vessel)
    a = simulate(sc, ctrl, keep_traces=True).traces
    b = simulate(sc, ctrl, engine=REFERENCE, keep_traces=True).traces
    assert a.limited.sum() >= 10  # the limits are really exercised
    np.testing.assert_array_equal(a.limited, b.limited)
    np.testing.assert_allclose(a.y, b.y, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.v, b.v, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-9)
    lo, hi = WINCH.command_limits()
    assert np.all(np.isfinite(a.u)) and np.all((a.u >= lo) & (a.u <= hi))


def test_twin_engine_equals_readable_loop_with_model_mismatch(tip_vessel) -> None:
    from heavecomp.delay import DeadTime
    from heavecomp.plant import DiscreteDrive

    model = DiscreteDrive.build(HydraulicWinch(bulk_modulus=0.7e9, load_mass=150e3),
                                DeadTime(0.45, AHC_BENCH.system.dt))  # fmt: skip
    sc = _short(tip_vessel, "displacement")
    a = simulate(sc, "pid-smith", model=model, keep_traces=True).traces
    b = simulate(sc, "pid-smith", model=model, engine=REFERENCE, keep_traces=True).traces
    np.testing.assert_allclose(a.y, b.y, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-9)


def test_operator_travel_does_not_spoil_displacement_accuracy(short_runs) -> None:
    still = short_runs[("displacement", "oracle", 0.0)][0].metrics.accuracy
    moving = short_runs[("displacement", "oracle", OP_SPEED)][0].metrics.accuracy
    assert moving > still - 0.05


@pytest.mark.parametrize(("mode", "ctrl", "op"), CASES, ids=CASE_IDS)
def test_command_within_limits_and_finite(short_runs, mode: str, ctrl: str, op: float) -> None:
    lo, hi = WINCH.command_limits()
    for res in short_runs[(mode, ctrl, op)]:
        tr = res.traces
        assert np.all(np.isfinite(tr.u)) and np.all(np.isfinite(tr.y))
        assert np.all(np.isfinite(tr.v)) and np.all(np.isfinite(tr.p))
        assert np.all(tr.u >= lo) and np.all(tr.u <= hi)
        # relief valves (at every plant sub-step) and end stop
        assert np.all(tr.p_peak <= 1.1 * WINCH.relief_pressure)  # K_r: full flow at +10 %
        assert np.all(np.abs(tr.p) <= tr.p_peak)
        t = tr.t
        op_y = np.where(t >= SHORT["t_on"], op * (t - SHORT["t_on"]), 0.0)
        assert np.all(np.abs(tr.y - op_y) <= WINCH.spec.stroke + 1e-9)


@pytest.mark.parametrize(("mode", "ctrl"), [(m, c) for m in MODES for c in CONTROLLER_NAMES])
def test_engagement_is_bumpless(short_runs, tip_vessel, mode: str, ctrl: str) -> None:
    fast, _ = short_runs[(mode, ctrl, 0.0)]
    tr = fast.traces
    k_on = int(round(SHORT["t_on"] / tr.dt))
    # braked at the holding equilibrium before t_on
    np.testing.assert_allclose(tr.u[:k_on], WINCH.hold_spool, rtol=0, atol=0)
    assert np.max(np.abs(tr.y[: k_on + 1])) < 1e-12
    # the first command is the holding command: PID preset, fade weight 0; in speed mode
    # the position hold's first output e = a z / T (a = dt/(T_f + dt) ~ 5e-4, T = 30 s)
    # through the PI, K_P (1 + dt/T_I) e, is all that differs from it (~1e-7)
    bump = 1e-12
    if mode == "speed":
        setup = prepare(_short(tip_vessel, mode), ctrl)
        c, g = setup.new_controller(), setup.gains
        e = c._alpha_pos / c.position_time * abs(setup.motion.z_meas[k_on])
        bump += g.kp * (1.0 + (tr.dt / g.ti if math.isfinite(g.ti) else 0.0)) * e * 1.001
    assert tr.u[k_on] == pytest.approx(WINCH.hold_spool, abs=bump)
    # no jump in the first 0.5 s after engagement (the 0.5 s dead time alone keeps the
    # hook still; the 10 s fade keeps it gentle after that)
    first = slice(k_on, k_on + int(round(0.5 / tr.dt)) + 1)
    assert np.max(np.abs(tr.y[first])) < 0.05
    assert np.max(np.abs(tr.v[first])) < 0.1
    after = slice(k_on, k_on + int(round(2.0 / tr.dt)) + 1)
    assert np.max(np.abs(tr.y[after])) < 0.05
    assert np.max(np.abs(tr.v[after])) < 0.1


def test_same_seed_same_metrics_different_seed_different(tip_vessel) -> None:
    sc = _short(tip_vessel, "displacement", seed=3)
    a = simulate(sc, "pid-smith-ar").metrics.as_dict()
    caches.clear("tip_motion")  # regenerate the motion, do not reuse the cached one
    b = simulate(sc, "pid-smith-ar").metrics.as_dict()
    assert a == b
    c = simulate(sc.with_(seed=4), "pid-smith-ar").metrics.as_dict()
    assert c["accuracy"] != a["accuracy"] and c["peak_residual"] != a["peak_residual"]
    # the noise alone (same sea, different MRU noise) changes the result too: the seed
    # drives both streams
    d = simulate(sc.with_(noise_std=0.0), "pid-smith-ar").metrics.as_dict()
    assert d["accuracy"] != a["accuracy"]


def test_oracle_bound_noise_free_displacement_s2(tip_vessel) -> None:
    sc = bench_scenario(S2, "displacement", 0, t_on=100.0, t_metric=120.0, t_end=200.0,
                        noise_std=0.0, vessel=tip_vessel)  # fmt: skip
    oracle = simulate(sc, "oracle").metrics
    assert oracle.accuracy > 0.9
    assert math.isfinite(oracle.rms_efficiency) and oracle.rms_efficiency > 0.9
    assert oracle.max_stroke <= WINCH.spec.stroke
    # nothing causal beats the bound (same plant, limits and sea)
    ar = simulate(sc, "pid-smith-ar").metrics
    assert ar.accuracy <= oracle.accuracy


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"mode": "foo"}, "mode"),
        ({"delay": -0.1}, "delay"),
        ({"t_on": 30.0, "t_metric": 20.0, "t_end": 60.0}, "t_metric"),
        ({"t_on": 30.0, "t_metric": 60.0, "t_end": 60.0}, "t_metric"),
        ({"t_on": 30.0, "t_metric": 40.0, "t_end": 20.0}, "t_end"),
        ({"seed": -1}, "seed"),
        ({"noise_std": -0.01}, "noise_std"),
        ({"dt": 0.0}, "dt"),
        ({"operator_speed": 2.0}, "operator_speed"),
    ],
)
def test_scenario_validation_names_the_field(changes: dict, field: str) -> None:
    kwargs = {"mode": "displacement"} | changes
    mode = kwargs.pop("mode")
    with pytest.raises(HeavecompInputError, match=field):
        bench_scenario(S2, mode, kwargs.pop("seed", 0), **kwargs)


def test_scenario_with_revalidates(tip_vessel) -> None:
    sc = _short(tip_vessel, "speed")
    assert sc.speed_mode and not _short(tip_vessel, "displacement").speed_mode
    with pytest.raises(HeavecompInputError, match="delay"):
        sc.with_(delay=-1.0)


def test_simulate_rejects_unknown_engine_and_controller(tip_vessel) -> None:
    sc = _short(tip_vessel, "displacement")
    with pytest.raises(HeavecompInputError, match="engine"):
        simulate(sc, "pid", engine="foo")
    with pytest.raises(HeavecompInputError, match="controller"):
        simulate(sc, "foo")


def test_the_former_engine_names_still_run_with_a_deprecation(tip_vessel) -> None:
    sc = _short(tip_vessel, "displacement")
    with pytest.warns(DeprecationWarning, match="REFERENCE"):
        old = simulate(sc, "pid", engine="reference", keep_traces=True).traces
    new = simulate(sc, "pid", engine=REFERENCE, keep_traces=True).traces
    np.testing.assert_array_equal(old.u, new.u)  # the same engine (a twin check)


@pytest.mark.parametrize("mode", MODES)
def test_switching_off_is_bumpless_and_both_engines_agree(tip_vessel, mode: str) -> None:
    # compensation on at 30 s, off at 60 s (faded out over the 10 s ramp), run to 100 s
    sc = bench_scenario(S2, mode, 0, t_on=30.0, t_metric=40.0, t_off=60.0, t_end=100.0,
                        vessel=tip_vessel)
    fast = simulate(sc, "pid-smith-ar", keep_traces=True).traces
    ref = simulate(sc, "pid-smith-ar", engine=REFERENCE, keep_traces=True).traces
    np.testing.assert_allclose(fast.y, ref.y, rtol=0, atol=1e-9)
    k_off = int(round(60.0 / sc.system.dt))
    # no bump: the hook speed changes by no more than it does while compensating
    dv = np.abs(np.diff(fast.v))
    assert dv[k_off - 200 : k_off + 1500].max() < 3.0 * dv[k_off - 2000 : k_off].max() + 1e-6
    # and 20 s after the fade ended the winch is back near its parked position
    k_done = int(round(90.0 / sc.system.dt))
    assert np.max(np.abs(fast.y[k_done:])) < 0.05


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize(
    "ctrl", ["pid-smith-ar-ff", "ar-ff-robust", "kalman", "recommended", "wiener"]
)
def test_beyond_paper_controllers_engines_agree(tip_vessel, mode: str, ctrl: str) -> None:
    # the Kalman filter, the prefiltered AR and the robust gains run in both engines alike
    sc = bench_scenario(S2, mode, 0, t_on=30.0, t_metric=40.0, t_end=50.0, vessel=tip_vessel)
    fast = simulate(sc, ctrl, keep_traces=True).traces
    ref = simulate(sc, ctrl, engine=REFERENCE, keep_traces=True).traces
    np.testing.assert_allclose(fast.y, ref.y, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.u, ref.u, rtol=0, atol=1e-9)
    lo, hi = WINCH.command_limits()
    assert np.all(np.isfinite(fast.u)) and np.all((fast.u >= lo) & (fast.u <= hi))


def test_runs_hold_blas_to_one_thread_and_restore_it(
    tip_vessel, monkeypatch: pytest.MonkeyPatch
) -> None:
    # inside a run BLAS is on one thread (small matrices: threads would only spin, 16 x
    # slower on a many-core machine); the caller's setting is back afterwards
    from threadpoolctl import threadpool_info, threadpool_limits

    import heavecomp.simulation.run as run_module

    def blas_threads() -> set[int]:
        return {i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}

    seen: list[set[int]] = []
    real_prepare = run_module.prepare

    def spy(*args, **kwargs):
        seen.append(blas_threads())
        return real_prepare(*args, **kwargs)

    monkeypatch.setattr(run_module, "prepare", spy)
    sc = bench_scenario(AHC_BENCH.cases[0], "speed", 0, t_end=130.0, vessel=tip_vessel)
    with threadpool_limits(limits=2, user_api="blas"):
        before = blas_threads()
        simulate(sc, "pid")
        assert blas_threads() == before
    assert seen == [{1}]
