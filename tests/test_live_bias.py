"""Issue 17.1: an MRU offset during a live run never drives the hook.

A +2 m bias on the MRU datagrams for 3.5 s (``live --simulate --mru-fault bias 4 3.5 2``)
made the controller fault and retrain; the fresh controller took the biased level as the
truth, treated the real return as a bias, and drove the hook 2.25 m of the 3 m stroke
while ENGAGED (accuracy -1143 % on the code before the fix, measured with this test's
settings; the clean run 93.6 %, 0.29 m; after the fix 89.3 %, 0.29 m). The MRU
gate of the stream (:mod:`heavecomp.control.gate`, run by the live
loop across controller renewals) now classes the offset, hands on none of its samples
and ends it when the MRU is back at the motion, so that the retrain starts on clean data.

The two sessions (clean and biased, ~24 s each in real time) use the paper's
``pid-smith-ar`` with a 1 s fade, 2 s of training and 2 s of retraining, so that the
re-engaged controller is fully back before the accuracy window (14-22 s) opens. The bias
outlasts the fail-safe's hold and ramp (2.2 s), so that the retrain begins during it, as
in the issue.
"""

from __future__ import annotations

import pytest
from _forked import Forked

from heavecomp.controllers import controller_config
from heavecomp.live.runtime import LiveConfig
from heavecomp.live.session import run_session
from heavecomp.live.simulator import FaultConfig, SimConfig
from heavecomp.scenarios import AHC_BENCH, bench_scenario

S4 = bench_scenario(AHC_BENCH.cases[3], "displacement", 0)
SPEC = controller_config("pid-smith-ar").with_(ramp=1.0)
CFG = LiveConfig(train=2.0, retrain=2.0, duration=22.0, stop_ramp=0.3)


def _session(faults: FaultConfig):
    sim = SimConfig(S4, faults=faults, metric_after=12.0)  # engaged at 2 s: from 14 s
    return run_session(SPEC, CFG, sim, mru_port=0, winch_port=0, command_port=0)


@pytest.fixture(scope="module")
def clean_and_biased():
    # a throwaway session first (what a session compiles with a cold numba cache is then
    # compiled once, not by both children during their training), then the two sessions
    # side by side (each in a forked child: a third of a core each)
    run_session("pid-smith-ar", LiveConfig(train=0.5, duration=1.5, stop_ramp=0.2),
                SimConfig(S4), mru_port=0, winch_port=0, command_port=0)
    jobs = Forked({"clean": (_session, (FaultConfig(),), {}),
                   "biased": (_session, (FaultConfig(mru=("bias", 4.0, 3.5, 2.0)),), {})})
    return jobs.get("clean"), jobs.get("biased")


def test_a_biased_mru_is_refused_and_the_retrain_starts_on_clean_data(clean_and_biased):
    clean, biased = clean_and_biased
    c, b = clean.simulator, biased.simulator
    assert b["mru_fault_periods"]["bias"] == 350  # 3.5 s at 100 Hz reached the controller
    s = biased.live.summary.safety
    # the offset was classed once; its samples (all but the ~0.5 s the gate needs to
    # tell a step from a burst, refused as implausible) were not used
    assert s["mru_offsets"] == 1 and 250 <= s["mru_biased"] <= 350
    assert s["implausible_mru"] >= 40
    assert s["retrains"] == 1 and s["resumes"] == 1  # inputs back: a fresh controller
    # the criteria: the hook within 1.5x the clean run's peak stroke, the
    # accuracy within 10 points of the clean run's
    assert b["max_stroke_m"] <= 1.5 * c["max_stroke_m"], (b["max_stroke_m"],
                                                          c["max_stroke_m"])
    assert b["accuracy_pct"] >= c["accuracy_pct"] - 10.0, (b["accuracy_pct"],
                                                           c["accuracy_pct"])
    # the clean session compensates at all (a floor, not a criterion: 93.6 % on a quiet
    # machine, 89.7 % in a loaded CI run; a real-time session's training window and
    # deadlines depend on the machine's load)
    assert c["accuracy_pct"] > 80.0
    assert clean.live.summary.safety["mru_offsets"] == 0
