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
                                     if c.reference.kind not in ("oracle", "wiener")}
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


def test_a_nested_specification_of_your_own() -> None:
    import pytest

    from heavecomp._validation import HeavecompInputError
    from heavecomp.controllers import (
        ARReference,
        ControllerSpec,
        GainAdaptation,
        OracleReference,
    )

    sc = bench_scenario(AHC_BENCH.cases[3], "speed", 0, t_end=300.0)
    # the preset rebuilt from its parts runs exactly as the preset
    rebuilt = ControllerSpec(
        name="rebuilt", reference=ARReference(max_order=100, decimation=25, prefilter="speed"),
        feedforward=True, robust=True, gain=GainAdaptation())
    assert rebuilt.uses_kalman(True) and not rebuilt.uses_kalman(False)
    a = simulate(sc, "recommended").metrics.accuracy
    assert simulate(sc, rebuilt).metrics.accuracy == a
    # each part is an object that changes what runs: a shorter gain memory, a slower fade
    assert simulate(sc, rebuilt.with_(gain=GainAdaptation(memory=5.0))).metrics.accuracy != a
    assert simulate(sc, rebuilt.with_(ramp=30.0)).metrics.accuracy != a
    assert ControllerSpec(reference=OracleReference()).needs_future
    with pytest.raises(HeavecompInputError, match="reference must be one of"):
        ControllerSpec(reference="ar")
    with pytest.raises(HeavecompInputError, match="bounds"):
        GainAdaptation(bounds=(1.5, 2.0))
    with pytest.raises(HeavecompInputError, match="ramp"):
        ControllerSpec(ramp=0.0)


def test_the_tagged_lists_are_the_lists_they_replaced() -> None:
    """Each list the code used to write by hand, now ``names(tag)``, in registry order."""
    import pytest

    from heavecomp._validation import HeavecompInputError
    from heavecomp.bench.engine import BENCH_CONTROLLERS
    from heavecomp.controllers import DERIVED_TAGS, TAGS, ControllerSpec, names
    from heavecomp.readme import REPRODUCE_CONTROLLERS
    from heavecomp.scenarios import CONTROLLER_NAMES

    paper = ("pid", "pid-smith", "pid-smith-ar", "oracle")
    assert names("paper") == paper == CONTROLLER_NAMES == AHC_BENCH.controllers
    bench = ("pid", "pid-smith", "pid-smith-ar", "recommended", "oracle")
    assert names("bench") == bench == REPRODUCE_CONTROLLERS == BENCH_CONTROLLERS == cli.REPRODUCE
    assert names("study") == ("pid-smith-ar", "recommended")
    assert names("simulation-only") == ("wiener", "oracle")
    assert names("live") == LIVE_CONTROLLERS
    assert set(names("live")) | set(names("simulation-only")) == set(names())
    assert names() == tuple(CONTROLLERS)
    assert set(TAGS).isdisjoint(DERIVED_TAGS)
    with pytest.raises(HeavecompInputError, match="unknown controller tag 'papr'"):
        names("papr")
    # tags are data: a spec of your own has none, and only the declared kinds are taken
    assert ControllerSpec().tags == frozenset() and ControllerSpec(tags=["paper"]).has("paper")
    with pytest.raises(HeavecompInputError, match="follows from the reference"):
        ControllerSpec(tags={"live"})
    with pytest.raises(HeavecompInputError, match="tags must be a set"):
        ControllerSpec(tags="paper")
    with pytest.raises(HeavecompInputError, match="'best' is not one of"):
        ControllerSpec(tags={"best"})


def test_one_default_controller_for_simulate_live_and_the_rig() -> None:
    import inspect

    from heavecomp.controllers import DEFAULT_CONTROLLER
    from heavecomp.live.runtime import make_controller
    from heavecomp.rig import Rig

    assert DEFAULT_CONTROLLER in LIVE_CONTROLLERS  # it can run a winch
    assert Rig.default().controller.name == DEFAULT_CONTROLLER  # simulate's, via the rig
    assert inspect.signature(make_controller).parameters["name"].default == DEFAULT_CONTROLLER
    live = cli._build_parser().parse_args(["live"])
    assert live.controller == DEFAULT_CONTROLLER


def _option(parser, command: str, option: str):
    """The argparse action of ``option`` of sub-command ``command``."""
    import argparse

    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return next(a for a in sub.choices[command]._actions if option in a.option_strings)


def test_help_texts_list_the_registry() -> None:
    from heavecomp.controllers import DEFAULT_CONTROLLER, names

    p = cli._build_parser()
    simulate = _option(p, "simulate", "--controller").help
    assert simulate.endswith("one of " + ", ".join(names()))
    assert f"the rig's, {DEFAULT_CONTROLLER}" in simulate
    live = _option(p, "live", "--controller").help
    assert "one of " + ", ".join(LIVE_CONTROLLERS) in live
    assert all(n in live for n in names("simulation-only"))
    op = _option(p, "operability", "--controllers")
    assert op.default == ",".join(names("study")) and ", ".join(names()) in op.help
