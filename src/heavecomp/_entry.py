"""What every heavecomp command line shares: the parser's one-line errors and the guard
that turns bad input into one line and exit status 2 (standard library only, so that
``--help`` stays fast)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from heavecomp._validation import HeavecompInputError

__all__ = ["Parser", "run_guarded"]


def out_folder(text: str) -> Path:
    """An ``--out`` folder: a non-empty path (``''`` would silently mean the current one)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must not be empty; give a folder, e.g. --out results")
    return Path(text)


class Parser(argparse.ArgumentParser):
    """argparse that reports a usage error as one line and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"heavecomp: error: {message} (see '{self.prog} --help')\n")


def run_guarded(func: Callable[[argparse.Namespace], int], args: argparse.Namespace) -> int:
    """``func(args)``; bad input is one line on stderr and status 2; SIGINT (Ctrl-C) and
    SIGTERM one line and status 130 and 143 (:mod:`heavecomp._interrupt`)."""
    from heavecomp import _interrupt

    _interrupt.install()
    _interrupt.set_note("")
    _interrupt.mark_interrupted(None)
    try:
        return func(args)
    except HeavecompInputError as exc:
        print(f"heavecomp: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # SIGINT, or SIGTERM (Terminated)
        _interrupt.quiet()  # a second Ctrl-C while the workers are ended: no traceback
        name = "SIGTERM" if isinstance(exc, _interrupt.Terminated) else "SIGINT"
        note = _interrupt.note()
        print(f"heavecomp: interrupted ({name})" + (f"; {note}" if note else ""),
              file=sys.stderr, flush=True)
        status = _interrupt.exit_status(exc)
        _interrupt.mark_interrupted(status)
        return status
    except BrokenPipeError:  # output piped into `head` and the like: stop quietly
        sys.stderr.close()
        return 0
