"""The engine against references that share no code with it (issue 19, item 6).

Unlike the twin checks (compiled engine = readable loop, ``tests/test_simulation.py``,
``tests/test_compiled.py``, ...: both run the same compiled kernels, so they catch a
loop or a state kept wrongly, not an error in a kernel), the references here are
written a second time from the equations:

1. **the plant** (:mod:`tests._plain_drive`): the drive's right-hand side written plainly
   from the docstrings of ``hydraulics.py``, ``valve.py`` and ``plant.py`` (orifice or
   linear valve, continuity with beta_e and V_t, torque balance, spool lag and
   saturation, the rope load m (g + a_P), the relief valves), every derived number
   recomputed from the dataclasses' primary fields, integrated by ``solve_ivp``
   (LSODA) and driven open loop with the commands and tip accelerations of an engine
   run, the loop's dead time applied here;
2. **the paper's controller** (:mod:`tests._plain_controller`): PID eq. (9)-(10), Smith
   predictor eq. (11)-(14) on a model discretised here with ``scipy.linalg.expm``, AR
   with AIC order selection, least squares, RLS and multi-step forecast eq. (16)-(28),
   in numpy, fed the MRU samples and the encoder readings of an engine run;
3. **python-control**: the linear loop (Smith-PID on the paper's model, step and
   wave responses) against python-control's own simulation is
   :mod:`heavecomp.bench.vs_python_control`, tested in ``tests/test_bench_compare.py``
   (python-control interconnects the loop, drive, PID, Smith model, delay, from
   ``ct.ss`` blocks and simulates it with its own ``forced_response``: no heavecomp
   loop or kernel is in it; it does take the drive's discrete matrices from
   :class:`heavecomp.plant.DiscreteDrive`, so the model itself is checked by item 1's
   linear test, which rebuilds it from the equations); it is not repeated here.

Every tolerance is stated where it is asserted, with the numerics that justify it.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from heavecomp.plant import RELIEF
from heavecomp.scenarios import AHC_BENCH, bench_scenario
from heavecomp.simulation.run import simulate

sys.path.insert(0, str(Path(__file__).parent))
import _plain_drive as plain  # noqa: E402

CASES = {c.case: c for c in AHC_BENCH.cases}
DT, DELAY = 0.01, 0.5  # AHC-Bench v2's loop [s]
K_ON = int(round(AHC_BENCH.t_on / DT))


def _engine_run(case: str, mode: str, controller: str, window: float, **system):
    """An engine run of ``window`` seconds after engagement, with its traces."""
    sc = bench_scenario(CASES[case], mode, 0, t_end=AHC_BENCH.t_on + window, **system)
    r = simulate(sc, controller, keep_traces=True, information_limit=False)
    assert r.traces is not None and r.motion is not None
    return sc, r


def _plain_plant(sc, r, window: float) -> dict[str, np.ndarray]:
    """The plain drive fed the run's commands and tip accelerations."""
    k_end = K_ON + int(round(window / DT))
    return plain.integrate(sc.system.winch, sc.system.plant_kind == "orifice", r.traces.u,
                           r.motion.az, DT, sc.system.delay, K_ON, k_end)


def _rel_diffs(r, ref: dict[str, np.ndarray]) -> dict[str, float]:
    """max |engine - reference| over the window, relative to the engine trace's range."""
    n = ref["y"].shape[0]
    tr = r.traces
    return {name: float(np.max(np.abs(getattr(tr, name)[K_ON:K_ON + n] - ref[name]))
                        / np.ptp(getattr(tr, name)[K_ON:K_ON + n])) for name in "yvp"}


def test_derived_drive_numbers_recomputed_from_the_docstrings_match_the_dataclass() -> None:
    # the reference recomputes every derived number; they are the same formulas, so they
    # agree to a few ulp (not a test of the physics: that the reference reads the
    # dataclass's fields as the engine means them)
    w = bench_scenario(CASES["S4"], "displacement", 0).system.winch
    d = plain.drive_numbers(w)
    pairs = {"r_eff": w.effective_radius, "inertia": w.inertia, "p_hold": w.holding_pressure,
             "kv": w.valve_coefficient, "payout": w.payout_gain, "kq": w.flow_gain,
             "kr": w.relief_coefficient, "hold_spool": w.hold_spool,
             "kc": w.kce - w.leakage}
    for name, value in pairs.items():
        assert d[name] == pytest.approx(value, rel=1e-13), name


def test_linear_plant_equals_solve_ivp_on_a_closed_loop_run() -> None:
    """S4 seed 0, pid-smith-ar, displacement, the ``linear`` plant, 60 s after engagement.

    The engine steps the linear drive exactly (zero-order hold, matrix exponential; only
    rounding, ~1e-15 per step); LSODA at rtol 1e-9 makes a relative error of about rtol
    per period, 6000 periods accumulate at most 6e-6 and typically sqrt(6000) 1e-9 ~
    1e-7: tolerance 1e-6 of each trace's range (measured: ~1e-7).
    """
    window = 60.0
    sc, r = _engine_run("S4", "displacement", "pid-smith-ar", window, plant_kind="linear")
    diffs = _rel_diffs(r, _plain_plant(sc, r, window))
    assert max(diffs.values()) < 1e-6, diffs


def test_orifice_plant_equals_solve_ivp_on_an_ahc_bench_run() -> None:
    """AHC-Bench S4 seed 0, pid-smith-ar, displacement, orifice plant, 60 s after engaging.

    The engine's orifice sub-step (1 ms) is an exponential integrator, exact in the
    linear part and second order in the orifice's deviation from it, first order in the
    sub-step after a relief valve acted (10 periods of this window); at 1 ms it makes
    ~1e-4 of the speed's range on a smooth command (``tests/test_plant.py``). LSODA at
    rtol 1e-9 adds ~1e-7 (the linear test). Tolerances: y and v 3e-4 of their range,
    p 2e-3 (the pressure is the stiffest state and takes the first-order relief steps);
    :func:`test_the_difference_is_the_engines_substep_error` shows that what remains
    shrinks with the engine's sub-step at its order. Measured: y 8.0e-6, v 5.3e-5,
    p 7.1e-4 of range; relief periods 10 and 10; peaks 381.6996 / 381.6994 bar.
    """
    window = 60.0
    sc, r = _engine_run("S4", "displacement", "pid-smith-ar", window)
    ref = _plain_plant(sc, r, window)
    diffs = _rel_diffs(r, ref)
    assert diffs["y"] < 3e-4 and diffs["v"] < 3e-4 and diffs["p"] < 2e-3, diffs
    n = ref["y"].shape[0]
    eng_relief = np.count_nonzero(r.traces.flags[K_ON:K_ON + n - 1] & RELIEF)
    ref_relief = np.count_nonzero(ref["p_peak"][:-1] > sc.system.winch.relief_pressure)
    assert eng_relief > 0 and eng_relief == ref_relief


def test_the_difference_is_the_engines_substep_error() -> None:
    """Halving the engine's sub-step (1 ms -> 0.5 ms) shrinks its difference from the
    solve_ivp reference at the integrator's order: by 4 for y and v (second order in
    the orifice's deviation; >= 3 asserted), by >= 1.5 for p (first order in the
    sub-steps after a relief valve acted: 2). Measured on S4 seed 0, 30 s: y 3.6x,
    v 3.8x, p 2.2x (and on S6 pid-smith, 60 s, 1 -> 0.5 -> 0.25 ms: y 3.9x, 4.2x). A
    model that differed from the engine's would leave a difference that does not
    shrink."""
    window = 30.0
    diffs = []
    for step in (1e-3, 5e-4):
        sc, r = _engine_run("S4", "displacement", "pid-smith-ar", window, plant_step=step)
        diffs.append(_rel_diffs(r, _plain_plant(sc, r, window)))
    for name, factor in (("y", 3.0), ("v", 3.0), ("p", 1.5)):
        assert diffs[0][name] > factor * diffs[1][name], (name, diffs)


def test_relief_valves_against_solve_ivp_at_s6() -> None:
    """S6 seed 0, pid-smith, displacement: the relief valves act in ~11 % of the periods.

    The same comparison where the relief dominates: the engine's sub-steps there are
    first order (RK4 pieces after a relief opens, then the exponential step restarts),
    so its error at 1 ms is larger than at S4: tolerances y, v 2e-3 and p 1e-2 of range
    (measured 8.3e-4, 3.7e-4, 5.7e-3; they shrink 4x per halving of the engine's
    sub-step, to 5.0e-5, 2.4e-5, 2.5e-4 at 0.25 ms). Periods with a relief valve open:
    equal within 1 % (a period whose peak lies within the pressure error of the setting
    may fall on either side; measured 686 and 687). The largest pressure: within 1e-3
    of the relief override (peak - setting, ~14 bar), the valve's stiff balance
    p = p_relief + Q / K_r pins it to the flow, known to the speed's accuracy (measured
    0.8 mbar).
    """
    window = 60.0
    sc, r = _engine_run("S6", "displacement", "pid-smith", window)
    ref = _plain_plant(sc, r, window)
    diffs = _rel_diffs(r, ref)
    assert diffs["y"] < 2e-3 and diffs["v"] < 2e-3 and diffs["p"] < 1e-2, diffs
    n = ref["y"].shape[0]
    p_r = sc.system.winch.relief_pressure
    eng_relief = np.count_nonzero(r.traces.flags[K_ON:K_ON + n - 1] & RELIEF)
    ref_relief = np.count_nonzero(ref["p_peak"][:-1] > p_r)
    assert eng_relief > 0.05 * n
    assert abs(eng_relief - ref_relief) <= 0.01 * eng_relief, (eng_relief, ref_relief)
    eng_peak, ref_peak = r.traces.p_peak[K_ON:K_ON + n].max(), ref["p_peak"].max()
    assert abs(eng_peak - ref_peak) < 1e-3 * (eng_peak - p_r), (eng_peak, ref_peak)


def test_paper_controller_written_plainly_equals_the_engines_commands() -> None:
    """pid-smith-ar, displacement, S4 seed 0: the plain controller (``_plain_controller``)
    fed the run's MRU samples and encoder displacements, against the engine's commands.

    AIC (eq. 27 as printed) on the plain side picks the engine's order (40, asserted).
    Open loop, the controller's own loop through the Smith model, PID against
    G(s) (1 - e^{-tau s}), is not closed by the plant, and it amplifies a difference of
    rounding by about e^(0.4 t) (measured: 2e-13 at engagement, 1.5e-12 after 5 s,
    1.3e-9 after 25 s, 1.4e-3 after 60 s): the commands are compared over the first 20 s
    after engagement, with no limit acting (flags 8, 16, 32 checked), at 1e-9 of the
    command range (differently associated sums of the AR's 40-term products, its
    least-squares solve and the matrix exponentials, grown by that factor ~3e3).
    Measured: 2.0e-10 of the range.
    """
    from _plain_controller import aic_order, block_means, commands

    window = 20.0
    sc, r = _engine_run("S4", "displacement", "pid-smith-ar", 60.0)
    tr = r.traces
    assert aic_order(block_means(r.motion.z_meas[:K_ON], 10), 40) == r.ar_order
    k_end = K_ON + int(round(window / DT))
    assert not np.any(tr.flags[K_ON:k_end + 1] & (8 | 16 | 32))
    u = commands(sc.system.winch, r.gains, r.motion.z_meas, tr.y, K_ON, k_end, DT,
                 sc.system.delay, r.ar_order)
    engine_u = tr.u[K_ON:k_end + 1]
    assert np.max(np.abs(u - engine_u)) < 1e-9 * np.ptp(engine_u)
