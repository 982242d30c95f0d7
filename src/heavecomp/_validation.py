"""Input validation shared by every parameter dataclass and the CLI.

Every check raises :class:`HeavecompInputError` with one line that names the
field, the value it got and what is allowed, so that the CLI can print it and
exit with status 2 without a traceback.
"""

from __future__ import annotations

import math
import os
import stat
from collections.abc import Iterable
from pathlib import Path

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
    "show_path",
    "require_path",
    "require_input_path",
    "require_output_path",
]

#: Longest echo of a user's value in a message (characters, before the ellipsis).
QUOTE_MAX = 60
#: Longest echo of a path in a message [characters]; a longer one keeps its two ends.
PATH_SHOWN = 100
#: Longest name of one file or folder [bytes]: NAME_MAX of Linux (ext4, XFS, btrfs) and
#: macOS (APFS); a longer one fails with ENAMETOOLONG whatever the folder.
NAME_MAX = 255
#: Longest path a system call takes [bytes]: Linux's PATH_MAX, 4096 with its closing NUL.
PATH_MAX = 4096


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


# --- paths ---------------------------------------------------------------------
def show_path(path: object) -> str:
    """A path as echoed in a one-line message.

    Control and other non-printable characters are escaped (``\\x1b``); a path longer
    than :data:`PATH_SHOWN` characters keeps its first and last 45 and says its length,
    so that the file's own name stays in view.
    """
    text = os.fsdecode(path) if isinstance(path, bytes | os.PathLike) else str(path)
    text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
    if len(text) <= PATH_SHOWN:
        return text
    return f"{text[:45]}...{text[-45:]} ({len(text)} characters)"


def _path_bytes(text: str) -> bytes:
    try:
        return os.fsencode(text)
    except UnicodeEncodeError:  # a lone surrogate: as many bytes as UTF-8 would need
        return text.encode("utf-8", errors="surrogatepass")


def require_path(option: str, path: object) -> Path:
    """``path`` as a :class:`~pathlib.Path`, or raise if no system call could take it.

    Refused, with one line naming ``option``: an empty path, a NUL character, a file or
    folder name longer than :data:`NAME_MAX` bytes, a whole path of :data:`PATH_MAX`
    bytes or more (each would raise ``OSError: [Errno 36] File name too long`` or
    ``ValueError: embedded null byte`` on first use). Lengths are counted in bytes of
    the file system's encoding (UTF-8: an accented letter is 2).

    Parameters
    ----------
    option : str
        What named the path, as the user wrote it (``--rig``, ``init FILE``).
    path : str or path-like
        The path.

    Returns
    -------
    pathlib.Path
    """
    text = os.fsdecode(path) if isinstance(path, bytes | os.PathLike) else str(path)
    if not text:
        raise HeavecompInputError(f"{option}: the path is empty; give a file or folder")
    if "\0" in text:
        raise HeavecompInputError(f"{option}: the path {show_path(text)} holds a NUL"
                                  " character, which no file name can; remove it")
    raw = _path_bytes(text)
    seps = {os.sep, os.altsep} - {None}
    names = [raw]
    for sep in seps:
        names = [part for name in names for part in name.split(sep.encode())]
    longest = max(names, key=len)
    if len(longest) > NAME_MAX:
        shown = show_path(os.fsdecode(longest))
        raise HeavecompInputError(
            f"{option}: the name {shown} is {len(longest)} bytes long; a file or folder"
            f" name has at most {NAME_MAX} bytes (NAME_MAX): shorten it")
    if len(raw) >= PATH_MAX:
        raise HeavecompInputError(
            f"{option}: the path {show_path(text)} is {len(raw)} bytes long; the system"
            f" takes at most {PATH_MAX - 1} bytes (PATH_MAX {PATH_MAX}, its closing NUL"
            " included): give a shorter path (a relative one from a nearer folder)")
    return Path(text)


def _stat(option: str, path: Path, doing: str) -> os.stat_result | None:
    """``path``'s stat, None if it does not exist, or one line for any other error
    (``doing``: what could not be done, "cannot read x")."""
    try:
        return path.stat()
    except FileNotFoundError:
        return None
    except NotADirectoryError:
        raise HeavecompInputError(f"{option}: {doing}: a folder on the way is a file; give"
                                  " a path whose folders are folders") from None
    except OSError as exc:
        raise HeavecompInputError(f"{option}: {doing}: {exc.strerror or exc}") from None


def require_input_path(option: str, path: object, *, folder: bool = False,
                       hint: str = "", example: str = "") -> Path:
    """``path`` as a :class:`~pathlib.Path` of an existing file (or folder), or raise.

    One line naming ``option`` when :func:`require_path` refuses it, when nothing is
    there (``file not found``, then ``hint``), when it is a folder where a file is
    read (a file where a folder is), or when it cannot be looked at (permission).

    Parameters
    ----------
    option : str
        What named the path (``--input``, ``--rig``).
    path : str or path-like
        The path.
    folder : bool
        Whether a folder is read (default: a file).
    hint : str
        How to get one, appended to the "not found" line (``write one with ...``).
    example : str
        A file name for the "is a folder" line (``rig.toml``: give ``FOLDER/rig.toml``).
    """
    p = require_path(option, path)
    shown = show_path(p)
    st = _stat(option, p, f"cannot read {shown}")
    what = "folder" if folder else "file"
    if st is None:
        raise HeavecompInputError(f"{option}: {what} not found: {shown}"
                                  + (f"; {hint}" if hint else ""))
    if folder and not stat.S_ISDIR(st.st_mode):
        raise HeavecompInputError(f"{option}: {shown} is a file; give a folder")
    if not folder and stat.S_ISDIR(st.st_mode):
        eg = f" (e.g. {show_path(p / example)})" if example else ""
        raise HeavecompInputError(f"{option}: {shown} is a folder; give a file{eg}")
    return p


def require_output_path(option: str, path: object, *, folder: bool = True,
                        example: str = "") -> Path:
    """``path`` as a :class:`~pathlib.Path` that a file (or folder) can be written to.

    One line naming ``option`` when :func:`require_path` refuses it, when a file
    stands where a folder is written (a folder where a file is), or when a folder on
    the way is a file. A path that does not exist yet is fine: it is created later.

    Parameters
    ----------
    option : str
        What named the path (``--out``, ``init FILE``).
    path : str or path-like
        The path.
    folder : bool
        Whether a folder is written (default) or a file.
    example : str
        A file name for the "is a folder" line of a file written.
    """
    p = require_path(option, path)
    shown = show_path(p)
    st = _stat(option, p, f"cannot create output folder {shown}" if folder
               else f"cannot write {shown}")
    if st is None:
        return p
    if folder and not stat.S_ISDIR(st.st_mode):
        raise HeavecompInputError(f"{option}: {shown} is a file; give a folder (it is"
                                  " created if missing)")
    if not folder and stat.S_ISDIR(st.st_mode):
        eg = f", e.g. {show_path(p / example)}" if example else ""
        raise HeavecompInputError(f"{option}: {shown} is a folder; give the file to"
                                  f" write{eg}")
    return p
