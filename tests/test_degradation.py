"""Graceful degradation (issue 11, section 5): every controller runs on every valid sea.

A predictor that cannot be trained falls back to a simpler reference
(:data:`heavecomp.controllers.FALLBACK_RULE`) and says so in ``fallback``; it never
refuses and never diverges. Tp 3 s is the case that refused before: the vessel's RAOs
filter such short waves out, the crane tip moves millimetres, and the Kalman model fit
finds no energy above the 0.02 m MRU noise floor.

Runs are short (100 s of training, 60 s compensated, metrics over the last 50 s) on the
compiled engine; the figures checked are finiteness and the fallback notes, not
accuracy (in these seas the motion is below the MRU noise, and any compensation of it
is mostly compensation of noise).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from heavecomp.controllers import CONTROLLERS, FALLBACK_RULE
from heavecomp.scenarios import Scenario
from heavecomp.sea import SeaState
from heavecomp.simulation import simulate
from heavecomp.simulation.setup import prepare

SHORT = {"t_on": 100.0, "t_metric": 110.0, "t_end": 160.0}  # [s]


def _short(hs: float, tp: float, mode: str, **changes: object) -> Scenario:
    return Scenario(sea=SeaState(hs=hs, tp=tp), mode=mode, **SHORT).with_(**changes)


def _expected_fallback(name: str, speed: bool) -> str | None:
    """What falls back at Tp 3 s (all MRU noise): every Kalman model fit."""
    source = CONTROLLERS[name].reference
    if not source.uses_kalman(speed):
        return None
    return f"{source.label(speed)} -> {source.fallback(speed).label(speed)}"


@pytest.mark.parametrize("mode", ["displacement", "speed"])
@pytest.mark.parametrize("hs", [0.5, 2.0, 6.0])
@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_every_controller_runs_at_tp3(name: str, hs: float, mode: str) -> None:
    res = simulate(_short(hs, 3.0, mode), name, information_limit=False)
    m = res.metrics
    for value in (m.accuracy, m.rms_efficiency, m.peak_residual, m.max_stroke):
        assert math.isfinite(value)
    assert m.peak_residual < 0.1  # [m] no divergence: the tip moves millimetres here
    expected = _expected_fallback(name, mode == "speed")
    if expected is None:
        assert res.fallback is None
    else:
        assert res.fallback is not None and res.fallback.startswith(expected + ": ")
        assert "noise floor" in res.fallback
        assert res.ar_order > 0  # the fallback is the AR


@pytest.mark.parametrize("name", ["kalman", "recommended"])
def test_engage_falls_back_like_prepare(name: str) -> None:
    """The controller's own engage() (live, long runs) decides as prepare() does, and the
    compiled twin then runs the fallback's reference bit for bit like the readable one,
    also when engagement is not on an AR block boundary (t_on = 100.07 s)."""
    sc = _short(2.0, 3.0, "speed", t_on=100.07)
    setup = prepare(sc, name)
    assert setup.fallback is not None
    fresh = prepare(sc, name, with_motion=False)  # no pre-fit: engage decides
    py = fresh.new_controller()
    cc = fresh.new_compiled_controller()
    z = setup.motion.z_meas
    for k in range(setup.k_on):
        py.observe(z[k])
        cc.observe(z[k])
    py.engage(sc.t_on, py.u_hold)
    cc.engage(sc.t_on, py.u_hold)
    assert py.fallback == cc._py.fallback == setup.fallback
    assert py.requested is fresh.config and py.config.reference == setup.config.reference
    assert not py.uses_kalman and py.kalman is None and py.ar.order > 0
    u_py, u_cc = [], []
    for k in range(setup.k_on, setup.k_on + 600):
        u_py.append(py.step(k * sc.system.dt, z[k], 0.0, 0.0))
        u_cc.append(cc.step(k * sc.system.dt, z[k], 0.0, 0.0))
    np.testing.assert_allclose(u_cc, u_py, rtol=0.0, atol=1e-12)


def test_ar_falls_back_to_measured() -> None:
    """Too few AR samples (engaged after 0.5 s): the AR steps down to the measured
    reference instead of refusing."""
    sc = _short(2.0, 8.0, "displacement")
    setup = prepare(sc, "pid-smith-ar", with_motion=False)
    ctrl = setup.new_controller()
    for v in np.linspace(0.0, 0.1, 50):
        ctrl.observe(float(v))
    ctrl.engage(0.5)
    assert ctrl.fallback is not None and ctrl.fallback.startswith("ar -> measured: AR fit:")
    assert ctrl.ar is None and ctrl.config.reference.kind == "measured"
    assert math.isfinite(ctrl.step(0.5, 0.1, 0.0, 0.0))


@pytest.mark.parametrize("mode", ["displacement", "speed"])
@pytest.mark.parametrize(("hs", "tp", "noise"), [
    (0.1, 1.0, 0.0),  # nanometres of tip motion, no noise: the Riccati equation fails
    (30.0, 1.0, 0.0),  # the fitted filter is unstable (spectral radius 2)
    (15.0, 20.0, 1.0),  # a large sea, a very noisy MRU
    (0.1, 40.0, 0.02),
])
def test_extreme_seas_stay_finite(hs: float, tp: float, noise: float, mode: str) -> None:
    for name in ("kalman", "recommended"):
        res = simulate(_short(hs, tp, mode, noise_std=noise), name, information_limit=False)
        assert math.isfinite(res.metrics.accuracy)
        assert math.isfinite(res.metrics.peak_residual)


def test_fallback_rule_documented() -> None:
    for step in ("kalman -> ar", "ar (Kalman-prefiltered) -> ar", "ar -> measured"):
        assert step in FALLBACK_RULE
    for spec in CONTROLLERS.values():
        simpler = spec.reference.fallback(True)
        assert simpler is None or simpler.kind != "kalman"
