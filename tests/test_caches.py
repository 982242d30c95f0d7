"""Tests of heavecomp._cache and heavecomp.caches: memo objects keyed on every argument."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import threading

import pytest

import heavecomp.caches as caches
from heavecomp._cache import Caches, Memo, MemoInfo


def _counting(calls: list):
    def f(a: int, b: int = 2, *, c: int = 3) -> tuple[int, int, int]:
        calls.append((a, b, c))
        return (a, b, c)

    return f


def test_memo_keys_on_the_bound_arguments_defaults_filled_in() -> None:
    calls: list = []
    m = Memo(_counting(calls), maxsize=8)
    first = m(1)
    # the same call spelled three more ways: one entry
    assert m(1, 2) is first and m(a=1, b=2, c=3) is first and m(1, c=3) is first
    assert calls == [(1, 2, 3)]
    assert m(1, c=4) == (1, 2, 4) and len(calls) == 2
    assert m.info() == MemoInfo(hits=3, misses=2, maxsize=8, currsize=2)
    assert m.__wrapped__(1) == (1, 2, 3) and len(calls) == 3  # the uncached function
    assert m.__name__ == "f" and m.name == "_counting.<locals>.f"


def test_memo_drops_the_least_recently_used_first() -> None:
    calls: list = []
    m = Memo(_counting(calls), maxsize=2)
    m(1), m(2), m(1), m(3)  # 2 is the least recently used when 3 comes in
    assert m.info().currsize == 2
    m(1)
    assert len(calls) == 3  # 1 was kept
    m(2)
    assert len(calls) == 4  # 2 was dropped


def test_memo_clear_unhashable_and_bad_size() -> None:
    calls: list = []
    m = Memo(_counting(calls), maxsize=4)
    m(1)
    m.clear()
    assert m.info() == MemoInfo(0, 0, 4, 0)
    m(1)
    assert len(calls) == 2
    with pytest.raises(TypeError, match="unhashable"):
        m([1])
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="maxsize"):
            Memo(_counting(calls), maxsize=bad)


def test_memo_is_shared_between_threads() -> None:
    calls: list = []
    m = Memo(_counting(calls), maxsize=64)
    out: list = []
    threads = [threading.Thread(target=lambda: out.append(m(7))) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(r is out[0] for r in out)  # one stored result, whoever computed it
    assert m.info().hits + m.info().misses == 8


def test_caches_list_inspect_and_clear_by_name() -> None:
    reg = Caches()
    calls: list = []

    @reg.memo("one", maxsize=4)
    def one(x: int) -> int:
        calls.append(x)
        return x

    two = reg.add("two", lambda x: -x, maxsize=4)
    one(1), two(1), two(2)
    assert reg.names() == ("one", "two") and reg["two"] is two
    assert reg.info()["two"].currsize == 2
    reg.clear("two")
    assert reg.info()["one"].currsize == 1 and reg.info()["two"].currsize == 0
    with pytest.raises(KeyError, match="no cache 'three'; caches: one, two"):
        reg.clear("one", "three")
    assert reg.info()["one"].currsize == 1  # nothing cleared on a bad name
    reg.clear()
    assert all(i.currsize == 0 for i in reg.info().values())


def test_package_caches_are_registered_in_one_place() -> None:
    import heavecomp.control.reference  # noqa: F401
    import heavecomp.control.tuning  # noqa: F401
    import heavecomp.simulation.setup  # noqa: F401

    assert set(caches.names()) >= {
        "tip_motion", "wiener_predictor", "drive", "plant", "tuned", "robust_tuning",
        "delay_free_drive", "default_rao_table", "default_vessel", "ar_fit",
    }
    assert caches.info() == caches.CACHES.info()
    with pytest.raises(KeyError):
        caches.clear("no-such-cache")


def test_memoised_public_functions_pickle_by_reference() -> None:
    from heavecomp.control.build import robust_tuning, tuned

    for f in (tuned, robust_tuning):
        assert pickle.loads(pickle.dumps(f)) is f


@pytest.mark.usefixtures("default_vessel_data")
def test_tip_motion_keys_on_the_vessel_itself(heave_only_vessel) -> None:
    """No module global decides the vessel: None is the default vessel, keyed as that vessel."""
    from heavecomp.scenarios import AHC_BENCH, bench_scenario
    from heavecomp.simulation.signals import synthesize_tip_motion, tip_motion
    from heavecomp.vessel import CraneVessel

    sc = bench_scenario(AHC_BENCH.cases[1], "displacement", 0)
    args = (sc.sea, 11, sc.system.dt, 500, sc.system.mru.noise_std, 0.5)
    memo = caches.CACHES["tip_motion"]
    a = tip_motion(*args)
    hits = memo.info().hits
    assert CraneVessel.default() is CraneVessel.default()
    assert tip_motion(*args, CraneVessel.default()) is a  # the same key as None
    assert memo.info().hits == hits + 1
    b = tip_motion(*args, heave_only_vessel)  # another vessel: another entry, no patching
    assert b is not a and not (b.z == a.z).all()
    assert tip_motion(*args, heave_only_vessel) is b
    fresh = synthesize_tip_motion(*args)  # the uncached synthesis: the same numbers
    assert fresh is not a and (fresh.z == a.z).all() and (fresh.z_meas == a.z_meas).all()
    assert not a.z.flags.writeable


def test_importing_the_caches_is_light() -> None:
    code = ("import sys, heavecomp.caches; "
            "assert 'numpy' not in sys.modules, 'numpy imported'")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    subprocess.run([sys.executable, "-c", code], check=True, env=env, timeout=120)
