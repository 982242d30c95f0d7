"""Memory budget of a job, checked before the work starts (issue 11, "one validation layer").

A command estimates what its code path will allocate (:func:`require_memory`) and
refuses, with one line quoting the estimate and the memory available, a job that
cannot fit. The available memory is ``MemAvailable`` of ``/proc/meminfo`` (Linux), else
``os.sysconf`` (available physical pages times the page size); where neither can be
read, nothing is refused.
"""

from __future__ import annotations

import os
from pathlib import Path

from heavecomp._validation import HeavecompInputError

__all__ = ["available_memory", "format_bytes", "require_memory", "MEMORY_SHARE"]

#: Share of the available memory a job may plan to use [-]: the rest is the headroom
#: for the interpreter, the libraries and estimate error.
MEMORY_SHARE = 0.8


def available_memory() -> int | None:
    """Memory available to a new job [bytes], or None where it cannot be read."""
    try:
        for line in Path("/proc/meminfo").read_text(encoding="ascii").splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):
        return None


def format_bytes(n: float) -> str:
    """``n`` bytes as a short figure in binary units (``"3.4 TiB"``)."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024.0 or unit == "PiB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{n:.0f} B"
        n /= 1024.0
    raise AssertionError("unreachable")  # pragma: no cover


def require_memory(what: str, need: float, detail: str, hint: str,
                   available: int | None = None) -> None:
    """Refuse a job whose estimate ``need`` [bytes] exceeds the memory it may use.

    Parameters
    ----------
    what : str
        The options that drive the estimate, as typed (``"--hours 1e6"``).
    need : float
        The estimate [bytes].
    detail : str
        What the estimate is made of (``"600 000 000 samples of traces"``).
    hint : str
        What to do instead.
    available : int, optional
        Memory available [bytes] (default: :func:`available_memory`).

    Raises
    ------
    HeavecompInputError
        ``need`` > :data:`MEMORY_SHARE` of the available memory.
    """
    avail = available_memory() if available is None else available
    if avail is None or need <= MEMORY_SHARE * avail:
        return
    raise HeavecompInputError(
        f"{what}: needs about {format_bytes(need)} of memory ({detail}), {format_bytes(avail)}"
        f" available; {hint}")
