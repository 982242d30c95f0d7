"""The package's memo caches, in one place: list, inspect and clear them.

heavecomp remembers a few expensive, pure results so that repeated runs do not
recompute them: the crane-tip motion of a (sea, seed, vessel, ...)
(:mod:`heavecomp.motion`) and the Wiener predictor of a sea
(:mod:`heavecomp.simulation.signals`), the discretised drives and plants of a winch
(:mod:`heavecomp.plant`), the AR fits of training samples
(:mod:`heavecomp.control.reference`), its PID tunings (:mod:`heavecomp.control.build`,
:mod:`heavecomp.control.tuning`), and the default vessel and its RAO table
(:mod:`heavecomp.vessel`). Each is a :class:`heavecomp._cache.Memo` keyed on every
argument of the call, the vessel included, and registered here under a name;
a memo exists once its module is imported.

Examples
--------
>>> import heavecomp.caches as caches
>>> import heavecomp.simulation.signals   # registers "tip_motion" and "wiener_predictor"
>>> caches.clear("tip_motion")            # forget some cached results
>>> caches.info()["tip_motion"].currsize
0
>>> caches.clear()                        # or all of them
"""

from __future__ import annotations

from heavecomp._cache import Caches, Memo, MemoInfo

__all__ = ["CACHES", "Caches", "Memo", "MemoInfo", "clear", "info", "names"]

#: The memos of the package (register one with ``CACHES.memo(name, maxsize)``).
CACHES = Caches()


def clear(*names: str) -> None:
    """Forget cached results: of the named caches, or of every one if none is named.

    Parameters
    ----------
    *names : str
        Cache names (:func:`names`), e.g. ``"tip_motion"``.

    Raises
    ------
    KeyError
        A name that is not registered (its module not imported, or a typo).
    """
    CACHES.clear(*names)


def info() -> dict[str, MemoInfo]:
    """Hits, misses, maximum and current size of every registered cache, by name."""
    return CACHES.info()


def names() -> tuple[str, ...]:
    """Names of the caches registered so far (their modules imported), sorted."""
    return CACHES.names()
