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
from _forked import Forked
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
    assert tr.offer(50_000, None, 0.01) == Verdict.STRAY  # a jump, not followed
    assert tr.offer(3, None, 0.02) == Verdict.NEW  # the old numbering goes on
    assert tr.offer(2**32 - 5, None, 0.03) == Verdict.REORDERED  # 8 behind, modulo 2^32
    assert tr.offer(70_000, None, 0.04) == Verdict.STRAY
    assert tr.offer(70_001, None, 0.05) == Verdict.NEW  # followed: the sender jumped
    assert tr.offer(70_002, None, 0.06) == Verdict.NEW
    assert (tr.stats.resyncs, tr.stats.stray, tr.stats.unusable) == (1, 1, 1)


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


def _stream(tr: StreamTracker, seqs, t0: float = 0.0, stamps=None):
    """Offer ``seqs`` one period apart from ``t0``; the verdicts."""
    out = []
    for i, q in enumerate(seqs):
        t = t0 + 0.01 * i
        out.append(tr.offer(q, None if stamps is None else stamps[i], t))
    return out


def test_tracker_sequence_restart_is_a_resync_and_lost_never_negative() -> None:
    # an MRU that reboots: 0..1499, then 0, 1, 2, ... (issue 11: -1024 lost, SAFE)
    tr = StreamTracker(0.01, late_after=0.05)
    seqs = list(range(1500)) + list(range(300))
    got = _stream(tr, seqs)
    assert got.count(Verdict.NEW) == 1799  # every sample used but the first after it
    assert got[1500] == Verdict.STRAY and got[1501] == Verdict.NEW
    assert tr.stats.resyncs == 1 and tr.stats.lost == 0 and tr.stats.reordered == 0
    assert tr.stats.stray == 0
    # a number from before the restart is a stray, and takes back nothing
    assert tr.offer(1499 - 1, None, 18.0) == Verdict.STRAY and tr.stats.lost == 0
    assert min(tr.stats.as_dict().values()) >= 0


def test_tracker_sequence_jump_and_wild_number() -> None:
    tr = StreamTracker(0.01, late_after=0.05)
    seqs = list(range(100)) + [5100 + i for i in range(100)]  # a jump of +5000, kept
    assert _stream(tr, seqs).count(Verdict.NEW) == 199
    assert (tr.stats.resyncs, tr.stats.lost, tr.stats.stray) == (1, 0, 0)
    tr = StreamTracker(0.01, late_after=0.05)
    seqs = list(range(100)) + [123_456] + list(range(101, 200))  # one wild number
    assert _stream(tr, seqs).count(Verdict.NEW) == 199
    assert (tr.stats.resyncs, tr.stats.lost, tr.stats.stray) == (0, 1, 1)  # 100 replaced


def test_tracker_gap_as_long_as_the_silence_is_a_loss() -> None:
    # 200 numbers missing over 2 s of silence: lost, not a resync (within N = 50 of the
    # number the elapsed time predicts)
    tr = StreamTracker(0.01, late_after=0.05)
    for q in range(10):
        tr.offer(q, None, 0.01 * q)
    assert tr.offer(210, None, 2.1) == Verdict.NEW
    assert (tr.stats.lost, tr.stats.resyncs) == (200, 0)
    # but 200 numbers skipped in one period is a jump
    assert tr.offer(411, None, 2.11) == Verdict.STRAY
    assert tr.offer(412, None, 2.12) == Verdict.NEW
    assert (tr.stats.lost, tr.stats.resyncs) == (200, 1)


def test_tracker_future_stamp_is_not_trusted_and_costs_nothing() -> None:
    tr = StreamTracker(0.01, late_after=0.05)
    offset = 4321.0  # the two clocks differ: irrelevant
    stamps = [0.01 * i - offset for i in range(300)]
    stamps[100] += 1e6  # one stamp 1e6 s ahead
    got = _stream(tr, range(300), stamps=stamps)
    assert got == [Verdict.NEW] * 300  # nothing late after it (issue 11: SAFE)
    assert tr.stats.future_stamp == 1 and tr.stats.late == 0 and tr.stats.clock_resyncs == 0


def test_tracker_sender_clock_jump_is_re_anchored() -> None:
    tr = StreamTracker(0.01, late_after=0.05)
    stamps = [0.01 * i for i in range(100)] + [0.01 * i - 50.0 for i in range(100, 200)]
    got = _stream(tr, range(200), stamps=stamps)  # the sender's clock 50 s back
    assert got[:100] == [Verdict.NEW] * 100
    assert got[100:109] == [Verdict.LATE] * 9 and got[109:] == [Verdict.NEW] * 91
    assert tr.stats.clock_resyncs == 1 and tr.stats.late == 9
    tr = StreamTracker(0.01, late_after=0.05)
    stamps = [0.01 * i for i in range(100)] + [0.01 * i + 50.0 for i in range(100, 200)]
    assert _stream(tr, range(200), stamps=stamps) == [Verdict.NEW] * 200  # 50 s ahead
    assert tr.stats.future_stamp == 9 and tr.stats.clock_resyncs == 1
    # a reboot restarts numbers and clock together: one resync, nothing late
    tr = StreamTracker(0.01, late_after=0.05)
    seqs = list(range(100)) + list(range(100))
    stamps = [1000.0 + 0.01 * i for i in range(100)] + [0.01 * i for i in range(100)]
    got = _stream(tr, seqs, stamps=stamps)
    assert got == [Verdict.NEW] * 100 + [Verdict.STRAY] + [Verdict.NEW] * 99
    assert (tr.stats.resyncs, tr.stats.late, tr.stats.future_stamp) == (1, 0, 0)


def test_winch_gate_range_jump_frozen_and_resync() -> None:
    from heavecomp.live.safety import WinchGate

    g = WinchGate(y_max=3.5, v_max=1.5, period=0.01, margin=0.02, resync=10)
    t = 0.0
    assert g.check(0.1, 0.5, t)
    assert not g.check(1e3, 0.5, 0.01)  # beyond the stroke
    assert not g.check(math.inf, 0.5, 0.02)
    # a jump of 0.5 m in a period: refused 10 times, then the winch really is there
    ok = [g.check(0.6 + 1e-4 * i, 0.5, 0.03 + 0.01 * i) for i in range(12)]
    assert ok == [False] * 10 + [True] * 2
    # up to v_max x elapsed + margin is a move, not a jump
    assert g.check(0.6011 + 1.5 * 0.02, 0.5, 0.16)
    # frozen: a moving winch repeating its sample (0.5 m/s: 5 mm a period, > 1 mm)
    assert not g.check(0.6011 + 1.5 * 0.02, 0.5, 0.17)
    assert g.check(0.64, 0.0, 0.18) and g.check(0.64, 0.0, 0.19)  # at rest: repeats are fine
    # slow: 0.03 m/s is 0.3 mm a period: the fourth repeat implies 1.2 mm
    assert [g.check(0.65, 0.03, 0.2 + 0.01 * i) for i in range(6)] == [True] * 4 + [False] * 2
    # very slow (1e-4 m/s), but a speed signal without noise: frozen after 10 repeats
    assert [g.check(0.66, 1e-4, 0.3 + 0.01 * i) for i in range(12)] == [True] * 10 + [False] * 2
    assert g.refused == 17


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


def _fault_job():
    """4.5 s of pid-smith on S4 with drops, duplicates, corruption, reordering, lateness
    and a 1 s MRU outage at 2 s."""
    cfg = LiveConfig(train=1.0, duration=4.5, hold_time=0.2, ramp_time=0.5, retrain=0.5,
                     stop_ramp=0.3)
    faults = FaultConfig(drop=0.02, duplicate=0.03, malformed=0.03, reorder=0.02, late=0.02,
                         outage=(2.0, 1.0))
    return run_session("pid-smith", cfg, SimConfig(S4, faults=faults), mru_port=0,
                       winch_port=0, command_port=0), cfg


@pytest.fixture(scope="module")
def sessions(tmp_path_factory):
    """The loopback sessions of this file, started together, three at a time, each in a
    child forked from the test process (a session waits on the clock, using about a
    third of a core); each test takes its own session's result (:class:`Forked`)."""
    from heavecomp.live.runtime import make_controller, warm_up

    warm_up(make_controller("pid-smith", "displacement"), seconds=3.0)
    # a throwaway session first, here: whatever a session compiles (with a cold numba
    # cache) is then compiled once, not by three children at a time during their training
    run_session("pid-smith-ar", LiveConfig(train=0.5, duration=1.5, stop_ramp=0.2),
                SimConfig(S4), mru_port=0, winch_port=0, command_port=0)
    path = tmp_path_factory.mktemp("replay") / "rec.csv"
    jobs = Forked({"faults": (_fault_job, (), {}), "replay": (_replay_job, (path,), {}),
                   "tss1": (_tss1_job, (), {}), "mru_faults": (_mru_faults_job, (), {}),
                   "training_gap": (_training_gap_job, (), {}),
                   "winch": (_winch_job, (), {})}, width=3)
    # every session ends here, before any test goes on: no child runs beside the
    # timing-sensitive loops of the other tests
    return jobs.get_all()


@pytest.fixture(scope="module")
def fault_session(sessions):
    return sessions.get("faults")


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
    # the outage's HOLD is the run of HOLD periods just before the first RAMP (a stall
    # of a loaded machine may give a short HOLD before it, which resumes)
    i = first[Mode.RAMP]
    while i > 0 and modes[i - 1] == Mode.HOLD:
        i -= 1
    first[Mode.HOLD] = i
    assert first[Mode.HOLD] < first[Mode.RAMP] < first[Mode.SAFE]
    hold = np.zeros(modes.size, dtype=bool)
    hold[first[Mode.HOLD]:first[Mode.RAMP]] = True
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
    stall = s.skipped_periods * cfg.period  # a loaded machine's stalls delay the periods
    assert t_hold - 2.0 <= cfg.stale_after + 2 * cfg.period + stall
    assert t_safe - 2.0 == pytest.approx(cfg.hold_time + cfg.ramp_time, abs=3 * cfg.period)
    # a fresh controller trained on fresh data from the end of the outage, at u_hold
    retrain = np.flatnonzero(tr.mode == Mode.RETRAIN)
    assert retrain.size and s.safety["retrains"] >= 1
    assert t[retrain[0]] - 3.0 < 3 * cfg.period + stall
    assert np.all(tr.u[retrain] == u_hold)
    # then engaged again, bumplessly
    after = np.flatnonzero((t > 3.0) & (tr.mode == Mode.ENGAGED))
    assert after.size and s.safety["resumes"] >= 1
    i = after[0]
    assert tr.mode[i - 1] == Mode.ENGAGING and tr.mode[retrain[-1] + 1] == Mode.ENGAGING
    assert t[i] - 3.0 >= cfg.retrain
    assert abs(tr.u[i] - u_hold) < 0.01 * (s.commands["u_max"] - s.commands["u_min"])


def _tss1_job():
    cfg = LiveConfig(fmt="tss1", train=2.0, duration=3.0, stop_ramp=0.2)
    faults = FaultConfig(drop=0.02, malformed=0.03, bad_status=0.05)
    return run_session("pid-smith-ar", cfg, SimConfig(S4, fmt="tss1", faults=faults),
                       mru_port=0, winch_port=0, command_port=0)


def test_tss1_session_with_bad_status(sessions) -> None:
    res = sessions.get("tss1")
    s, inj = res.live.summary, res.simulator["mru_injected"]
    _check_commands(res.live)
    assert s.engaged_at_s is not None and s.safety["controller_faults"] == 0
    assert inj["malformed"] - 2 <= s.mru["malformed"] <= inj["malformed"]
    assert inj["bad_status"] - 2 <= s.mru["unusable"] <= inj["bad_status"]
    # no sequence numbers: losses seen as arrival gaps (one may hide in jitter); a stall
    # of either loop skips periods: the simulator sends nothing in its skipped ones (seen
    # as lost), and a stalled receiver sees a gap before the queued datagrams
    missing = inj["dropped"] + inj["malformed"]
    skipped = s.skipped_periods + res.simulator["skipped_periods"]
    assert missing - 3 - skipped <= s.mru["lost"] <= missing + 3 + skipped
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


def _loop_with_thread_simulator(ctrl, cfg: LiveConfig, during=None, factory=None,
                                sources: bool = False, faults: FaultConfig | None = None):
    """Run ``ctrl`` against a :class:`Simulator` in a thread; ``during(runtime)`` in another.

    ``sources``: accept datagrams only from the simulator's socket (--mru-source and
    --winch-source).
    """
    from dataclasses import replace

    with open_sockets("127.0.0.1", 0, 0, 1) as socks:
        sim = Simulator(SimConfig(S4, duration=(cfg.duration or 5.0) + 3.0,
                                  faults=faults or FaultConfig()), socks.mru_addr,
                        socks.winch_addr)
        socks.command_addr = ("127.0.0.1", sim.command_port)
        if sources:
            src = ("127.0.0.1", sim.command_port)
            cfg = replace(cfg, mru_source=src, winch_source=src)
        rt = LiveRuntime(ctrl, cfg, socks, name=type(ctrl).__name__, factory=factory)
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

    m = tip_motion(S4.sea, S4.seed, S4.system.dt, 300, S4.system.mru.noise_std, 0.5, None)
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
    (["--host", ""], "--host"),  # '' would silently bind every interface
    (["--host", "localhost"], "--host"),
    (["--mru-source", "somewhere"], "--mru-source"),
    (["--mru-source", ""], "--mru-source"),
    (["--winch-source", "127.0.0.1:99999"], "--winch-source"),
    (["--winch-source", "127.0.0.1:x"], "--winch-source"),
    (["--simulate", "--winch-fault", "melt", "1", "1"], "--winch-fault"),
    (["--simulate", "--winch-fault", "spike", "1", "x"], "--winch-fault"),
    (["--winch-fault", "bias", "1", "1"], "--simulate"),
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


def test_cli_host_and_sources() -> None:
    from heavecomp.live.cli import _host, _source

    assert _host("0.0.0.0") == "0.0.0.0"  # all interfaces: only when written
    assert _host(" 127.0.0.1 ") == "127.0.0.1"
    assert _source("--mru-source", "192.168.1.20:5000") == ("192.168.1.20", 5000)
    assert _source("--mru-source", "10.0.0.7") == ("10.0.0.7", None)
    with pytest.raises(HeavecompInputError, match="--host"):
        _host("")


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


def _replay_job(path):
    # `live --simulate --motion FILE`: the simulator sends the record (resampled to 100 Hz)
    # as the MRU's heave; 16 s of a synthetic S4 record at 2.5 Hz, 4 s of training, the
    # accuracy taken after a 2 s fade-in (the CLI measured Pc 95.9 % on 40 s; with a cold
    # numba cache the engagement comes up to 1 s later: the window stays >= 3 s)
    from heavecomp.controllers import controller_config
    from heavecomp.simulation.signals import tip_motion

    m = tip_motion(S4.sea, 0, 0.01, 1601, 0.0, 0.5, None)
    np.savetxt(path, np.column_stack([np.arange(0, 1601, 40) * 0.01, m.z[::40]]),
               delimiter=",", header="time,heave", comments="")
    from heavecomp.io import read_record
    from heavecomp.live.simulator import RecordMotion
    from heavecomp.simulation.measured import record_motion

    mm = record_motion(read_record(path, "time", "heave"), 0.01, S4.system.mru.noise_std, 0.5, 0)
    mo = mm.motion
    record = RecordMotion(str(path), mo.z, mo.vz, mo.az, mo.z_meas, mm.duration)
    cfg = LiveConfig(train=4.0, duration=14.5, stop_ramp=0.3)
    sim = SimConfig(S4, record=record, metric_after=3.0, min_window=3.0)
    spec = controller_config("pid-smith-ar").with_(ramp=2.0)
    return run_session(spec, cfg, sim, mru_port=0, winch_port=0, command_port=0), str(path)


def test_live_replays_a_measured_record(sessions) -> None:
    res, path = sessions.get("replay")
    _check_commands(res.live)
    out = res.simulator
    assert out["motion_file"] == path and "hs_m" not in out
    assert out["accuracy_pct"] > 80.0, out["accuracy_pct"]  # it compensates the record


# --- issue 11: resynchronisation, gaps, foreign senders, faults (loopback) ------------
#: the loopback sessions below: pid-smith-ar (an AR reference, 2 s of training), S4
ISSUE11 = LiveConfig(train=2.0, duration=6.0, hold_time=0.2, ramp_time=0.5, retrain=2.0,
                     stop_ramp=0.3)


def _session(faults: FaultConfig | None = None, cfg: LiveConfig = ISSUE11,
             controller: str = "pid-smith-ar"):
    return run_session(controller, cfg, SimConfig(S4, faults=faults or FaultConfig()),
                       mru_port=0, winch_port=0, command_port=0)


def _peak(res, t_from: float, t_to: float) -> float:
    """Largest |u - u_hold| over ENGAGED periods in [t_from, t_to) after engaging [-]."""
    tr, s = res.live.trace, res.live.summary
    t = tr.t - s.engaged_at_s
    w = (t >= t_from) & (t < t_to)
    # (a stall of a loaded machine may hold a period or two, and skips periods)
    assert np.mean(tr.mode[w] == Mode.ENGAGED) > 0.9, "not engaged for most of the window"
    w &= tr.mode == Mode.ENGAGED
    return float(np.max(np.abs(tr.u[w] - s.commands["u_hold"])))


def _counters_nonnegative(res) -> None:
    s = res.live.summary
    for what in (s.mru, s.winch):
        assert min(what.values()) >= 0, what
    assert min(v for v in s.safety.values() if isinstance(v, int)) >= 0


def _mru_faults_job():
    """pid-smith-ar on S4 with an MRU that reboots (numbers and clock back to 0) at
    2.6 s, jumps its numbering by +5000 at 3.0 s, sends one time stamp 1e6 s ahead at
    5.0 s, and one datagram each of heave 1e3, 1e6 and 1e300 m at 3.5, 4.0 and 4.5 s
    (valid CRC, the next sequence number)."""
    faults = FaultConfig(seq_restart=2.6, seq_jump=(3.0, 5000), future_stamp=(5.0, 1e6),
                         spikes=((3.5, 1e3), (4.0, 1e6), (4.5, 1e300)))
    return _session(faults)


@pytest.fixture(scope="module")
def mru_faults_session(sessions):
    return sessions.get("mru_faults")


def test_mru_restart_jump_and_future_stamp_resynchronise(mru_faults_session) -> None:
    # issue 11: an MRU that reboots, a jump of +5000 and one time stamp 1e6 s ahead each
    # gave HOLD -> RAMP -> SAFE, and lost went negative (-1024)
    res = mru_faults_session
    s, tr, inj = res.live.summary, res.live.trace, res.simulator["mru_injected"]
    assert (inj["seq_restart"], inj["seq_jump"], inj["future_stamp"]) == (1, 1, 1)
    _check_commands(res.live)
    _counters_nonnegative(res)
    assert s.mru["resyncs"] == 2 and s.mru["future_stamp"] == 1 and s.mru["stray"] == 0
    # a stall of either loop (a shared CI machine) delays queued datagrams: late, lost
    skipped = s.skipped_periods + res.simulator["skipped_periods"]
    assert s.mru["late"] <= skipped + 2 and s.mru["lost"] <= skipped + 3
    # compensation never stopped: no ramp, no safe stop, no retraining; each resync costs
    # one sample (10 ms), so the loop is ENGAGED within 1 s (at most a stall's HOLD)
    assert s.safety["ramp"] == s.safety["safe"] == s.safety["retrains"] == 0
    t = tr.t + 0.005  # the loop runs half a period after the simulator
    w = (t > s.engaged_at_s + 0.1) & (tr.mode != Mode.STOPPING)
    assert np.all(np.isin(tr.mode[w], (Mode.ENGAGED, Mode.HOLD)))
    # (a HOLD means the simulator stalled for 35 ms: a loaded machine; never longer than
    # hold_time, as no ramp and no retraining happened)
    for t_fault in (2.6, 3.0, 5.0):
        near = (t > t_fault) & (t < t_fault + 1.0)
        assert np.max(tr.mru_age[near]) < ISSUE11.hold_time
        late = (t > t_fault + 0.5) & (t < t_fault + 1.0)
        assert np.any(tr.mode[late] == Mode.ENGAGED)


def test_absurd_heave_datagrams_do_not_turn_compensation_off(mru_faults_session) -> None:
    # issue 11: one valid-CRC datagram with the next sequence number and heave 1e3 m gave
    # ~12 s of full-limit commands and then u_hold for good, flagged ENGAGED, unlogged
    res = mru_faults_session
    s, sim, tr = res.live.summary, res.simulator, res.live.trace
    assert sim["mru_injected"]["spike"] == 3
    # the three refused by the gate, or (a stall of a loaded machine) delivered late and not
    # used at all; a stall may add a refused jump or two
    assert s.safety["implausible_mru"] >= 3 - s.mru["late"]
    assert s.safety["controller_faults"] == 0, s.safety["fault_reason"]
    _check_commands(res.live)
    # no saturation: the commands after the spikes stay within those before them (the
    # clean part of the run, 0.2-1.4 s after engaging) plus 5 % of the spool range (the
    # fade-in still grows them); a spike gave full-limit commands, 50 % of the range
    span = s.commands["u_max"] - s.commands["u_min"]
    t_end = ISSUE11.duration - s.engaged_at_s - 0.05
    clean = _peak(res, 0.2, 3.5 - 0.1 - s.engaged_at_s)
    peak = _peak(res, 3.5 - s.engaged_at_s, t_end)
    assert peak <= clean + 0.05 * span, (peak, clean, span)
    after = (tr.t > 4.6) & (tr.t < ISSUE11.duration)
    # compensation goes on (a stall of a loaded machine may hold a period or two)
    assert np.all(np.isin(tr.mode[after], (Mode.ENGAGED, Mode.HOLD)))
    assert np.mean(tr.mode[after] == Mode.ENGAGED) > 0.9
    after &= tr.mode == Mode.ENGAGED
    u = tr.u[after]
    assert np.std(u) > 1e-4 and np.all((u > s.commands["u_min"]) & (u < s.commands["u_max"]))


def _training_gap_job():
    return _session(FaultConfig(outage=(0.5, 1.0)))


def test_training_gap_restarts_the_training(sessions) -> None:
    # issue 11: an MRU outage during training was spliced into the training data (full-
    # limit commands 2-4 s after engaging); now training restarts after the gap
    res = sessions.get("training_gap")
    s = res.live.summary
    _check_commands(res.live)
    assert s.safety["training_restarts"] == 1
    assert s.safety["controller_faults"] == 0, s.safety["fault_reason"]
    # trained on the 2 s after the outage (plus the background engage's fit)
    assert 1.5 + ISSUE11.train <= s.engaged_at_s <= 1.5 + ISSUE11.train + 0.6
    # the fade-in is bumpless: never near the limits (a clean run: about 3 % of the
    # spool range; the spliced data gave full-limit commands, 50 %)
    span = s.commands["u_max"] - s.commands["u_min"]
    t_end = ISSUE11.duration - s.engaged_at_s - 0.05
    assert _peak(res, 0.0, t_end) <= 0.2 * span


def test_datagrams_from_foreign_senders_are_dropped() -> None:
    # --mru-source/--winch-source: only the simulator's socket is heard; a second socket
    # sends valid datagrams (wild sequence numbers, absurd values) from another port
    sent = {"mru": 0, "winch": 0}

    def intruder(rt: LiveRuntime) -> None:
        time.sleep(0.3)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as evil:
            evil.bind(("127.0.0.1", 0))
            for i in range(50):
                evil.sendto(pr.encode_mru(pr.MRUSample(10**6 + i, 0.0, 50.0, 0.0, 0.0)),
                            rt.sockets.mru_addr)
                evil.sendto(pr.encode_winch(pr.WinchFeedback(10**6 + i, 0.0, 2.0, 1.0)),
                            rt.sockets.winch_addr)
                sent["mru"] += 1
                sent["winch"] += 1
                time.sleep(0.01)

    cfg = LiveConfig(train=0.2, duration=1.2, stop_ramp=0.2)
    res, rep = _loop_with_thread_simulator(_Steady(0), cfg, intruder, sources=True)
    s = res.summary
    assert sent == {"mru": 50, "winch": 50}
    assert s.mru["foreign"] == 50 and s.winch["foreign"] == 50
    assert s.mru["stray"] == s.winch["stray"] == 0 and s.mru["resyncs"] == 0
    assert s.safety["implausible_winch"] == 0 and s.safety["retrains"] == 0
    assert rep["commands"]["final_received"]


#: the winch-feedback session's settings
WINCH_CFG = LiveConfig(train=0.5, duration=6.2, hold_time=0.2, ramp_time=0.3, retrain=0.3,
                       stop_ramp=0.2)


WINCH_FAULTS = FaultConfig(winch=(("dropout", 1.0, 0.5, 0.0), ("spike", 2.5, 0.3, 1e3),
                                  ("frozen", 3.7, 0.5, 0.0), ("bias", 5.0, 0.5, 0.3)))


def _winch_job():
    return _session(WINCH_FAULTS, WINCH_CFG, controller="pid-smith")


def test_winch_feedback_faults_hold_and_recover(sessions) -> None:
    # each winch-encoder fault ends with compensation back (hold -> [ramp -> retrain] ->
    # engaged), with the implausible samples refused and counted
    cfg, faults = WINCH_CFG, WINCH_FAULTS
    res = sessions.get("winch")
    s, tr, sim = res.live.summary, res.live.trace, res.simulator
    _check_commands(res.live)
    _counters_nonnegative(res)
    assert sim["commands"]["out_of_limit"] == 0
    lag = sim["skipped_periods"]  # periods the simulator's schedule skipped (load)
    expect = {"dropout": 50, "spike": 30, "frozen": 50, "bias": 50}
    assert all(e - lag <= sim["winch_injected"][k] <= e for k, e in expect.items())
    # spike (30), frozen (most of 50 at speed), the bias's two steps (10 refused each)
    assert s.safety["implausible_winch"] >= 30 + 30 + 2 * 10 - 2 * lag
    assert s.winch["used"] + s.safety["implausible_winch"] <= s.winch["received"]
    t = tr.t + 0.005
    for kind, start, length, _ in faults.winch:
        w = (t > start) & (t < start + length + 1.0)
        modes = tr.mode[w]
        assert (modes == Mode.HOLD).any(), kind
        i_hold = int(np.argmax(modes == Mode.HOLD))
        assert t[w][i_hold] - start < cfg.stale_after + 0.25, kind  # held at once
        back = (t > start + length) & (t < start + length + 0.9) & (tr.mode == Mode.ENGAGED)
        assert back.any(), f"{kind}: not compensating again within 0.9 s after the fault"
    assert tr.mode[(t > 5.9) & (tr.mode != Mode.STOPPING)][-1] == Mode.ENGAGED
    # the stroke stays within the end stops
    assert sim["max_stroke_m"] < 3.0


class _FaultyOnce(_Steady):
    """A controller whose step returns NaN from ``bad_at`` steps on (a corrupt state);
    ``bad_at`` 0: never."""

    def __init__(self, bad_at: int) -> None:
        super().__init__(0)
        self.bad_at = bad_at

    def step(self, t: float, z_meas: float, y: float, v: float) -> float:
        self.n += 1
        return math.nan if self.bad_at and self.n >= self.bad_at else 0.05


def _fault_timeline(res):
    """The (mode, start time) of each run of modes in the trace."""
    tr = res.trace
    change = np.flatnonzero(np.diff(tr.mode.astype(int)) != 0) + 1
    starts = np.concatenate([[0], change])
    return [(Mode(int(tr.mode[i])), float(tr.t[i])) for i in starts]


def test_controller_fault_recovers_through_a_fresh_controller() -> None:
    # FAULT -> hold -> ramp -> RETRAIN -> ENGAGING -> ENGAGED, counted and logged
    cfg = LiveConfig(train=0.2, duration=2.2, hold_time=0.2, ramp_time=0.3, retrain=0.3,
                     stop_ramp=0.2)
    res, rep = _loop_with_thread_simulator(_FaultyOnce(30), cfg,
                                           factory=lambda: _FaultyOnce(0))
    s, tr = res.summary, res.trace
    _check_commands(res)
    tl = [m for m, _ in _fault_timeline(res)]
    assert tl == [Mode.TRAINING, Mode.ENGAGING, Mode.ENGAGED, Mode.FAULT, Mode.RETRAIN,
                  Mode.ENGAGING, Mode.ENGAGED, Mode.STOPPING], tl
    times = dict((m, t) for m, t in reversed(_fault_timeline(res)))
    t_fault = times[Mode.FAULT]
    fault = tr.mode == Mode.FAULT
    u_f, t_f = tr.u[fault], tr.t[fault]
    assert np.all(u_f[t_f - t_fault <= cfg.hold_time - 0.005] == 0.05)  # held
    assert u_f[-1] == pytest.approx(_Steady.u_hold, abs=0.05 * 0.15)  # ramped
    assert times[Mode.RETRAIN] - t_fault == pytest.approx(cfg.hold_time + cfg.ramp_time,
                                                          abs=0.05)
    t_back = [t for m, t in _fault_timeline(res) if m == Mode.ENGAGED][-1]
    # retrain, then the background engage (a loaded machine delays its thread)
    assert cfg.retrain - 0.02 <= t_back - times[Mode.RETRAIN] <= cfg.retrain + 0.2
    assert s.safety["controller_faults"] == 1 and s.safety["fault_recoveries"] == 1
    assert s.safety["resumes"] == 1 and "non-finite" in s.safety["fault_reason"]
    assert rep["commands"]["out_of_limit"] == 0


def test_compiled_controller_state_fault_recovers() -> None:
    # the controller's own self-check (a corrupted state, inject_fault) is a FAULT too
    from heavecomp.control.compiled import CompiledController
    from heavecomp.live.runtime import make_controller

    if not hasattr(CompiledController, "inject_fault"):
        pytest.skip("the controller has no self-check yet")

    def make():
        return make_controller("pid-smith", "displacement", S4.system)

    def corrupt(rt: LiveRuntime) -> None:
        time.sleep(1.0)
        rt.ctrl.inject_fault()  # the first controller, engaged by now

    cfg = LiveConfig(train=0.2, duration=2.4, hold_time=0.2, ramp_time=0.3, retrain=0.3,
                     stop_ramp=0.2)
    ctrl = make()
    from heavecomp.live.runtime import warm_up

    warm_up(make(), 0.01, seconds=1.0)
    res, rep = _loop_with_thread_simulator(ctrl, cfg, corrupt, factory=make)
    s = res.summary
    tl = [m for m, _ in _fault_timeline(res)]
    i = tl.index(Mode.FAULT)
    assert tl[i:i + 4] == [Mode.FAULT, Mode.RETRAIN, Mode.ENGAGING, Mode.ENGAGED], tl
    assert s.safety["controller_faults"] == 1 and s.safety["fault_recoveries"] == 1
    assert "self-check" in s.safety["fault_reason"]
    _check_commands(res)
