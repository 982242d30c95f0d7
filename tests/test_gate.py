"""The MRU plausibility gate: one absurd sample never turns compensation off."""

from __future__ import annotations

import numpy as np
import pytest

from heavecomp.scenarios import AHC_BENCH, bench_scenario
from heavecomp.simulation.setup import prepare

S4 = AHC_BENCH.cases[3]


def _commands(setup, z: np.ndarray, readable: bool = False):
    ctrl = setup.new_controller() if readable else setup.new_compiled_controller()
    k_on = setup.k_on
    for k in range(k_on):
        ctrl.observe(z[k])
    ctrl.engage(k_on * 0.01, ctrl.u_hold)
    u = [ctrl.step(k * 0.01, z[k], 0.0, 0.0) for k in range(k_on, k_on + 3000)]
    return np.array(u), ctrl


@pytest.mark.parametrize("spike", [1e3, 1e100, -50.0, 5.0])
@pytest.mark.parametrize("readable", [False, True])
def test_one_absurd_sample_is_refused_and_counted(spike: float, readable: bool) -> None:
    # issue 11: one valid 1e3 m sample gave 12.5 s of saturation, then u_hold for good;
    # now it is refused (held, counted) and the commands are those of the clean run
    sc = bench_scenario(S4, "displacement", 0, t_on=30.0, t_metric=40.0, t_end=80.0)
    setup = prepare(sc, "recommended")
    z = np.array(setup.motion.z_meas[:setup.k_on + 3000])
    clean, _ = _commands(setup, z, readable)
    k_spike = setup.k_on + 500
    z[k_spike] = spike
    spiked, ctrl = _commands(setup, z, readable)
    assert ctrl.implausible == 1
    assert np.all(np.isfinite(spiked))
    # the held sample differs from the true one by one period of motion and noise: the
    # commands stay within a few percent of the spool range of the clean run's
    span = ctrl.u_max - ctrl.u_min
    assert np.max(np.abs(spiked - clean)) < 0.05 * span
    assert np.array_equal(spiked[:500], clean[:500])

