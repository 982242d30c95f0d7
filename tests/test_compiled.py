"""The compiled controller (real-time ``step()``) and the piecewise long-run engine.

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

from heavecomp._validation import HeavecompInputError
from heavecomp.scenarios import AHC_BENCH, bench_scenario
from heavecomp.simulation import simulate
from heavecomp.simulation.reference import run_reference
from heavecomp.simulation.setup import prepare
from heavecomp.simulation.stream import simulate_long

S4 = AHC_BENCH.cases[3]
SHORT = {"t_on": 30.0, "t_metric": 40.0, "t_end": 60.0}


@pytest.mark.parametrize(("mode", "name", "op"), [
    ("displacement", "recommended", 0.0), ("speed", "recommended", 0.2),
    ("displacement", "pid-smith-ar", 0.2), ("speed", "kalman", 0.0),
])  # fmt: skip
def test_realtime_controller_equals_the_engine(mode: str, name: str, op: float) -> None:
    # the object a winch would run, called once per period from Python (the readable
    # reference loop), sends the same commands as the compiled simulation engine: same
    # compiled controller and plant functions, so the traces agree to rounding
    sc = bench_scenario(S4, mode, 2, **SHORT, operator_speed=op)
    setup = prepare(sc, name)
    fast = simulate(sc, name, keep_traces=True).traces
    assert np.max(np.abs(fast.y)) > 0.1  # it really compensates
    us = run_reference(setup, setup.new_compiled_controller()).u
    np.testing.assert_allclose(us, fast.u, rtol=0, atol=1e-9)


def _feed(ctrl, k_on, z, y, v):
    for k in range(k_on):
        ctrl.observe(z[k])
    ctrl.engage(k_on * 0.01, ctrl.u_hold)
    out = []
    for k in range(k_on, len(z)):
        if k == len(z) - 300:
            ctrl.disengage(k * 0.01)
        out.append(ctrl.step(k * 0.01, z[k], y[k], v[k]))
    return np.array(out)


@pytest.mark.parametrize("name", ["recommended", "pid-smith-ar", "pid"])
def test_lost_samples_and_dead_encoders_same_as_the_readable_controller(name: str) -> None:
    # NaN MRU samples (lost datagrams) hold the last good one; a NaN encoder reading
    # (shorter than the self-check's stale_time) holds the last command for that period;
    # both controllers do the same, sample by sample, and never send NaN or a command
    # outside the limits
    sc = bench_scenario(S4, "displacement", 0, **SHORT)
    setup = prepare(sc, name)
    rng = np.random.default_rng(5)
    n = setup.n
    z = setup.motion.z_meas.copy()
    z[rng.choice(n, 300, replace=False)] = np.nan  # also before engagement
    y = 0.8 * setup.motion.z + 0.01 * rng.standard_normal(n)
    v = 0.8 * setup.motion.vz
    y[rng.choice(np.arange(setup.k_on, n), 50, replace=False)] = np.nan
    v[rng.choice(np.arange(setup.k_on, n), 50, replace=False)] = np.inf
    a = _feed(setup.new_controller(), setup.k_on, z, y, v)
    b = _feed(setup.new_compiled_controller(), setup.k_on, z, y, v)
    lo, hi = sc.system.winch.command_limits()
    assert np.all(np.isfinite(b)) and np.all((b >= lo) & (b <= hi))
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-9)
    bad = ~(np.isfinite(y) & np.isfinite(v))[setup.k_on :]
    bad[0] = False  # (the first engaged period has no previous command here)
    assert bad.sum() > 50
    np.testing.assert_array_equal(b[1:][bad[1:]], b[:-1][bad[1:]])


def test_garbage_inputs_never_give_a_bad_command() -> None:
    sc = bench_scenario(S4, "speed", 0, **SHORT)
    setup = prepare(sc, "recommended")
    ctrl = setup.new_compiled_controller()
    ctrl.observe_many(setup.motion.z_meas[: setup.k_on])
    ctrl.engage()
    rng = np.random.default_rng(1)
    values = [np.nan, np.inf, -np.inf, 1e6, -1e6, 0.0, 3.0]
    for _ in range(3000):
        z, y, v = (rng.choice(values) if rng.random() < 0.3 else rng.normal(0, 5)
                   for _ in range(3))  # fmt: skip
        u = ctrl.step(0.0, z, y, v)
        assert math.isfinite(u) and ctrl.u_min <= u <= ctrl.u_max


def test_bounds_cannot_run_a_winch() -> None:
    setup = prepare(bench_scenario(S4, "speed", 0, **SHORT), "oracle")
    with pytest.raises(HeavecompInputError, match="true future"):
        setup.new_compiled_controller()


@pytest.mark.parametrize(("mode", "name", "op"), [
    ("displacement", "recommended", 0.05), ("speed", "oracle", 0.0),
    ("speed", "pid-smith-ar", 0.0),
])  # fmt: skip
def test_piecewise_long_run_equals_the_whole_run(mode: str, name: str, op: float) -> None:
    # pieces of 37.3 s (not a multiple of the AR block or the run): the engine's state
    # carries over, the synthesis agrees to ~1e-15 (phase rounding), the metric sums to the
    # summation order: 1e-10 is far above both and far below any real difference
    sc = bench_scenario(S4, mode, 1, t_end=300.0, operator_speed=op)
    a = simulate(sc, name).metrics.as_dict()
    b = simulate_long(sc, name, chunk_s=37.3).metrics.as_dict()
    for key in a:
        assert b[key] == pytest.approx(a[key], rel=1e-10, abs=1e-10), key


def test_long_run_refuses_the_whole_record_predictor() -> None:
    sc = bench_scenario(S4, "speed", 0, t_end=300.0)
    with pytest.raises(HeavecompInputError, match="wiener"):
        simulate_long(sc, "wiener")


def test_recommended_prefilters_in_speed_mode_only() -> None:
    from heavecomp.controllers import ARReference, controller_config

    cfg = controller_config("recommended")
    assert cfg.prefilters(True) and cfg.uses_kalman(True)
    assert not cfg.prefilters(False) and not cfg.uses_kalman(False)
    for mode, kalman in (("speed", True), ("displacement", False)):
        setup = prepare(bench_scenario(S4, mode, 0, **SHORT), "recommended")
        ctrl = setup.new_compiled_controller()
        ctrl.observe_many(setup.motion.z_meas[: setup.k_on])
        ctrl.engage()
        assert (ctrl._py.kalman is not None) is kalman
    with pytest.raises(HeavecompInputError, match="prefilter"):
        ARReference(prefilter="sometimes")
