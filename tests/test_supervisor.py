"""The live supervisor as a pure state machine, driven period by period without sockets.

Times are multiples of dt = 1/128 s and the timeouts are whole numbers of periods,
all exact in binary, so that every threshold (stale_after, hold_time, hold_time +
ramp_time, stop_ramp) is crossed at a known period and commands on a ramp are
checked to 1e-15 (a few ulp of numbers of order one).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import replace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from heavecomp._validation import HeavecompInputError
from heavecomp.live.protocol import NO_SEQ, CommandFlag
from heavecomp.live.safety import smoothstep
from heavecomp.live.supervisor import (
    ControllerReply,
    Count,
    EngageResult,
    Log,
    Mode,
    ModeChange,
    Observe,
    Renew,
    StartEngage,
    Step,
    SupervisorInputs,
    SupervisorSettings,
    SupervisorState,
    controller_calls,
    initial_state,
    transition,
)

DT = 1.0 / 128.0
U_HOLD, U_MIN, U_MAX = -0.1, -1.0, 0.8
Y_WINCH, V_WINCH = 0.2, 0.05
#: train 5 periods, retrain 3, stale after 4, hold 32, ramp 64, stop ramp 32
S = SupervisorSettings(period=DT, u_hold=U_HOLD, u_min=U_MIN, u_max=U_MAX, train=5 * DT,
                       retrain=3 * DT, stale_after=4 * DT, hold_time=32 * DT,
                       ramp_time=64 * DT, stop_ramp=32 * DT, fade=1.0)


def z_at(k: int) -> float:
    return 0.5 * math.sin(0.1 * k)


class Feed:
    """Each period's inputs as the loop builds them: the newest sample of each stream."""

    def __init__(self) -> None:
        self.z: float | None = None
        self.t_m = -math.inf
        self.seq = NO_SEQ
        self.w: tuple[float, float] | None = None
        self.t_w = -math.inf

    def at(self, k: int, mru: bool = True, winch: bool = True, **extra) -> SupervisorInputs:
        now = k * DT
        if mru:
            self.z, self.t_m, self.seq = z_at(k), now, k
        if winch:
            self.w, self.t_w = (Y_WINCH, V_WINCH), now
        return SupervisorInputs(mru_z=self.z, mru_arrival=self.t_m, mru_new=mru,
                                mru_seq=self.seq, winch=self.w, winch_arrival=self.t_w, **extra)


def period(state: SupervisorState, k: int, inp: SupervisorInputs, output: float = 0.5,
           raised: str | None = None, failed_at: int = 0):
    """One period as the loop runs it: the calls asked for, a reply, the transition."""
    now = k * DT
    calls = controller_calls(state, inp, now)
    reply = ControllerReply(output, raised, failed_at) if calls else None
    s, cmd, events = transition(state, replace(inp, reply=reply), now)
    assert math.isfinite(cmd.u) and U_MIN <= cmd.u <= U_MAX
    return s, cmd, events, calls


def counts(events) -> Counter:
    return Counter(e.name for e in events if isinstance(e, Count))


def messages(events) -> list[str]:
    return [e.message for e in events if isinstance(e, Log)]


def engaged(cfg: SupervisorSettings = S, u: float = 0.5):
    """A supervisor compensating since period 1 (train 0), command ``u`` after period 2."""
    feed = Feed()
    s = initial_state(replace(cfg, train=0.0))
    s, _, ev, _ = period(s, 0, feed.at(0))
    assert s.mode == Mode.ENGAGING and any(isinstance(e, StartEngage) for e in ev)
    s, _, _, _ = period(s, 1, feed.at(1, engage=EngageResult(0.01)), output=u)
    s, cmd, _, _ = period(s, 2, feed.at(2), output=u)
    assert s.mode == Mode.ENGAGED and cmd.u == u
    return s, feed


# --- the normal run --------------------------------------------------------------
def test_train_engage_compensate_then_stop_ramps_to_hold() -> None:
    feed = Feed()
    s = initial_state(S)
    assert (s.mode, s.u, s.target) == (Mode.TRAINING, U_HOLD, 5)
    for k in range(4):  # training: one observe per fresh MRU sample, winch held
        s, cmd, ev, calls = period(s, k, feed.at(k))
        assert calls == (Observe(z_at(k)),)
        assert (s.mode, cmd.u, cmd.flags, cmd.mru_seq) == (
            Mode.TRAINING, U_HOLD, CommandFlag.TRAINING, NO_SEQ)
        assert ev == ()
    s, cmd, ev, calls = period(s, 4, feed.at(4))  # the 5th sample: engage in the background
    assert calls == (Observe(z_at(4)),)
    assert s.mode == Mode.ENGAGING and cmd.u == U_HOLD and s.clock == 5
    assert StartEngage(5 * DT, U_HOLD) in ev
    assert "training done (5 samples): engaging" in messages(ev)
    assert ModeChange(Mode.TRAINING, Mode.ENGAGING) in ev

    s, cmd, ev, calls = period(s, 5, feed.at(5))  # still engaging: buffer, hold
    assert calls == () and s.mode == Mode.ENGAGING and cmd.u == U_HOLD
    assert cmd.flags == CommandFlag.TRAINING and len(s.buffer) == 1

    # engage done: the buffered period is stepped (output discarded), then this period's
    # step gives the command. The finishing period's sample is stepped once, by its own
    # step (not buffered too): the controller's clock equals the sample count, 7 after
    # the 7 samples of periods 0..6.
    s, cmd, ev, calls = period(s, 6, feed.at(6, engage=EngageResult(0.012)), output=0.3)
    assert [c.t for c in calls] == [5 * DT, 6 * DT]
    assert [c.catch_up for c in calls] == [True, False]
    assert [c.z for c in calls] == [z_at(5), z_at(6)]
    # bumpless: the winch position at the engage is an offset fading out over `fade`
    assert calls[0].y == pytest.approx(0.0, abs=1e-15) and calls[0].v == V_WINCH
    x = DT / S.fade
    assert calls[1].y == pytest.approx(Y_WINCH * smoothstep(x), abs=1e-15)
    assert calls[1].v == pytest.approx(V_WINCH + Y_WINCH * 6 * x * (1 - x) / S.fade, abs=1e-15)
    assert (s.mode, cmd.u, cmd.flags, cmd.mru_seq) == (Mode.ENGAGED, 0.3, CommandFlag.ENGAGED, 6)
    assert s.engaged_at == 6 * DT and s.engage_s == 0.012 and s.clock == 7
    assert "compensation engaged (engage took 12 ms, 1 periods caught up)" in messages(ev)
    assert counts(ev) == Counter()

    s, cmd, ev, _ = period(s, 7, feed.at(7), output=5.0)  # beyond u_max: clipped
    assert cmd.u == U_MAX and counts(ev) == Counter(clipped=1)
    s, cmd, ev, calls = period(s, 8, feed.at(8, mru=False), output=0.5)  # no new MRU sample
    assert calls[0].z == z_at(7) and counts(ev) == Counter(mru_reused=1)
    assert (s.mode, cmd.u, cmd.mru_seq) == (Mode.ENGAGED, 0.5, 7)

    # stop: ramp from 0.5 to u_hold over stop_ramp (32 periods), the last one FINAL
    us = []
    for k in range(9, 42):
        s, cmd, ev, calls = period(s, k, feed.at(k, stop="duration"))
        assert calls == () and s.mode == Mode.STOPPING
        us.append(cmd.u)
        assert cmd.final == (k == 41)
        assert cmd.flags == CommandFlag.STOPPING | (CommandFlag.FINAL if k == 41 else 0)
        assert cmd.u == pytest.approx(0.5 + (U_HOLD - 0.5) * (k - 9) / 32, abs=1e-15)
    assert us[-1] == U_HOLD and all(b <= a for a, b in zip(us, us[1:], strict=False))


def test_speed_mode_feeds_the_winch_unshifted() -> None:
    s, feed = engaged(replace(S, displacement=False))
    _, _, _, calls = period(s, 3, feed.at(3))
    assert calls == (Step(s.clock * DT, z_at(3), Y_WINCH, V_WINCH),)


# --- lost inputs ---------------------------------------------------------------------
def _lose(s: SupervisorState, feed: Feed, k_end: int, mru: bool, winch: bool):
    """Periods 3..k_end with the given streams arriving until period 10 only."""
    rows = []
    for k in range(3, k_end + 1):
        s, cmd, ev, calls = period(s, k, feed.at(k, mru=mru or k <= 10, winch=winch or k <= 10))
        rows.append((k, s, cmd, ev, calls))
    return s, rows


def test_mru_loss_holds_then_ramps_then_stands_at_u_hold() -> None:
    s, feed = engaged()
    s, rows = _lose(s, feed, 130, mru=False, winch=True)
    by_k = {k: (st_, cmd, ev, calls) for k, st_, cmd, ev, calls in rows}
    # periods 11-14: the last sample is younger than stale_after: reused by the steps
    for k in range(11, 15):
        st_, cmd, ev, calls = by_k[k]
        assert st_.mode == Mode.ENGAGED and calls[0].z == z_at(10)
        assert counts(ev) == Counter(mru_reused=1)
    # period 15 (5 dt after the last sample): HOLD, the last command held until 32 dt
    st_, cmd, ev, calls = by_k[15]
    assert (st_.mode, cmd.u, cmd.flags, calls) == (Mode.HOLD, 0.5, CommandFlag.HOLD, ())
    assert st_.t_lost == 10 * DT and counts(ev) == Counter(hold=1)
    assert Log(30, "MRU data missing: holding the command", "inputs lost") in ev
    for k in range(15, 43):
        assert by_k[k][0].mode == Mode.HOLD and by_k[k][1].u == 0.5
    # then the ramp, linear to u_hold over ramp_time (64 dt)
    st_, cmd, ev, _ = by_k[43]
    assert st_.mode == Mode.RAMP and cmd.flags == CommandFlag.RAMP
    assert counts(ev) == Counter(ramp=1)
    assert Log(30, "inputs missing for 258 ms", "failsafe RAMP") in ev
    for k in range(43, 106):
        assert by_k[k][0].mode == Mode.RAMP
        assert by_k[k][1].u == pytest.approx(0.5 + (U_HOLD - 0.5) * (k - 42) / 64, abs=1e-15)
    # safe from hold_time + ramp_time on, exactly at u_hold
    st_, cmd, ev, _ = by_k[106]
    assert (st_.mode, cmd.u, cmd.flags) == (Mode.SAFE, U_HOLD, CommandFlag.SAFE)
    assert counts(ev) == Counter(safe=1)
    assert all(by_k[k][0].mode == Mode.SAFE and by_k[k][1].u == U_HOLD for k in range(106, 131))
    assert all(by_k[k][3] == () for k in range(15, 131))  # the controller is left alone
    total = sum((counts(r[3]) for r in rows), Counter())
    assert total == Counter(mru_reused=4, hold=1, ramp=1, safe=1)
    # inputs back, but no factory: the winch stays at u_hold
    s, cmd, ev, calls = period(s, 131, feed.at(131))
    assert (s.mode, cmd.u, calls) == (Mode.SAFE, U_HOLD, ())


def test_short_gap_resumes_without_retraining() -> None:
    s, feed = engaged(replace(S, can_retrain=True))
    for k in range(3, 20):
        s, cmd, _, _ = period(s, k, feed.at(k, mru=k < 8), output=0.5)
    assert s.mode == Mode.HOLD and cmd.u == 0.5
    s, cmd, ev, calls = period(s, 20, feed.at(20), output=0.25)  # back after 13 dt < 32 dt
    assert len(calls) == 1 and isinstance(calls[0], Step) and calls[0].z == z_at(20)
    assert (s.mode, cmd.u, cmd.mru_seq) == (Mode.ENGAGED, 0.25, 20)
    assert counts(ev) == Counter()


def test_long_loss_retrains_a_fresh_controller_and_resumes() -> None:
    s, feed = engaged(replace(S, can_retrain=True))
    first_engage = s.engaged_at
    s, _ = _lose(s, feed, 120, mru=False, winch=True)
    assert s.mode == Mode.SAFE
    s, cmd, ev, calls = period(s, 121, feed.at(121))
    assert calls == (Renew(),)
    assert (s.mode, cmd.u, cmd.flags) == (Mode.RETRAIN, U_HOLD,
                                          CommandFlag.SAFE | CommandFlag.TRAINING)
    assert (s.clock, s.trained, s.target) == (0, 0, 3) and counts(ev) == Counter(retrains=1)
    assert "inputs back: training a fresh controller for 0.0234375 s" in messages(ev)
    for k in (122, 123):
        s, cmd, ev, calls = period(s, k, feed.at(k))
        assert calls == (Observe(z_at(k)),) and s.mode == Mode.RETRAIN and cmd.u == U_HOLD
    s, cmd, ev, calls = period(s, 124, feed.at(124))
    assert s.mode == Mode.ENGAGING and StartEngage(3 * DT, U_HOLD) in ev
    s, cmd, ev, calls = period(s, 125, feed.at(125, engage=EngageResult(0.002)), output=0.05)
    assert (s.mode, cmd.u) == (Mode.ENGAGED, 0.05)
    assert counts(ev) == Counter(resumes=1) and s.engaged_at == first_engage
    assert "compensation resumed after retraining" in messages(ev)


def test_retraining_waits_for_the_winch_to_stand() -> None:
    # MRU back during the ramp: a fresh controller observes at once, but is engaged only
    # once the ramp has reached u_hold (period 106)
    s, feed = engaged(replace(S, can_retrain=True))
    s, _ = _lose(s, feed, 59, mru=False, winch=True)
    assert s.mode == Mode.RAMP
    s, cmd, _, calls = period(s, 60, feed.at(60))
    assert calls == (Renew(),) and s.mode == Mode.RETRAIN
    for k in range(61, 106):
        s, cmd, ev, calls = period(s, k, feed.at(k))
        assert s.mode == Mode.RETRAIN and calls == (Observe(z_at(k)),)
        assert cmd.u == pytest.approx(0.5 + (U_HOLD - 0.5) * (k - 42) / 64, abs=1e-15)
        assert not any(isinstance(e, StartEngage) for e in ev)
    s, cmd, ev, _ = period(s, 106, feed.at(106))
    assert cmd.u == U_HOLD and s.mode == Mode.ENGAGING and StartEngage(46 * DT, U_HOLD) in ev


def test_encoder_loss_holds_ramps_and_stands() -> None:
    s, feed = engaged()
    s, rows = _lose(s, feed, 110, mru=True, winch=False)
    modes = {k: (st_.mode, cmd.u) for k, st_, cmd, _, _ in rows}
    assert modes[14] == (Mode.ENGAGED, 0.5)  # winch feedback 4 dt old: still used
    assert modes[15] == (Mode.HOLD, 0.5) and modes[42] == (Mode.HOLD, 0.5)
    assert modes[43][0] == Mode.RAMP and modes[105][0] == Mode.RAMP
    assert modes[106] == (Mode.SAFE, U_HOLD) and modes[110] == (Mode.SAFE, U_HOLD)
    ev15 = rows[15 - 3][3]
    assert Log(30, "winch data missing: holding the command", "inputs lost") in ev15
    assert all(r[4] == () for r in rows if r[0] >= 15)  # never stepped without feedback
    total = sum((counts(r[3]) for r in rows), Counter())
    assert total == Counter(hold=1, ramp=1, safe=1)


def test_encoder_loss_with_retraining_waits_for_the_feedback() -> None:
    # issue 17: with the MRU fresh but the winch feedback still missing, the supervisor
    # neither says "inputs back" nor leaves the RAMP: it holds, ramps and stands as for
    # any loss, and renews the controller only once both streams are back
    s, feed = engaged(replace(S, can_retrain=True))
    s, rows = _lose(s, feed, 130, mru=True, winch=False)
    by_k = {k: (st_, ev, calls) for k, st_, _, ev, calls in rows}
    assert by_k[43][0].mode == Mode.RAMP and counts(by_k[43][1]) == Counter(ramp=1)
    assert all(by_k[k][0].mode == Mode.RAMP for k in range(43, 106))
    assert all(by_k[k][0].mode == Mode.SAFE for k in range(106, 131))
    assert all(r[4] == () for r in rows if r[0] >= 15)  # no Renew, no step without it
    assert not any("inputs back" in m for r in rows for m in messages(r[3]))
    assert rows[-1][2].u == U_HOLD
    s, cmd, ev, calls = period(s, 131, feed.at(131))  # feedback back: a fresh controller
    assert calls == (Renew(),) and s.mode == Mode.RETRAIN
    assert "inputs back: training a fresh controller for 0.0234375 s" in messages(ev)
    for k in range(132, 140):  # retrain samples, then the engage, from u_hold
        s, cmd, ev, _ = period(s, k, feed.at(k))
        if s.mode == Mode.ENGAGING:
            break
    assert s.mode == Mode.ENGAGING and StartEngage(s.t_r, U_HOLD) in ev
    assert s.y0 == Y_WINCH


def test_both_lost_names_both() -> None:
    s, feed = engaged()
    s, rows = _lose(s, feed, 15, mru=False, winch=False)
    assert Log(30, "MRU and winch data missing: holding the command", "inputs lost") in rows[-1][3]


# --- controller faults -------------------------------------------------------------
@pytest.mark.parametrize(("output", "raised", "reason", "nonfinite"), [
    (0.0, "RuntimeError: boom", "RuntimeError: boom", 0),
    (math.nan, None, "non-finite command nan", 1),
    (math.inf, None, "non-finite command inf", 1),
    (-math.inf, None, "non-finite command -inf", 1),
])
def test_step_fault_holds_then_ramps_and_is_final(output, raised, reason, nonfinite) -> None:
    # without a factory (can_retrain False) a fault is final: hold 32 dt, ramp 64 dt, stand
    s, feed = engaged(u=0.5)
    s, cmd, ev, calls = period(s, 3, feed.at(3), output=output, raised=raised)
    assert len(calls) == 1
    assert (s.mode, cmd.u, cmd.flags, cmd.mru_seq) == (Mode.FAULT, 0.5, CommandFlag.FAULT, NO_SEQ)
    assert s.fault_reason == reason and s.fault_final
    assert counts(ev)["controller_faults"] == 1 and counts(ev)["nonfinite_replaced"] == nonfinite
    assert (f"controller fault: {reason}; holding, ramping to the holding spool, for good"
            in messages(ev))
    for k in range(4, 120):  # fresh inputs, but the controller is never asked again
        s, cmd, ev, calls = period(s, k, feed.at(k))
        assert calls == () and s.mode == Mode.FAULT and counts(ev) == Counter()
        expect = 0.5 + (U_HOLD - 0.5) * min(max(k - 3 - 32, 0), 64) / 64
        assert cmd.u == pytest.approx(expect, abs=1e-15)
    assert cmd.u == U_HOLD
    s, cmd, ev, _ = period(s, 120, feed.at(120, stop="interrupt"))  # at u_hold: final at once
    assert s.mode == Mode.STOPPING and cmd.final and cmd.u == U_HOLD
    assert s.fault_reason == reason


def _to_engaging():
    feed = Feed()
    s = initial_state(replace(S, train=2 * DT))
    s, _, _, _ = period(s, 0, feed.at(0))
    s, _, _, _ = period(s, 1, feed.at(1))
    s, _, _, _ = period(s, 2, feed.at(2))
    assert s.mode == Mode.ENGAGING and len(s.buffer) == 1
    return s, feed


def test_other_fault_sources_name_their_stage() -> None:
    s = initial_state(S)
    s1, cmd, ev, _ = period(s, 0, Feed().at(0), raised="ValueError: bad z")
    assert s1.mode == Mode.FAULT and s1.fault_reason == "observe: ValueError: bad z"
    assert cmd.u == U_HOLD and cmd.flags == CommandFlag.FAULT

    s, feed = _to_engaging()
    s1, _, ev, calls = period(s, 3, feed.at(3, engage=EngageResult(0.2, "LinAlgError: singular")))
    assert calls == () and s1.mode == Mode.FAULT and s1.engage_s == 0.2
    assert s1.fault_reason == "engage failed: LinAlgError: singular"
    # the catch-up step raises: the period's own step is never made
    s1, cmd, ev, calls = period(s, 3, feed.at(3, engage=EngageResult(0.2)),
                                raised="RuntimeError: x", failed_at=0)
    assert len(calls) == 2 and s1.mode == Mode.FAULT and cmd.u == U_HOLD
    assert s1.fault_reason == "step after engage: RuntimeError: x" and s1.engaged_at is None

    s, feed = engaged(replace(S, can_retrain=True))
    s, _ = _lose(s, feed, 120, mru=False, winch=True)
    s1, cmd, ev, calls = period(s, 121, feed.at(121), raised="OSError: no model")
    assert calls == (Renew(),) and s1.mode == Mode.FAULT and cmd.u == U_HOLD
    assert s1.fault_reason == "new controller: OSError: no model"


def test_first_fault_reason_is_kept() -> None:
    s, feed = engaged()
    s, _, _, _ = period(s, 3, feed.at(3), output=math.nan)
    s = s._replace(mode=Mode.ENGAGED)  # a second fault, were it possible, keeps the first reason
    s, _, ev, _ = period(s, 4, feed.at(4), raised="RuntimeError: later")
    assert s.fault_reason == "non-finite command nan" and counts(ev)["controller_faults"] == 1


def _fault_and_recover(s: SupervisorState, feed: Feed, k0: int, raised: str = "E: boom"):
    """A step fault at period k0, then periods until ENGAGED again; the rows."""
    rows = []
    s, cmd, ev, calls = period(s, k0, feed.at(k0), raised=raised)
    rows.append((k0, s, cmd, ev, calls))
    k = k0
    while True:
        k += 1
        engage = EngageResult(0.002) if s.mode == Mode.ENGAGING else None
        s, cmd, ev, calls = period(s, k, feed.at(k, engage=engage), output=0.05)
        rows.append((k, s, cmd, ev, calls))
        if s.mode == Mode.ENGAGED or k > k0 + 400:
            return s, rows


def test_fault_recovers_hold_ramp_retrain_engaged() -> None:
    s, feed = engaged(replace(S, can_retrain=True), u=0.5)
    s, rows = _fault_and_recover(s, feed, 3)
    modes = [r[1].mode for r in rows]
    assert modes[0] == Mode.FAULT and s.mode == Mode.ENGAGED
    by_k = {r[0]: r for r in rows}
    # hold 32 dt at the last command, ramp 64 dt to u_hold (flagged FAULT throughout)
    for k in range(3, 3 + 32 + 1):
        assert by_k[k][1].mode == Mode.FAULT and by_k[k][2].u == 0.5
        assert by_k[k][2].flags == CommandFlag.FAULT
    for k in range(36, 3 + 96):
        assert by_k[k][1].mode == Mode.FAULT
        assert by_k[k][2].u == pytest.approx(0.5 + (U_HOLD - 0.5) * (k - 35) / 64, abs=1e-15)
    # at hold_time + ramp_time: a fresh controller, trained for `retrain` (3 periods)
    assert by_k[99][4] == (Renew(),) and by_k[99][1].mode == Mode.RETRAIN
    assert by_k[99][2].u == U_HOLD
    assert counts(by_k[99][3]) == Counter(retrains=1, fault_recoveries=1)
    assert "after the controller fault: training a fresh controller for 0.0234375 s" in (
        messages(by_k[99][3]))
    assert [by_k[k][4] for k in (100, 101, 102)] == [(Observe(z_at(k)),) for k in (100, 101,
                                                                                   102)]
    assert by_k[102][1].mode == Mode.ENGAGING and by_k[103][1].mode == Mode.ENGAGED
    assert counts(by_k[103][3]) == Counter(resumes=1)
    order = [m for i, m in enumerate(modes) if i == 0 or m != modes[i - 1]]
    assert order == [Mode.FAULT, Mode.RETRAIN, Mode.ENGAGING, Mode.ENGAGED]
    total = sum((counts(r[3]) for r in rows), Counter())
    assert total == Counter(controller_faults=1, retrains=1, fault_recoveries=1, resumes=1)
    assert s.fault_reason == "E: boom" and not s.fault_final


def test_third_fault_within_the_window_is_final() -> None:
    cfg = replace(S, can_retrain=True, max_faults=3, fault_window=600 * DT)
    s, feed = engaged(cfg, u=0.5)
    s, rows = _fault_and_recover(s, feed, 3)
    s, rows = _fault_and_recover(s, feed, rows[-1][0] + 1)
    assert s.mode == Mode.ENGAGED and len(s.faults) == 2
    k = rows[-1][0] + 1
    s, cmd, ev, _ = period(s, k, feed.at(k), raised="E: third")
    assert s.mode == Mode.FAULT and s.fault_final
    assert "for good (3 faults within 4.6875 s)" in messages(ev)[0]
    for j in range(k + 1, k + 200):  # never a fresh controller
        s, cmd, ev, calls = period(s, j, feed.at(j))
        assert calls == () and s.mode == Mode.FAULT
    assert cmd.u == U_HOLD


def test_faults_outside_the_window_are_forgotten() -> None:
    cfg = replace(S, can_retrain=True, max_faults=2, fault_window=120 * DT)
    s, feed = engaged(cfg, u=0.5)
    s, rows = _fault_and_recover(s, feed, 3)  # recovered at about 103
    k = 3 + 121
    for k in range(rows[-1][0] + 1, 3 + 121):
        s, _, _, _ = period(s, k, feed.at(k), output=0.05)
    s, _, _, _ = period(s, k + 1, feed.at(k + 1), raised="E: again")
    assert s.mode == Mode.FAULT and not s.fault_final and len(s.faults) == 1


def test_input_faults_of_the_self_check_never_make_a_fault_final() -> None:
    # the controller's self-check codes 1 (MRU) and 2 (winch): its inputs, not itself
    cfg = replace(S, can_retrain=True, max_faults=1)
    s, feed = engaged(cfg, u=0.5)
    calls = controller_calls(s, feed.at(3), 3 * DT)
    reply = ControllerReply(raised="self-check: MRU fault (1)", failed_at=0, fault=1)
    s, cmd, ev, = transition(s, replace(feed.at(3), reply=reply), 3 * DT)
    assert len(calls) == 1 and s.mode == Mode.FAULT and not s.fault_final
    assert s.faults == () and counts(ev)["controller_faults"] == 1
    s, cmd, ev, = transition(s._replace(mode=Mode.ENGAGED),
                             replace(feed.at(4), reply=ControllerReply(raised="E: x")), 4 * DT)
    assert s.mode == Mode.FAULT and s.fault_final  # its own fault: the first of max 1


def test_a_gap_in_the_training_data_restarts_the_training() -> None:
    # train 10 dt, train_gap 4 dt: no fresh sample for 5 periods (a gap of 10 dt, the
    # last sample reused for 4 of them) after 3 samples throws them away with the
    # controller
    cfg = replace(S, can_retrain=True, train_gap=4 * DT, train=10 * DT)
    feed, s = Feed(), initial_state(cfg)
    for k in range(3):
        s, _, _, _ = period(s, k, feed.at(k))
    for k in range(3, 12):  # no MRU samples (the winch goes on): the last one held 4 dt
        s, cmd, ev, calls = period(s, k, feed.at(k, mru=False))
        assert calls == ((Observe(z_at(2)),) if k < 7 else ())
        assert s.mode == Mode.TRAINING and cmd.u == U_HOLD
    s, cmd, ev, calls = period(s, 12, feed.at(12))
    assert calls == (Renew(), Observe(z_at(12)))
    assert (s.trained, s.clock, s.mode) == (1, 1, Mode.TRAINING)  # 7 observed, thrown away
    assert counts(ev) == Counter(training_restarts=1)
    assert "MRU gap of 39 ms in the training data (> 31 ms): training restarts" in messages(ev)
    for k in range(13, 22):  # 10 samples after the gap: engage
        s, _, ev, _ = period(s, k, feed.at(k))
    assert s.mode == Mode.ENGAGING and StartEngage(10 * DT, U_HOLD) in ev
    # a gap up to train_gap is not a restart (4 periods reused, 4 without a sample)
    feed, s = Feed(), initial_state(cfg)
    for k in range(12):
        s, _, ev, calls = period(s, k, feed.at(k, mru=k not in range(2, 10)))
        assert Renew() not in calls
    # nor are periods the loop skipped (a stall of the receiver)
    feed, s = Feed(), initial_state(cfg)
    s, _, _, _ = period(s, 0, feed.at(0))
    s, _, ev, calls = period(s, 40, feed.at(40))
    assert calls == (Observe(z_at(40)),) and s.trained == 2
    # a Renew that raises is a final fault
    feed, s = Feed(), initial_state(cfg)
    for k in range(19):
        s, _, _, _ = period(s, k, feed.at(k, mru=k == 0))
    s, _, _, _ = period(s, 20, feed.at(20), raised="OSError: x", failed_at=0)
    assert s.mode == Mode.FAULT and s.fault_final and s.fault_reason == "new controller: OSError: x"


def test_a_training_gap_without_a_factory_is_logged() -> None:
    feed, s = Feed(), initial_state(replace(S, train_gap=4 * DT, train=40 * DT))
    for k in range(20):
        s, _, ev, calls = period(s, k, feed.at(k, mru=k == 0 or k == 19))
    assert calls == (Observe(z_at(19)),) and s.trained == 6  # 1 + 4 reused + 1
    assert any(isinstance(e, Log) and e.kind == "training gap" for e in ev)


# --- stopping ----------------------------------------------------------------------
def test_immediate_stop_sends_the_final_hold_in_its_own_period() -> None:
    # the stop's own period sends the final holding command (no extra period at u_last)
    s, feed = engaged(u=0.6)
    s, cmd, ev, calls = period(s, 3, feed.at(3, stop="interrupt", immediate=True))
    assert calls == () and s.mode == Mode.STOPPING and cmd.final and cmd.u == U_HOLD
    assert cmd.flags == CommandFlag.STOPPING | CommandFlag.FINAL
    assert "stopping (interrupt): ramping to the holding spool" in messages(ev)
    # the same with a zero stop ramp
    s, feed = engaged(replace(S, stop_ramp=0.0), u=0.6)
    s, cmd, _, _ = period(s, 3, feed.at(3, stop="duration"))
    assert cmd.final and cmd.u == U_HOLD


def test_second_request_cuts_the_stop_ramp_short() -> None:
    s, feed = engaged(u=0.6)
    for k in range(3, 8):
        s, cmd, _, _ = period(s, k, feed.at(k, stop="interrupt"))
        assert not cmd.final
    assert cmd.u == pytest.approx(0.6 - 0.7 * 4 / 32, abs=1e-15)
    s, cmd, ev, _ = period(s, 8, feed.at(8, stop="interrupt", immediate=True))
    assert cmd.final and cmd.u == U_HOLD and messages(ev) == []  # one "stopping" line only


def test_stop_while_engaging_ignores_the_engage() -> None:
    s, feed = _to_engaging()
    s, cmd, ev, calls = period(s, 3, feed.at(3, engage=EngageResult(0.1), stop="duration"))
    assert calls == () and s.mode == Mode.STOPPING and cmd.final and cmd.u == U_HOLD
    assert s.engaged_at is None and s.engage_s is None


# --- the contract ------------------------------------------------------------------
def test_a_period_with_calls_needs_their_reply() -> None:
    s = initial_state(S)
    inp = Feed().at(0)
    assert controller_calls(s, inp, 0.0) == (Observe(z_at(0)),)
    with pytest.raises(ValueError, match="reply"):
        transition(s, inp, 0.0)
    with pytest.raises(ValueError, match="failed_at 1"):
        transition(s, replace(inp, reply=ControllerReply(raised="E: x", failed_at=1)), 0.0)
    # the state is not changed by asking: the same period gives the same answer twice
    a = transition(s, replace(inp, reply=ControllerReply()), 0.0)
    assert a == transition(s, replace(inp, reply=ControllerReply()), 0.0)
    assert s == initial_state(S)


def test_settings_and_inputs_validation() -> None:
    with pytest.raises(HeavecompInputError, match="u_min <= u_hold <= u_max"):
        SupervisorSettings(period=DT, u_hold=1.0, u_min=-1.0, u_max=0.8)
    with pytest.raises(HeavecompInputError, match="hold_time"):
        SupervisorSettings(period=DT, u_hold=0.0, u_min=-1.0, u_max=1.0, hold_time=0.01)
    with pytest.raises(HeavecompInputError, match="mru_z"):
        SupervisorInputs(mru_z=0.1)


# --- a property: whatever the inputs and the controller do ------------------------------
period_st = st.tuples(
    st.booleans(), st.booleans(),  # MRU, winch arrive
    st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from([0.3, -0.5, 2.0]),
    st.integers(0, 30),  # < 2: the first call raises
    st.integers(0, 400),  # < 3: stop requested from here on; 0: immediate
    st.integers(0, 3),  # periods the engage still runs
)


@settings(max_examples=200, deadline=None)
@given(periods=st.lists(period_st, min_size=1, max_size=300), retrain=st.booleans())
def test_commands_always_finite_within_limits(periods, retrain) -> None:
    feed = Feed()
    s = initial_state(replace(S, can_retrain=retrain))
    engage_left: int | None = None
    faulted = stop = immediate = False
    for k, (m, w, out, r, q, dur) in enumerate(periods):
        stop = stop or q < 3
        immediate = immediate or q == 0
        engage = EngageResult(0.01) if engage_left is not None and engage_left <= 0 else None
        inp = feed.at(k, mru=m, winch=w, engage=engage, stop="x" if stop else None,
                      immediate=immediate)
        calls = controller_calls(s, inp, k * DT)
        reply = ControllerReply(out, "E: x" if r < 2 else None) if calls else None
        s, cmd, ev, = transition(s, replace(inp, reply=reply), k * DT)
        assert math.isfinite(cmd.u) and U_MIN <= cmd.u <= U_MAX
        assert not cmd.final or (s.mode == Mode.STOPPING and cmd.u == U_HOLD)
        if faulted:  # a final fault: the controller is never asked again
            assert calls == () and s.mode in (Mode.FAULT, Mode.STOPPING)
        faulted = faulted or (s.mode == Mode.FAULT and s.fault_final)
        if engage_left is not None:
            engage_left -= 1
        if any(isinstance(e, StartEngage) for e in ev):
            engage_left = dur
        if cmd.final:
            break
