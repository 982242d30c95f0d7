"""The MRU plausibility gate (heavecomp.control.gate): offsets, the level monitor, records.

The gate's older cases (a lost or out-of-range sample, the motion after an outage, a
frozen output, a burst of outliers, a re-based bias) are in tests/test_health.py. Here:
what issue 17 added. An MRU's heave has zero mean, so a lasting offset is a sensor
fault: its samples are coded biased (4) and never count as fresh
(:func:`~heavecomp.control.gate.stale_time`), the gate ends it when the MRU is back at
the motion, and a level monitor catches an offset the gate saw no step of.

The level monitor's limits (a 20 s window, mean beyond 0.25 m and mean sign beyond 0.8)
were chosen from the sign statistic of a sinusoid (0.2 Tp / window) and checked on
synthetic tip motions of seeds 10-15 (not the benchmark's 0-4): the largest mean sign
was 0.51 (Hs 1 m, Tp 20 s swell). The clean-sea test here uses other seeds again (20-21).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from heavecomp.control.gate import (
    BIASED,
    LOST,
    TAKEN,
    GateParams,
    GateState,
    MRUGate,
    gate_codes,
    gate_series,
    stale_time,
)
from heavecomp.sea import SeaState
from heavecomp.simulation.signals import tip_motion

DT = 0.01
GP = GateParams.for_period(DT)


def _motion(seconds: float, seed: int = 0) -> np.ndarray:
    t = np.arange(int(round(seconds / DT))) * DT
    rng = np.random.default_rng(seed)
    return (0.7 * np.sin(2 * np.pi * t / 9.0) + 0.3 * np.sin(2 * np.pi * t / 6.5 + 1.0)
            + 0.02 * rng.standard_normal(t.size))


def _k(t: float) -> int:
    return int(round(t / DT))


def test_an_offset_is_biased_until_the_mru_is_back_at_the_motion() -> None:
    z = _motion(60.0)
    zb = z.copy()
    zb[_k(40):_k(43)] += 2.0
    used, codes, g = gate_series(zb, GP)
    k_in = _k(40) + int(GP.resync) - 1
    assert np.all(codes[_k(40):k_in] == 2) and np.all(codes[k_in:_k(43)] == BIASED)
    assert np.all(codes[_k(43):] == TAKEN) and g.off == 0.0 and g.biased == 0.0
    # biased samples carry the motion (less the offset), but never count as fresh
    assert np.max(np.abs(used[k_in:] - z[k_in:])) < 0.05
    assert math.isinf(stale_time(gate_series(zb[:_k(42)], GP)[2], DT))
    assert stale_time(g, DT) == 0.0


def test_an_offset_from_the_start_is_found_by_the_level_monitor() -> None:
    z = _motion(80.0) + 2.0  # never a step to see: the level is one-sided
    used, codes, g = gate_series(z, GP)
    first = int(np.flatnonzero(codes == BIASED)[0])
    assert first * DT == pytest.approx(20.0, abs=0.05)  # judged after one 20 s window
    assert np.all(codes[first:] == BIASED) and g.biased == 1.0
    # re-based onto zero mean: the offset is the level (within the sea's own mean)
    assert g.off == pytest.approx(2.0, abs=0.1)
    assert np.max(np.abs(used[first + 1:] - (z[first + 1:] - 2.0))) < 0.15
    # a 0.5 m offset on a 0.5 m RMS sea is not one-sided enough to tell (stated limit)
    assert not np.any(gate_codes(_motion(80.0) + 0.5, DT) == BIASED)


@pytest.mark.parametrize("end", [60.0, 100.0])
def test_an_offset_that_began_in_a_gap_is_found_and_ended(end: float) -> None:
    # an MRU that came back from a 2 s outage with a +2 m offset; its first sample here
    # is within the travel allowance and the sea's envelope (taken as the motion). The
    # level monitor finds it ~30 s on (end 100 s); one that ends sooner (60 s) goes
    # unseen (a stated limit: an MRU's status flags are the remedy), and the step back
    # at its end looks like a new offset: biased, and healed by the zero-mean re-base
    # within a window. Either way it ends unbiased, following the motion
    z = _motion(150.0)
    zo = z.copy()
    zo[_k(40):_k(42)] = np.nan
    zo[_k(42):_k(end)] += 2.0
    used, codes, g = gate_series(zo, GP)
    biased = np.flatnonzero(codes == BIASED) * DT
    if end == 100.0:
        assert 60.0 < biased[0] < 80.0 and biased[-1] < end
    else:
        assert biased[0] > end and biased[-1] < end + 20.0
    assert np.all(codes[_k(end) + 1500:] == TAKEN) and g.biased == 0.0 and g.off == 0.0
    np.testing.assert_array_equal(used[_k(end) + 1500:], z[_k(end) + 1500:])


def test_the_envelope_finds_most_offsets_after_a_gap_at_once() -> None:
    z = _motion(150.0)
    at_once = 0
    starts = np.arange(40.0, 60.0, 0.37)
    for t0 in starts:
        zo = z.copy()
        zo[_k(t0 - 2.0):_k(t0)] = np.nan
        zo[_k(t0):_k(t0 + 30.0)] += 2.0
        codes = gate_series(zo, GP)[1]
        hit = np.flatnonzero(codes[_k(t0):] == BIASED)
        at_once += hit.size > 0 and hit[0] <= 1
    # a +2 m offset on a 0.54 m RMS sea is beyond 2.5 RMS + 0.1 m for most phases
    assert at_once / starts.size > 0.7


def test_a_slow_drift_is_found() -> None:
    t = np.arange(_k(150.0)) * DT
    z = _motion(150.0) + np.clip((t - 30.0) / 30.0, 0.0, 1.0) * 2.0
    codes = gate_series(z, GP)[1]
    first = int(np.flatnonzero(codes == BIASED)[0]) * DT
    assert 40.0 < first < 80.0 and np.all(codes[_k(80.0):] == BIASED)


@pytest.mark.parametrize("hs, tp", [(0.5, 5.5), (2.0, 8.0), (3.0, 9.0), (1.0, 20.0)])
def test_clean_seas_are_never_biased_even_with_a_gap(hs: float, tp: float) -> None:
    for seed in (20, 21):
        m = tip_motion(SeaState(hs=hs, tp=tp, heading=math.radians(150.0)), seed, DT,
                       _k(300.0), 0.02, 0.5)
        z = m.z_meas.copy()
        assert not np.any(gate_codes(z, DT) == BIASED), (hs, tp, seed)
        z[_k(100):_k(102)] = np.nan  # an honest outage: the motion is taken back
        codes = gate_codes(z, DT)
        assert np.all(codes[_k(103):] == TAKEN), (hs, tp, seed)


def test_the_stream_gate_skips_and_counts() -> None:
    g = MRUGate(DT)
    z = _motion(30.0)
    for x in z[:1000]:
        assert g.offer(x) == TAKEN
    g.skip(200)  # a 2 s stall: as 200 NaN offers
    ref = gate_series(np.concatenate([z[:1000], np.full(200, np.nan)]), GP)[2]
    assert g.state == GateState(*ref)
    assert g.offer(math.nan) == LOST and g.counts["lost"] == 201
    assert g.offer(z[1201]) != TAKEN or abs(z[1201] - z[999]) <= GP.jump_max
    assert not g.biased and g.offset == 0.0


def test_gate_codes_of_a_record_refuse_a_spike() -> None:
    z = _motion(100.0)[::50]  # a 2 Hz record
    z[40] = 500.0
    codes = gate_codes(z, 0.5)
    assert codes[40] == 2 and np.count_nonzero(codes != TAKEN) == 1


def test_the_measurement_state_begins_with_the_gate_state() -> None:
    # period.MeasureState repeats GateState's fields first and in its order (a typed
    # NamedTuple numba keeps in registers); MeasureState.fresh and the gate's calls rely on it
    from heavecomp.control.gate import GateState
    from heavecomp.control.period import MeasureState

    n = len(GateState._fields)
    assert MeasureState._fields[:n] == GateState._fields
    assert tuple(MeasureState.fresh())[:n] == tuple(GateState.fresh())
