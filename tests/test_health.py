"""The controller's self-check (heavecomp.control.health): faults, fail-safe, recovery.

Twin checks: the tests here that compare the compiled engine with the readable loop
(``run_reference``, ``REFERENCE``) or the compiled controller with the readable one run
the same kernels on both sides (:mod:`heavecomp.simulation.reference`), so they check
the loop and the state keeping, not the maths; the references that share no code are
in ``tests/test_independent_references.py``.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from heavecomp.cli import main
from heavecomp.control.gate import MRU_RESYNC, GateParams, gate_series
from heavecomp.control.health import FAULT_MRU, FAULT_STATE, failsafe_u
from heavecomp.scenarios import AHC_BENCH, SensorFault, bench_scenario
from heavecomp.simulation import simulate
from heavecomp.simulation.reference import run_reference
from heavecomp.simulation.setup import FAULT, prepare

S4 = AHC_BENCH.cases[3]
DT = 0.01
JUMP = 10.0 * DT + 0.5  # the gate's default jump limit at 100 Hz [m]


def _gate(z: np.ndarray, frozen_n: float = 100.0) -> tuple[np.ndarray, np.ndarray]:
    """``z`` through the MRU gate from a fresh state: (samples used, codes)."""
    gp = GateParams.for_period(DT)._replace(frozen_n=frozen_n)
    used, codes, _ = gate_series(np.asarray(z, dtype=float), gp)
    return used, codes


def _motion(n: int) -> np.ndarray:
    t = np.arange(n) * DT
    return 0.8 * np.sin(2 * np.pi * t / 8.0) + 0.3 * np.sin(2 * np.pi * t / 5.3 + 1.0)


def test_failsafe_command_holds_then_ramps_linearly() -> None:
    # closed form: u_fault until hold, then the straight line to u_hold over ramp
    for since, want in ((0.0, 0.6), (0.2, 0.6), (1.2, 0.6 + (-0.1 - 0.6) * 0.5),
                        (2.2, -0.1), (50.0, -0.1)):
        assert failsafe_u(since, 0.6, -0.1, 0.2, 2.0) == pytest.approx(want, abs=1e-12)


def test_first_lost_and_out_of_range_samples() -> None:
    # the first sample is taken without a jump test; NaN is lost (1), beyond the range
    # implausible (2); a jump of one sample beyond the limit is refused and held
    used, codes = _gate(np.array([5.0, math.nan, 31.0, 5.3, 7.0, 5.4]))
    np.testing.assert_array_equal(codes, [0, 1, 2, 0, 2, 0])
    np.testing.assert_array_equal(used, [5.0, 5.0, 5.0, 5.3, 5.3, 5.4])


def test_the_motion_after_an_outage_is_taken_on_its_second_sample() -> None:
    # 2 s lost: the motion moved 0.9 m meanwhile; the first sample back is confirmed by
    # the second (they agree), which is taken: no re-sync wait, no re-base
    true = _motion(600)
    z = true.copy()
    z[200:400] = np.nan
    used, codes = _gate(z)
    assert abs(true[400] - true[199]) > JUMP
    assert codes[400] == 2 and np.all(codes[401:] == 0)
    np.testing.assert_array_equal(used[401:], true[401:])


def test_a_frozen_output_is_refused_after_the_frozen_time() -> None:
    z = _motion(400)
    z[100:300] = z[100]  # stuck for 2 s
    _, codes = _gate(z, frozen_n=100)
    # 100 repeats (1 s) are frozen: the repeats before are taken (they are the same value)
    assert np.all(codes[:200] == 0)
    assert np.all(codes[200:300] == 3)
    assert np.all(codes[301:] == 0)  # the next changing sample is taken at once


def test_a_burst_of_outliers_is_never_taken() -> None:
    # alternating +-5 m outliers for 2 s: they agree with neither the motion nor each
    # other, so the gate never re-syncs onto them, however long the burst
    z = _motion(600)
    sign = np.where(np.arange(200) % 2 == 0, 1.0, -1.0)
    z[200:400] += 5.0 * sign
    used, codes = _gate(z)
    assert np.all(codes[200:400] == 2)
    assert np.all(used[200:400] == z[199])  # the last good sample, held
    # and the motion is taken again once two samples agree (the first is confirmed)
    assert codes[400] == 2 and np.all(codes[401:] == 0)
    np.testing.assert_array_equal(used[401:], z[401:])


def test_a_bias_is_re_based_not_followed() -> None:
    # a 2 m step for 2 s: refused, then (after MRU_RESYNC agreeing samples) re-based, the
    # step removed, each sample coded biased (4: the MRU is faulty, not used to
    # compensate); the first sample back at the motion ends the offset at once: the
    # signal the controller sees follows the motion, with no 2 m step in it
    true = _motion(800)
    z = true.copy()
    z[200:400] += 2.0
    used, codes = _gate(z)
    k_in = 200 + MRU_RESYNC - 1  # the run's MRU_RESYNC-th sample is re-based
    assert np.all(codes[200:k_in] == 2) and np.all(codes[k_in:400] == 4)
    assert np.all(codes[400:] == 0)
    err = used - true
    # after the re-sync the error is the motion over the first refused sample (one period)
    assert np.max(np.abs(err[k_in:400])) < 0.05
    np.testing.assert_array_equal(used[400:], true[400:])
    assert np.max(np.abs(err)) < 1.0  # never the 2 m step


class _Injecting:
    """A controller that has its state corrupted once, at sample ``k_fault``."""

    def __init__(self, ctrl, k_fault: int) -> None:
        self.ctrl, self.k_fault, self.k, self.codes = ctrl, k_fault, 0, []

    def __getattr__(self, name):
        return getattr(self.ctrl, name)

    def observe(self, z):
        self.k += 1
        return self.ctrl.observe(z)

    def step(self, *args, **kwargs):
        if self.k == self.k_fault:
            self.ctrl.inject_fault()
        self.k += 1
        u = self.ctrl.step(*args, **kwargs)
        self.codes.append(self.ctrl.fault)
        return u


@pytest.mark.parametrize("mode", ["displacement", "speed"])
def test_a_state_fault_holds_ramps_and_re_engages_in_both_twins(mode: str) -> None:
    # a corrupt state (NaN integral) is a state fault: the last good command is held for
    # hold_time, ramped to the holding spool, and the controller re-engages by itself;
    # the readable and the compiled controller do the same, sample by sample
    sc = bench_scenario(S4, mode, 0, t_on=30.0, t_metric=40.0, t_end=90.0)
    setup = prepare(sc, "recommended")
    k_fault = setup.k_on + 1500  # 45 s
    runs = []
    for ctrl in (setup.new_controller(), setup.new_compiled_controller()):
        inj = _Injecting(ctrl, k_fault)
        tr = run_reference(setup, inj)
        runs.append((tr, np.array(inj.codes), ctrl))
    (tr_a, codes_a, a), (tr_b, codes_b, b) = runs
    np.testing.assert_allclose(tr_b.u, tr_a.u, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(codes_a, codes_b)
    assert a.faults == b.faults == 1 and a.fault == b.fault == 0  # recovered by the end
    j = k_fault - setup.k_on
    assert codes_b[j] == FAULT_STATE and codes_b[j - 1] == 0
    u = tr_b.u[setup.k_on:]
    u_fault, u_hold = u[j - 1], b.u_hold
    np.testing.assert_allclose(u[j:j + 21], u_fault, atol=1e-12)  # hold 0.2 s
    ramp = u[j + 21:j + 221]
    want = u_fault + (u_hold - u_fault) * (np.arange(1, 201) * DT) / 2.0
    np.testing.assert_allclose(ramp[:-1], want[:-1], atol=1e-9)  # then a linear ramp
    back = int(np.flatnonzero(codes_b[j:] == 0)[0])
    assert 2.2 <= back * DT <= 3.0  # re-engaged once at the holding spool
    assert np.all((tr_b.flags[setup.k_on + j:setup.k_on + j + back] & FAULT) != 0)
    # and it compensates again: the last 20 s as well as the 10 s before the fault
    res = setup.motion.z - tr_b.y
    before = np.max(np.abs(res[k_fault - 1000:k_fault]))
    assert np.max(np.abs(res[-2000:])) < 1.5 * before


@pytest.mark.parametrize("kind", ["dropout", "spike", "frozen", "bias"])
def test_the_engine_equals_the_readable_loop_through_a_fault(kind: str) -> None:
    f = SensorFault(kind, 45.0, 2.0, 5.0 if kind == "spike" else 2.0)
    sc = bench_scenario(S4, "displacement", 0, t_on=30.0, t_metric=40.0, t_end=70.0, fault=f)
    setup = prepare(sc, "pid-smith-ar")
    fast = simulate(sc, "pid-smith-ar", keep_traces=True)
    ref = run_reference(setup, setup.new_compiled_controller())
    np.testing.assert_allclose(ref.u, fast.traces.u, rtol=0, atol=1e-9)
    assert fast.metrics.faults == 1 and fast.metrics.fault_fraction > 0.0


def test_clean_runs_declare_no_fault() -> None:
    for mode in ("displacement", "speed"):
        for name in ("recommended", "pid-smith-ar", "pid"):
            m = simulate(bench_scenario(AHC_BENCH.cases[5], mode, 0), name).metrics
            assert m.faults == 0 and m.fault_fraction == 0.0, (mode, name)


@pytest.mark.parametrize("kind", ["dropout", "spike", "frozen", "bias"])
def test_simulate_fault_reports_hold_and_recovery(kind: str, capsys) -> None:
    # issue 11: each --fault kind, 2 s at S4, ends in hold -> ramp -> recovery
    rc = main(["simulate", "--mode", "displacement", "--hs", "2", "--controller",
               "pid-smith-ar", "--fault", kind, "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    f = out["fault"]
    assert out["faults"] == f["faults"] >= 1
    assert f["kind"] == kind and 0.0 < f["detected_s"] <= 1.0 + 1e-9
    assert f["failsafe_s"] >= 2.2 - 1e-9  # hold 0.2 s + ramp 2 s, at least
    assert f["reengaged_s"] is not None and f["reengaged_s"] <= 1.5
    assert f["recovered_s"] is not None and f["recovered_s"] < 30.0
    assert f["peak_residual"] < 0.5  # m: the winch stopped for ~2 s in a 2 m sea
    assert out["accuracy_pct"] > 90.0


def test_fault_options_are_checked(capsys) -> None:
    for argv, word in ((["--fault", "spike", "--fault-at", "50"], "--fault-at"),
                       (["--fault", "bias", "--fault-for", "-1"], "--fault-for"),
                       (["--fault-size", "3"], "--fault-size"),
                       (["--fault", "spike", "--fault-size", "1e9"], "--fault-size")):
        rc = main(["simulate", "--mode", "speed", "--hs", "2", *argv])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and word in err[0], (argv, err)


def test_mru_fault_code_after_stale_time() -> None:
    # a dropout is bridged for stale_time (0.2 s), then declared an MRU fault
    sc = bench_scenario(S4, "displacement", 0, t_on=30.0, t_metric=40.0, t_end=60.0)
    setup = prepare(sc, "pid-smith-ar")
    ctrl = setup.new_compiled_controller()
    z = setup.motion.z_meas
    for k in range(setup.k_on):
        ctrl.observe(z[k])
    ctrl.engage(setup.k_on * DT, ctrl.u_hold)
    codes = []
    for k in range(setup.k_on, setup.k_on + 100):
        ctrl.step(k * DT, math.nan if k >= setup.k_on + 50 else z[k], 0.0, 0.0)
        codes.append(ctrl.fault)
    codes = np.array(codes)
    assert np.all(codes[:70] == 0) and np.all(codes[70:] == FAULT_MRU)
