"""Input validation shared by every parameter dataclass and the CLI.

Every check raises :class:`HeavecompInputError` with one line that names the
field, the value it got and what is allowed, so that the CLI can print it and
exit with status 2 without a traceback.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

__all__ = [
    "HeavecompInputError",
    "require_finite",
    "require_positive",
    "require_nonnegative",
    "require_range",
    "require_choice",
    "require_finite_array",
    "quote",
]

#: Longest echo of a user's value in a message (characters, before the ellipsis).
QUOTE_MAX = 60


class HeavecompInputError(ValueError):
    """Bad input from a user: a value out of range, an unknown name, a bad file."""


def quote(value: object, limit: int = QUOTE_MAX) -> str:
    """A user's value as it may be echoed in a one-line message.

    ``repr``-style: control and other non-printable characters are escaped
    (``'\\x1b'``, ``'\\n'``), bytes are decoded as UTF-8 with replacement first, a
    value that is not text is shown as its ``repr`` (``0``, ``[1.0, 2.0]``), and one
    longer than ``limit`` characters is cut with ``...`` and its length.

    Parameters
    ----------
    value : object
        What the user wrote (a cell, an option's text, a key).
    limit : int
        Longest text kept [characters].

    Returns
    -------
    str
        The quoted text, safe to print to a terminal, never more than ``limit + 30``
        characters.
    """
    if isinstance(value, bytes | bytearray):
        value = bytes(value).decode("utf-8", errors="replace")
    if not isinstance(value, str):  # a number, a list, ...: its repr (escapes its strings)
        text = repr(value)
        return text if len(text) <= limit else text[:limit] + f"... ({len(text)} characters)"
    if len(value) > limit:
        return repr(value[:limit])[:-1] + f"...' ({len(value)} characters)"
    return repr(value)


def require_finite(name: str, value: float) -> float:
    """Return ``value`` as float, or raise if it is not a finite number."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise HeavecompInputError(f"{name} must be a number, got {quote(value)}") from None
    if not math.isfinite(v):
        raise HeavecompInputError(f"{name} must be a finite number, got {value!r}")
    return v


def require_positive(name: str, value: float) -> float:
    """Return ``value`` as float, or raise unless it is finite and > 0."""
    v = require_finite(name, value)
    if v <= 0.0:
        raise HeavecompInputError(f"{name} must be > 0, got {value!r}")
    return v


def require_nonnegative(name: str, value: float) -> float:
    """Return ``value`` as float, or raise unless it is finite and >= 0."""
    v = require_finite(name, value)
    if v < 0.0:
        raise HeavecompInputError(f"{name} must be >= 0, got {value!r}")
    return v


def require_range(
    name: str,
    value: float,
    lo: float,
    hi: float,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
) -> float:
    """Return ``value`` as float, or raise unless it lies in the given interval."""
    v = require_finite(name, value)
    bad_lo = v <= lo if lo_open else v < lo
    bad_hi = v >= hi if hi_open else v > hi
    if bad_lo or bad_hi:
        left = "(" if lo_open else "["
        right = ")" if hi_open else "]"
        raise HeavecompInputError(f"{name} must be in {left}{lo:g}, {hi:g}{right}, got {value!r}")
    return v


def require_choice(name: str, value: str, choices: Iterable[str]) -> str:
    """Return ``value``, or raise unless it is one of ``choices``."""
    options = list(choices)
    if value not in options:
        raise HeavecompInputError(
            f"unknown {name} {quote(value)}; choose one of: {', '.join(options)}"
        )
    return value


def require_finite_array(name: str, values: object) -> np.ndarray:
    """Return ``values`` as a float array, or raise if any element is NaN or infinite."""
    arr = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(arr)):
        n_bad = int(np.count_nonzero(~np.isfinite(arr)))
        raise HeavecompInputError(f"{name} contains {n_bad} NaN or infinite value(s)")
    return arr
