"""The rich console every table is printed on: as wide as the terminal, or not wrapped
at all when the output goes to a file or a pipe."""

from __future__ import annotations

import sys
from typing import Any

__all__ = ["console"]


def console(stderr: bool = False) -> Any:
    """A :class:`rich.console.Console` that follows the terminal's width (200 columns,
    so that nothing wraps, when the stream is not a terminal)."""
    from rich.console import Console

    stream = sys.stderr if stderr else sys.stdout
    return Console(stderr=stderr) if stream.isatty() else Console(stderr=stderr, width=200)
