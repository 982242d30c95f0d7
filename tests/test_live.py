"""``heavecomp live``: datagram formats, stream tracking, the safe stop, and runs on loopback.

The loopback runs are short (2-5 s of real time each, bounded by ``duration``),
use ephemeral ports (port 0) and the fast ``pid-smith`` controller, which needs
no training data, so that the whole file stays well under a minute on two cores.
"""

from __future__ import annotations

import json
import math
import socket
import struct
import subprocess
import sys
import threading
import time
import zlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from heavecomp._validation import HeavecompInputError
from heavecomp.live import protocol as pr
from heavecomp.live.runtime import LiveConfig, LiveRuntime, Mode
from heavecomp.live.safety import clip_command, fading_offset, failsafe_command
from heavecomp.live.session import run_session
from heavecomp.live.simulator import FaultConfig, SimConfig, Simulator
from heavecomp.live.sockets import open_sockets
from heavecomp.live.timing import DeadlineSchedule
from heavecomp.live.tracking import StreamTracker, Verdict
from heavecomp.scenarios import AHC_BENCH, bench_scenario

DEG = math.pi / 180.0
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
S4 = bench_scenario(AHC_BENCH.cases[3], "displacement", 0)


# --- protocol: heavecomp binary datagrams --------------------------------
@given(seq=st.integers(0, 2**32 - 1), ts=finite, h=finite, r=finite, p=finite,
       valid=st.booleans())
def test_mru_round_trip_is_exact(seq: int, ts: float, h: float, r: float, p: float,
                                 valid: bool) -> None:
    s = pr.MRUSample(seq, ts, h, r, p, valid)
    data = pr.encode_mru(s)
    assert len(data) == 48
    assert pr.decode_mru(data) == s


@given(seq=st.integers(0, 2**32 - 1), ts=finite, y=finite, v=finite,
       flags=st.sampled_from(list(pr.WinchFlag)))
def test_winch_round_trip_is_exact(seq: int, ts: float, y: float, v: float,
                                   flags: pr.WinchFlag) -> None:
    fb = pr.WinchFeedback(seq, ts, y, v, flags)
    assert pr.decode_winch(pr.encode_winch(fb)) == fb


@given(seq=st.integers(0, 2**32 - 1), ts=finite, u=finite, mru=st.integers(0, 2**32 - 1),
       flags=st.integers(0, 255))
def test_command_round_trip_is_exact(seq: int, ts: float, u: float, mru: int, flags: int) -> None:
    c = pr.Command(seq, ts, u, mru, pr.CommandFlag(flags))
    data = pr.encode_command(c)
    assert len(data) == 36
    assert pr.decode_command(data) == c


@settings(max_examples=300)
@given(data=st.binary(max_size=100))
def test_decoders_never_raise_on_garbage(data: bytes) -> None:
    # each decoder returns its own message type or a Malformed with a one-line reason
    for decode, kind in ((pr.decode_mru, pr.MRUSample), (pr.decode_winch, pr.WinchFeedback),
                         (pr.decode_command, pr.Command), (pr.decode_tss1, pr.MRUSample)):
        out = decode(data)
        if isinstance(out, pr.Malformed):
            assert out.reason and "\n" not in out.reason
        else:
            assert isinstance(out, kind), (decode.__name__, out)


@given(i=st.integers(0, 47), bit=st.integers(0, 7))
def test_any_single_bit_flip_is_malformed(i: int, bit: int) -> None:
    data = bytearray(pr.encode_mru(pr.MRUSample(7, 1.5, 0.3, 0.01, -0.02)))
    data[i] ^= 1 << bit
    assert isinstance(pr.decode_mru(bytes(data)), pr.Malformed)


def test_malformed_reasons() -> None:
    good = pr.encode_mru(pr.MRUSample(1, 2.0, 0.5, 0.0, 0.0))
    nan = good[:16] + struct.pack("<d", math.nan) + good[24:-4]
    nan += struct.pack("<I", zlib.crc32(nan))
    cases = {
        good[:-1]: "length",
        good[:-4] + b"\0\0\0\0": "CRC",
        nan: "non-finite",
        pr.encode_winch(pr.WinchFeedback(1, 2.0, 0.1, 0.2)): "length",
        b"": "length",
    }
    for data, needle in cases.items():
        out = pr.decode_mru(data)
        assert isinstance(out, pr.Malformed) and needle in out.reason
    cmd = pr.encode_command(pr.Command(1, 2.0, 0.1))
    wrong_kind = cmd[:3] + bytes([pr.Kind.MRU]) + cmd[4:-4]
    wrong_kind += struct.pack("<I", zlib.crc32(wrong_kind))
    out = pr.decode_command(wrong_kind)
    assert isinstance(out, pr.Malformed) and "kind" in out.reason


def test_encoders_refuse_non_finite_values() -> None:
    with pytest.raises(ValueError):
        pr.encode_command(pr.Command(1, 0.0, math.nan))
    with pytest.raises(ValueError):
        pr.encode_mru(pr.MRUSample(1, 0.0, math.inf, 0.0, 0.0))
    with pytest.raises(ValueError):
        pr.encode_tss1(math.nan, 0.0, 0.0)


# --- protocol: TSS1 --------------------------------------------------------
def test_tss1_novatel_example() -> None:
    # NovAtel OEM7 "TSS1" log documentation: ":00FFCA -0003F-0325  0319"
    s = pr.decode_tss1(b":00FFCA -0003F-0325  0319\r\n")
    assert isinstance(s, pr.MRUSample)
    assert s.heave == pytest.approx(-0.03, abs=1e-12)
    assert s.roll == pytest.approx(-3.25 * DEG, abs=1e-12)
    assert s.pitch == pytest.approx(3.19 * DEG, abs=1e-12)
    assert s.heave_accel == pytest.approx(-54 * 0.000625, abs=1e-12)  # 0xFFCA = -54
    assert s.sway_accel == 0.0
    assert s.status == "F" and s.valid and s.seq is None and s.timestamp is None


def test_tss1_hand_computed_sentence() -> None:
    # XX = 0x1A = 26 -> 0.9971 m/s^2; AAAA = 0x0320 = 800 -> +0.5 m/s^2; heave +12.34 m;
    # status U; roll +1.50 deg; pitch -0.75 deg
    line = b":1A0320  1234U 0150 -0075\r\n"
    assert len(line) == pr.TSS1_LENGTH
    s = pr.decode_tss1(line)
    assert isinstance(s, pr.MRUSample)
    assert s.sway_accel == pytest.approx(26 * 0.03835, abs=1e-12)
    assert s.heave_accel == pytest.approx(0.5, abs=1e-12)
    assert s.heave == pytest.approx(12.34, abs=1e-12)
    assert s.roll == pytest.approx(1.5 * DEG, abs=1e-12)
    assert s.pitch == pytest.approx(-0.75 * DEG, abs=1e-12)
    assert s.valid
    assert pr.encode_tss1(12.34, 1.5 * DEG, -0.75 * DEG, "U", 0.5, 26 * 0.03835) == line


@pytest.mark.parametrize(("status", "ok_status", "valid"), [
    ("U", pr.TSS1_OK_STATUS, True), ("G", pr.TSS1_OK_STATUS, True),
    ("H", pr.TSS1_OK_STATUS, True), ("F", pr.TSS1_OK_STATUS, True),
    ("u", pr.TSS1_OK_STATUS, False), ("g", pr.TSS1_OK_STATUS, False),
    ("h", pr.TSS1_OK_STATUS, False), ("f", pr.TSS1_OK_STATUS, False),
    ("X", pr.TSS1_OK_STATUS, False),  # unknown code: unusable
    ("H", "F", False),  # NovAtel SPAN: H = INS not aligned
])
def test_tss1_status_decides_usability(status: str, ok_status: str, valid: bool) -> None:
    s = pr.decode_tss1(f":000000  0100{status} 0000  0000\r\n".encode(), ok_status)
    assert isinstance(s, pr.MRUSample)
    assert s.valid is valid and s.status == status


@pytest.mark.parametrize("line", [
    b"", b"\r\n", b":00FFCA -0003F-0325  0319\r\n\r\n", b"00FFCA -0003F-0325  0319\r\n",
    b":00FFCA -0003F-0325 0319\r\n",  # one space short
    b":00FFCG -0003F-0325  0319\r\n",  # G is not hex
    b":00FFCA -00A3F-0325  0319\r\n",  # A is not a digit
    b":00FFCA *0003F-0325  0319\r\n",  # bad sign
    b":00FFCA -0003F-0325  0319\r", b":00FFCA -0003#-0325  0319\r\n",
    b"\xff" * 27,
])
def test_tss1_malformed(line: bytes) -> None:
    assert isinstance(pr.decode_tss1(line), pr.Malformed)


def test_tss1_line_endings_are_tolerated() -> None:
    for end in (b"", b"\n", b"\r\n"):
        assert isinstance(pr.decode_tss1(b":00FFCA -0003F-0325  0319" + end), pr.MRUSample)


@given(h=st.floats(-99.99, 99.99), r=st.floats(-1.7, 1.7), p=st.floats(-1.7, 1.7),
       a=st.floats(-20.0, 20.0))
def test_tss1_round_trip_within_resolution(h: float, r: float, p: float, a: float) -> None:
    s = pr.decode_tss1(pr.encode_tss1(h, r, p, "F", a))
    assert isinstance(s, pr.MRUSample)
    assert abs(s.heave - h) <= 0.005 + 1e-9  # half of 1 cm
    assert abs(s.roll - r) <= 0.005 * DEG + 1e-12
    assert abs(s.pitch - p) <= 0.005 * DEG + 1e-12
    assert abs(s.heave_accel - a) <= 0.0003125 + 1e-12


def test_tss1_saturates_at_its_range() -> None:
    s = pr.decode_tss1(pr.encode_tss1(250.0, -2.0, 0.0, "F", -50.0))
    assert s.heave == pytest.approx(99.99)
    assert s.roll == pytest.approx(-99.99 * DEG)
    assert s.heave_accel == pytest.approx(-0x8000 * 0.000625)


# --- stream tracking -----------------------------------------------------
def test_tracker_counts_gaps_duplicates_and_reordering() -> None:
    tr = StreamTracker(0.01, late_after=0.05)
    got = [tr.offer(s, 0.01 * s, 0.01 * s + 1e-3) for s in (0, 1, 2, 5, 5, 4, 6, 3, 3)]
    assert got == [Verdict.NEW] * 4 + [Verdict.DUPLICATE, Verdict.REORDERED, Verdict.NEW,
                                       Verdict.REORDERED, Verdict.DUPLICATE]
    st_ = tr.stats
    assert (st_.lost, st_.duplicated, st_.reordered, st_.used, st_.received) == (0, 2, 2, 5, 9)
    tr.offer(10, 0.10, 0.101)
    assert tr.stats.lost == 3  # 7, 8, 9


def test_tracker_late_by_delivery_delay_despite_clock_offset() -> None:
    tr = StreamTracker(0.01, late_after=0.05)
    offset = 1234.5  # receiver clock minus sender clock: irrelevant
    for s in range(20):
        assert tr.offer(s, 0.01 * s, 0.01 * s + offset + 0.002) == Verdict.NEW
    assert tr.offer(20, 0.20, 0.20 + offset + 0.08) == Verdict.LATE  # 78 ms slower
    assert tr.offer(21, 0.21, 0.21 + offset + 0.002) == Verdict.NEW
    assert tr.stats.late == 1 and tr.stats.lost == 0


def test_tracker_unusable_and_resync() -> None:
    tr = StreamTracker(0.01, late_after=0.05)
    assert tr.offer(1, None, 0.0, valid=False) == Verdict.UNUSABLE
    assert tr.offer(50_000, None, 0.01) == Verdict.NEW  # a jump: the sender restarted
    assert tr.offer(3, None, 0.02) == Verdict.NEW  # and again, back to small numbers
    assert tr.offer(2**32 - 5, None, 0.03) == Verdict.REORDERED  # 8 behind, modulo 2^32
    assert tr.stats.resyncs == 2 and tr.stats.unusable == 1


def test_tracker_sequence_wraps_around() -> None:
    tr = StreamTracker(0.01, late_after=0.05)
    for s in (2**32 - 2, 2**32 - 1, 0, 2):
        assert tr.offer(s, None, 0.0) == Verdict.NEW
    assert tr.stats.lost == 1


def test_tracker_without_sequence_numbers_counts_from_elapsed_time() -> None:
    tr = StreamTracker(0.01, late_after=0.05)
    # 0..4 on time, 4 sent twice, 5 arrives a period late with 6 (jitter, not a loss),
    # 7 and 8 lost, 9 on time
    arrivals = [0.0, 0.01, 0.02, 0.03, 0.04, 0.04, 0.06, 0.06, 0.09]
    payloads = [b"%d" % i for i in (0, 1, 2, 3, 4, 4, 5, 6, 9)]
    got = [tr.offer(None, None, t, True, p) for t, p in zip(arrivals, payloads, strict=True)]
    assert got == [Verdict.NEW] * 5 + [Verdict.DUPLICATE] + [Verdict.NEW] * 3
    assert tr.stats.lost == 2 and tr.stats.duplicated == 1


def test_tracker_without_sequence_numbers_reanchors() -> None:
    tr = StreamTracker(0.01, late_after=0.05, block=10)
    t = 0.0
    for i in range(100):  # a sender 0.1 % slow: no loss is invented
        t += 0.01001
        assert tr.offer(None, None, t, True, b"%d" % i) == Verdict.NEW
    assert tr.stats.lost == 0


# --- the safe stop and the bumpless return -------------------------------
def test_failsafe_holds_then_ramps_then_stops() -> None:
    u_last, u_hold = 0.4, -0.1
    assert failsafe_command(u_last, u_hold, 0.0, 0.2, 2.0) == u_last
    assert failsafe_command(u_last, u_hold, 0.2, 0.2, 2.0) == u_last
    assert failsafe_command(u_last, u_hold, 1.2, 0.2, 2.0) == pytest.approx(0.15, abs=1e-15)
    assert failsafe_command(u_last, u_hold, 2.2, 0.2, 2.0) == u_hold  # exactly
    assert failsafe_command(u_last, u_hold, 99.0, 0.2, 2.0) == u_hold
    assert failsafe_command(u_last, u_hold, 0.3, 0.2, 0.0) == u_hold


@given(u=st.floats(-1, 1), h=st.floats(-1, 1), age=st.floats(0, 10), hold=st.floats(0, 1),
       ramp=st.floats(0, 5))
def test_failsafe_stays_between_last_and_hold(u: float, h: float, age: float, hold: float,
                                              ramp: float) -> None:
    c = failsafe_command(u, h, age, hold, ramp)
    assert min(u, h) - 1e-15 <= c <= max(u, h) + 1e-15


def test_fading_offset_and_its_rate() -> None:
    y0, t0, dur = 0.7, 3.0, 10.0
    assert fading_offset(y0, t0, t0, dur) == (y0, 0.0)
    assert fading_offset(y0, t0 + dur, t0, dur) == (0.0, 0.0)
    h = 1e-6
    for t in (3.5, 6.0, 11.0):
        num = (fading_offset(y0, t + h, t0, dur)[0] - fading_offset(y0, t - h, t0, dur)[0]) / (
            2 * h)
        assert fading_offset(y0, t, t0, dur)[1] == pytest.approx(num, rel=1e-6)


def test_clip_command() -> None:
    assert clip_command(math.nan, -1.0, 1.0, 0.1) == (0.1, True)
    assert clip_command(2.0, -1.0, 1.0, 0.1) == (1.0, True)
    assert clip_command(0.5, -1.0, 1.0, 0.1) == (0.5, False)


def test_deadline_schedule_skips_after_an_overrun() -> None:
    sched = DeadlineSchedule(0.005, time.perf_counter() + 0.002)
    for i in range(6):
        sched.next()
        if i == 2:
            time.sleep(0.03)  # six periods of work in one
        sched.finish()
    assert sched.misses >= 1
    assert sched.skipped >= 4


# --- loopback runs -------------------------------------------------------
def _check_commands(res) -> None:
    """Every command sent was finite and within the controller's limits."""
    s, tr = res.summary, res.trace
    c = s.commands
    assert np.all(np.isfinite(tr.u))
    assert np.all((tr.u >= c["u_min"]) & (tr.u <= c["u_max"]))
    assert c["nonfinite_replaced"] == 0 or s.safety["controller_faults"] >= 1
    assert len(tr.u) == s.periods


@pytest.fixture(scope="module")
def fault_session():
    """4.5 s of pid-smith on S4 with drops, duplicates, corruption, reordering, lateness
    and a 1 s MRU outage at 2 s."""
    cfg = LiveConfig(train=1.0, duration=4.5, hold_time=0.2, ramp_time=0.5, retrain=0.5,
                     stop_ramp=0.3)
    faults = FaultConfig(drop=0.02, duplicate=0.03, malformed=0.03, reorder=0.02, late=0.02,
                         outage=(2.0, 1.0))
    return run_session("pid-smith", cfg, SimConfig(S4, faults=faults), mru_port=0,
                       winch_port=0, command_port=0), cfg


def test_faults_are_counted(fault_session) -> None:
    res, _ = fault_session
    s, sim = res.live.summary, res.simulator
    inj, mru = sim["mru_injected"], s.mru
    # the simulator goes on for a period or two after the loop stopped receiving
    assert inj["malformed"] - 2 <= mru["malformed"] <= inj["malformed"]
    assert inj["duplicated"] - 2 <= mru["duplicated"] <= inj["duplicated"]
    # a stall of the loop itself makes datagrams queued behind the newest look late too
    assert inj["late"] - 2 <= mru["late"] <= inj["late"] + s.skipped_periods
    assert 0 < mru["reordered"] <= inj["reordered"]  # one behind a drop looks new
    missing = inj["dropped"] + inj["malformed"] + inj["outage"] + sim["skipped_periods"]
    assert abs(mru["lost"] - missing) <= 3
    assert 100 - sim["skipped_periods"] <= inj["outage"] <= 100
    assert s.winch["malformed"] == 0 and s.winch["lost"] <= sim["skipped_periods"] + 1


def test_commands_finite_within_limits_and_clean_stop(fault_session) -> None:
    res, _ = fault_session
    s, sim = res.live.summary, res.simulator
    _check_commands(res.live)
    assert s.stop_reason == "duration"
    assert sim["commands"]["out_of_limit"] == 0 and sim["commands"]["malformed"] == 0
    assert sim["commands"]["final_received"]
    assert res.live.trace.mode[-1] == Mode.STOPPING
    assert res.live.trace.u[-1] == s.commands["u_hold"]
    assert s.engaged_at_s is not None and s.safety["controller_faults"] == 0
    lat = sim["loop_latency_ms"]
    assert lat["median"] == pytest.approx(10.0)  # one period, as the drive's dead time assumes


def test_outage_holds_ramps_to_u_hold_retrains_and_resumes(fault_session) -> None:
    res, cfg = fault_session
    tr, s = res.live.trace, res.live.summary
    u_hold = s.commands["u_hold"]
    # the loop's periods run half a period after the simulator's: outage [2, 3) s there
    t = tr.t + 0.5 * cfg.period
    w = (t > 2.0) & (t < 3.0 + 0.5 * cfg.retrain)
    modes = tr.mode[w]
    u = tr.u[w]
    first = {m: int(np.argmax(modes == m)) for m in (Mode.HOLD, Mode.RAMP, Mode.SAFE)}
    assert all((modes == m).any() for m in first)
    assert first[Mode.HOLD] < first[Mode.RAMP] < first[Mode.SAFE]
    hold = modes == Mode.HOLD
    held = u[hold]
    assert np.all(held == held[0])  # the last command, held
    i_last_engaged = np.flatnonzero(w)[0] + first[Mode.HOLD] - 1
    assert tr.mode[i_last_engaged] == Mode.ENGAGED and held[0] == tr.u[i_last_engaged]
    ramp = u[modes == Mode.RAMP]
    d = np.diff(np.concatenate([[held[0]], ramp, [u_hold]]))
    assert np.all(d * np.sign(u_hold - held[0]) >= -1e-15)  # monotone towards u_hold
    assert np.all(u[modes == Mode.SAFE] == u_hold)
    t_hold = t[w][first[Mode.HOLD]]
    t_safe = t[w][first[Mode.SAFE]]
    # held until hold_time after the last sample, safe after hold_time + ramp_time
    assert t_hold - 2.0 <= cfg.stale_after + 2 * cfg.period
    assert t_safe - 2.0 == pytest.approx(cfg.hold_time + cfg.ramp_time, abs=3 * cfg.period)
    # a fresh controller trained on fresh data from the end of the outage, at u_hold
    retrain = np.flatnonzero(tr.mode == Mode.RETRAIN)
    assert retrain.size and s.safety["retrains"] >= 1
    assert t[retrain[0]] - 3.0 < 3 * cfg.period
    assert np.all(tr.u[retrain] == u_hold)
    # then engaged again, bumplessly
    after = np.flatnonzero((t > 3.0) & (tr.mode == Mode.ENGAGED))
    assert after.size and s.safety["resumes"] >= 1
    i = after[0]
    assert tr.mode[i - 1] == Mode.ENGAGING and tr.mode[retrain[-1] + 1] == Mode.ENGAGING
    assert t[i] - 3.0 >= cfg.retrain
    assert abs(tr.u[i] - u_hold) < 0.01 * (s.commands["u_max"] - s.commands["u_min"])


def test_tss1_session_with_bad_status() -> None:
    cfg = LiveConfig(fmt="tss1", train=2.0, duration=3.0, stop_ramp=0.2)
    faults = FaultConfig(drop=0.02, malformed=0.03, bad_status=0.05)
    res = run_session("pid-smith-ar", cfg, SimConfig(S4, fmt="tss1", faults=faults),
                      mru_port=0, winch_port=0, command_port=0)
    s, inj = res.live.summary, res.simulator["mru_injected"]
    _check_commands(res.live)
    assert s.engaged_at_s is not None and s.safety["controller_faults"] == 0
    assert inj["malformed"] - 2 <= s.mru["malformed"] <= inj["malformed"]
    assert inj["bad_status"] - 2 <= s.mru["unusable"] <= inj["bad_status"]
    # no sequence numbers: losses seen as arrival gaps (one may hide in jitter)
    missing = inj["dropped"] + inj["malformed"]
    assert missing - 3 - s.skipped_periods <= s.mru["lost"] <= missing + 3
    assert s.mru_age_ms.count == 0  # TSS1 has no timestamp
    assert res.simulator["commands"]["out_of_limit"] == 0


class _Flaky:
    """A controller that overshoots its limits, then returns NaN."""

    u_hold, u_min, u_max = -0.1, -1.0, 0.8
    ramp = 10.0

    def __init__(self, bad_after: int) -> None:
        self.n = 0
        self.bad_after = bad_after

    def observe(self, z_meas: float) -> None:
        pass

    def engage(self, t: float, u_now: float) -> None:
        pass

    def disengage(self, t: float) -> None:
        pass

    def step(self, t: float, z_meas: float, y: float, v: float) -> float:
        self.n += 1
        return 5.0 if self.n < self.bad_after else math.nan


def test_controller_fault_never_sends_nan_and_stops_safely() -> None:
    cfg = LiveConfig(train=0.2, duration=1.5, ramp_time=0.3, stop_ramp=0.2)
    res, rep = _loop_with_thread_simulator(_Flaky(30), cfg)
    s, tr = res.summary, res.trace
    _check_commands(res)
    assert s.safety["controller_faults"] == 1 and "non-finite" in s.safety["fault_reason"]
    assert s.commands["nonfinite_replaced"] == 1 and s.commands["clipped"] >= 28
    i_fault = int(np.argmax(tr.mode == Mode.FAULT))
    assert tr.mode[i_fault] == Mode.FAULT
    assert not (tr.mode[i_fault:] == Mode.ENGAGED).any()  # a fault is final
    assert tr.u[-1] == _Flaky.u_hold
    assert rep["commands"]["out_of_limit"] == 0


class _Steady(_Flaky):
    """A well-behaved controller: a small constant command."""

    def step(self, t: float, z_meas: float, y: float, v: float) -> float:
        return 0.05


def _loop_with_thread_simulator(ctrl, cfg: LiveConfig, during=None):
    """Run ``ctrl`` against a :class:`Simulator` in a thread; ``during(runtime)`` in another."""
    with open_sockets("127.0.0.1", 0, 0, 1) as socks:
        sim = Simulator(SimConfig(S4, duration=(cfg.duration or 5.0) + 3.0), socks.mru_addr,
                        socks.winch_addr)
        socks.command_addr = ("127.0.0.1", sim.command_port)
        rt = LiveRuntime(ctrl, cfg, socks, name=type(ctrl).__name__)
        t0 = time.perf_counter() + 0.05
        done = threading.Event()
        th = threading.Thread(target=sim.run, args=(t0, done.is_set))
        th.start()
        helper = None
        if during is not None:
            helper = threading.Thread(target=during, args=(rt,))
            helper.start()
        try:
            res = rt.run(t0 + 0.005)
        finally:
            time.sleep(0.03)  # let the simulator read the final command
            done.set()
            th.join(5.0)
            if helper is not None:
                helper.join(5.0)
            sim.close()
    return res, sim.report()


def test_sigint_stops_cleanly_with_a_ramp_and_a_final_command() -> None:
    import os
    import signal

    def interrupt(rt: LiveRuntime) -> None:
        deadline = time.monotonic() + 10.0
        while signal.getsignal(signal.SIGINT) != rt._on_signal:  # the loop's handler is in
            if time.monotonic() > deadline:
                return
            time.sleep(0.01)
        time.sleep(0.6)
        os.kill(os.getpid(), signal.SIGINT)

    cfg = LiveConfig(train=0.2, duration=None, stop_ramp=0.3)
    before = signal.getsignal(signal.SIGINT)
    res, rep = _loop_with_thread_simulator(_Steady(0), cfg, interrupt)
    s, tr = res.summary, res.trace
    assert s.stop_reason == "interrupt"
    assert signal.getsignal(signal.SIGINT) == before  # the caller's handler is back
    stop = tr.mode == Mode.STOPPING
    stopping, t_stop = tr.u[stop], tr.t[stop]
    assert t_stop[-1] - t_stop[0] >= cfg.stop_ramp - 1e-9  # ramped over stop_ramp, not stepped
    assert stopping[-1] == _Steady.u_hold and np.all(np.diff(stopping) <= 1e-15)
    assert rep["commands"]["final_received"] and rep["commands"]["out_of_limit"] == 0


def test_simulated_sea_is_the_benchmark_sea() -> None:
    from heavecomp.live.simulator import _Sea
    from heavecomp.simulation.signals import tip_motion

    m = tip_motion(S4.sea, S4.seed, S4.dt, 300, S4.noise_std, 0.5, None)
    sea = _Sea(S4)
    parts = [sea.chunk(k0, 100) for k0 in (0, 100, 200)]
    for key in ("z", "vz", "az"):
        got = np.concatenate([p[key][:100] for p in parts])
        np.testing.assert_allclose(got, getattr(m, key), rtol=0, atol=1e-12)
    got = np.concatenate([p["z_meas"] for p in parts])  # the same noise stream, chunk by chunk
    np.testing.assert_allclose(got, m.z_meas, rtol=0, atol=1e-12)


# --- command line --------------------------------------------------------
def test_cli_simulate_reports_timing(capsys) -> None:
    """``heavecomp live --simulate --duration 3``, as a user runs it.

    With the paper's controller and 2 s of training, so that it engages within the
    3 s (``recommended``, the default, needs 10 s or more and 5-10 s more start-up
    for its robust tuning).
    """
    from heavecomp.live.cli import _print_summary

    r = subprocess.run(
        [sys.executable, "-m", "heavecomp.live", "--simulate", "--duration", "3", "--json",
         "--controller", "pid-smith-ar", "--train", "2", "--ramp-time", "0.5",
         "--mru-port", "0", "--winch-port", "0", "--command-port", "0"],
        capture_output=True, text=True, timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    out = json.loads(r.stdout)
    assert isinstance(out["deadline_misses"], int) and out["deadline_misses"] >= 0
    for key in ("median", "p99", "max"):
        assert out["jitter_us"][key] >= 0.0
    assert out["periods"] >= 290 and out["controller"] == "pid-smith-ar"
    assert out["stop_reason"] == "duration" and out["engaged_at_s"] is not None
    assert out["simulator"]["commands"]["final_received"]
    assert out["simulator"]["commands"]["out_of_limit"] == 0
    assert out["simulator"]["note"]  # 1 s of compensation: no accuracy figure, and why
    _print_summary(out)  # the human table of the same run
    table = capsys.readouterr().out
    assert "deadline misses" in table and "jitter" in table and "step() time" in table


@pytest.mark.parametrize(("args", "needle"), [
    (["--mru-port", "70000"], "--mru-port"),
    (["--winch-port", "-1"], "--winch-port"),
    (["--mru-port", "6000", "--winch-port", "6000"], "must differ"),
    (["--controller", "oracle"], "controller"),
    (["--controller", "recommended", "--train", "2"], "--train"),
    (["--simulate", "--drop", "1.5"], "drop"),
    (["--simulate", "--outage", "-1", "2"], "outage"),
    (["--drop", "0.1"], "--simulate"),
    (["--simulate", "--sea", "S9"], "--sea"),
    (["--simulate", "--hs", "-2"], "--hs"),
    (["--host", "no.such.host.invalid"], "--host"),
    (["--command-port", "0"], "--command-port"),
    (["--duration", "0"], "duration"),
    (["--hold-time", "0.001"], "--hold-time"),
    (["--controller", "pid-smith-ar", "--train", "5", "--retrain", "1"], "--retrain"),
])
def test_cli_bad_input_one_line_exit_2(args: list[str], needle: str, capsys) -> None:
    from heavecomp.live.cli import main

    rc = main(["--duration", "1", *args] if "--duration" not in args else args)
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2, err
    assert len(lines) == 1 and needle in lines[0], err


def test_cli_port_in_use_exit_2(capsys) -> None:
    from heavecomp.live.cli import main

    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    busy.bind(("127.0.0.1", 0))
    try:
        port = busy.getsockname()[1]
        rc = main(["--duration", "1", "--controller", "pid", "--train", "0",
                   "--mru-port", str(port), "--winch-port", "0"])
    finally:
        busy.close()
    err = capsys.readouterr().err
    assert rc == 2 and "cannot bind the MRU port" in err and len(err.strip().splitlines()) == 1


def test_live_config_validation() -> None:
    with pytest.raises(HeavecompInputError, match="format"):
        LiveConfig(fmt="nmea")
    with pytest.raises(HeavecompInputError, match="hold_time"):
        LiveConfig(hold_time=0.01)
    with pytest.raises(HeavecompInputError, match="fault rates"):
        FaultConfig(drop=0.6, malformed=0.6)


def test_live_replays_a_measured_record(tmp_path) -> None:
    # `live --simulate --motion FILE`: the simulator sends the record (resampled to 100 Hz)
    # as the MRU's heave; 24 s of a synthetic S4 record at 2.5 Hz, 6 s of training, the
    # accuracy taken after the 10 s fade-in (the CLI measured Pc 95.9 % on 40 s)
    from heavecomp.simulation.signals import tip_motion

    m = tip_motion(S4.sea, 0, 0.01, 2401, 0.0, 0.5, None)
    path = tmp_path / "rec.csv"
    np.savetxt(path, np.column_stack([np.arange(0, 2401, 40) * 0.01, m.z[::40]]),
               delimiter=",", header="time,heave", comments="")
    cfg = LiveConfig(train=6.0, duration=23.5, stop_ramp=0.3)
    sim = SimConfig(S4, record=(str(path), "time", "heave", "tip", 1.0), metric_after=10.5,
                    min_window=3.0)
    res = run_session("pid-smith-ar", cfg, sim, mru_port=0, winch_port=0, command_port=0)
    _check_commands(res.live)
    out = res.simulator
    assert out["motion_file"] == str(path) and "hs_m" not in out
    assert out["accuracy_pct"] > 80.0, out["accuracy_pct"]  # it compensates the record


@pytest.mark.parametrize("heave", [1e3, 1e100])
def test_one_absurd_heave_datagram_does_not_turn_compensation_off(heave: float) -> None:
    # issue 11: one valid-CRC datagram with the next sequence number and heave 1e3 m gave
    # ~12 s of full-limit commands and then u_hold for good, flagged ENGAGED, unlogged
    cfg = LiveConfig(train=4.0, duration=8.0, hold_time=0.2, ramp_time=0.5, retrain=4.0,
                     stop_ramp=0.3)
    res = run_session("recommended", cfg, SimConfig(S4, faults=FaultConfig(spike=(5.5, heave))),
                      mru_port=0, winch_port=0, command_port=0)
    s, sim = res.live.summary, res.simulator
    assert sim["mru_injected"]["spike"] == 1
    assert s.safety["implausible_mru"] == 1 and s.safety["controller_faults"] == 0
    _check_commands(res.live)
    tr = res.live.trace
    after = (tr.t > 6.0) & (tr.t < 7.5)
    u = tr.u[after]
    # still compensating: the commands move with the sea, not parked at u_hold or a limit
    assert np.std(u) > 1e-3
    assert np.all((u > s.commands["u_min"]) & (u < s.commands["u_max"]))
