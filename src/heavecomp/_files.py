"""Writing files so that a reader never sees half of one: temp name, then rename."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from heavecomp._validation import HeavecompInputError

__all__ = ["write_text_atomic"]


def _umask() -> int:
    """The process's file mode creation mask (read without changing it for long)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_text_atomic(path: Path | str, text: str) -> None:
    """Write ``text`` to ``path`` atomically (a temporary file in the same folder, renamed).

    Raises
    ------
    HeavecompInputError
        One line if the folder is missing or not writable.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise HeavecompInputError(
            f"cannot write {path}: {exc.strerror} (folder {folder}); choose a writable folder"
        ) from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(tmp, 0o666 & ~_umask())  # as an ordinary open() would have made it
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise HeavecompInputError(f"cannot write {path}: {exc.strerror}") from None
