"""One registry of controller specifications (heavecomp.controllers) behind every list."""

from __future__ import annotations

from dataclasses import replace

from heavecomp import cli
from heavecomp.controllers import CONTROLLERS, LIVE_CONTROLLERS, controller_config
from heavecomp.experiments import COMPARE_CONTROLLERS
from heavecomp.live.runtime import LIVE_CONTROLLERS as RUNTIME_LIVE
from heavecomp.scenarios import AHC_BENCH, bench_scenario
from heavecomp.simulation import simulate


def test_every_list_of_controllers_derives_from_the_registry() -> None:
    assert cli.CONTROLLERS == tuple(CONTROLLERS) == COMPARE_CONTROLLERS
    assert RUNTIME_LIVE is LIVE_CONTROLLERS
    assert set(LIVE_CONTROLLERS) == {n for n, c in CONTROLLERS.items()
                                     if c.reference not in ("oracle", "wiener")}
    assert "oracle" not in LIVE_CONTROLLERS and "recommended" in LIVE_CONTROLLERS


def test_simulate_takes_a_specification_of_your_own() -> None:
    sc = bench_scenario(AHC_BENCH.cases[3], "displacement", 0, t_end=300.0)
    preset = CONTROLLERS["recommended"]
    same = replace(preset, name="my-copy")
    nominal = replace(preset, name="recommended-nominal", robust=False)
    assert controller_config(nominal) is nominal
    a = simulate(sc, "recommended").metrics.accuracy
    assert simulate(sc, same).metrics.accuracy == a  # the spec is what runs, not the name
    res = simulate(sc, nominal)
    assert res.controller == "recommended-nominal"
    assert res.metrics.accuracy != a  # robust detuning off: other gains, other figures
