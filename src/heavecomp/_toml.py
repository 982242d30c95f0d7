"""Reading a user's TOML file (rig, criteria): one clear line for every way it can fail."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from heavecomp._validation import HeavecompInputError

__all__ = ["load_toml"]

T = TypeVar("T")


def load_toml(path: Path | str, what: str, example: str, missing_hint: str,
              parse: Callable[[dict[str, Any], str], T]) -> T:
    """``parse(data, source)`` of the TOML file ``path``; every error one line with the path.

    Parameters
    ----------
    path : path-like
        The file.
    what : str
        What it is, for the messages ("rig", "criteria").
    example : str
        A file name for the folder hint ("rig.toml").
    missing_hint : str
        How to write one, for a missing file.
    parse : callable
        The document's parser; its :class:`HeavecompInputError` gets the path prefixed.
    """
    import tomllib

    from heavecomp._validation import require_path

    path = require_path(f"the {what} file", path)  # a name too long: one line, not OSError
    if path.is_dir():
        raise HeavecompInputError(f"{path} is a folder; give the {what} file"
                                  f" (e.g. {path}/{example})")
    if not path.is_file():
        raise HeavecompInputError(f"{what} file not found: {path}; {missing_hint}")
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise HeavecompInputError(f"{path}: not valid TOML ({exc})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise HeavecompInputError(f"{path}: cannot read ({exc})") from None
    try:
        return parse(data, str(path))
    except HeavecompInputError as exc:
        raise HeavecompInputError(f"{path}: {exc}") from None
