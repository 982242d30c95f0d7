"""Shared fixtures.

``tip_vessel``: the crane vessel the simulated crane-tip motion is made with.
The default vessel's data files (``heavecomp/data/default_vessel.json`` and the
BEM RAO table) may not be shipped yet; closed-loop tests must not depend on
them. If they are missing, ``CraneVessel.default`` *as seen by*
:mod:`heavecomp.simulation.signals` is replaced by a heave-only stand-in built
from :func:`heavecomp.vessel.parametric_rao`; if they are present, the real
vessel is used. Either way the ``tip_motion`` cache is cleared before and
after, so that no motion made with one vessel leaks into a test using the other.
"""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest

import heavecomp.simulation.signals as signals
from heavecomp.vessel import parametric_rao

_DATA_FILES = ("default_vessel.json", "default_vessel_raos.csv")


def default_vessel_data_present() -> bool:
    """True if the default vessel's data files are shipped with the package."""
    root = resources.files("heavecomp") / "data"
    return all((root / name).is_file() for name in _DATA_FILES)


class HeaveOnlyVessel:
    """Stand-in vessel: the crane tip moves with the parametric heave RAO only."""

    name = "heave-only parametric stand-in (tests)"

    def tip_transfer(self, omega: np.ndarray | float, heading: float) -> np.ndarray:
        return parametric_rao(omega, heading)[0]


class _StandInCraneVessel:
    """Replaces the ``CraneVessel`` name inside :mod:`heavecomp.simulation.signals` only."""

    @classmethod
    def default(cls) -> HeaveOnlyVessel:
        return HeaveOnlyVessel()


@pytest.fixture(scope="module")
def tip_vessel():
    """Make ``heavecomp.simulation.signals.tip_motion`` work with or without the data files.

    Module-scoped so that a test module can cache closed-loop runs across its
    tests; only the ``signals`` module's reference is patched, so
    ``heavecomp.vessel.CraneVessel.default`` itself (tested in test_vessel.py)
    is untouched.
    """
    signals.tip_motion.cache_clear()
    with pytest.MonkeyPatch.context() as mp:
        if not default_vessel_data_present():
            mp.setattr(signals, "CraneVessel", _StandInCraneVessel)
        yield signals.CraneVessel.default()
        signals.tip_motion.cache_clear()
