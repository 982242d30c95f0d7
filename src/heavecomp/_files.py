"""Writing files so that a reader never sees half of one: temp name, then rename."""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from heavecomp._validation import HeavecompInputError

__all__ = ["write_atomic", "write_text_atomic", "json_safe"]


def _umask() -> int:
    """The process's file mode creation mask (read without changing it for long)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_atomic(path: Path | str, write: Callable[[Path], None]) -> None:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it to ``path``.

    The temporary name ends in the real extension, so that writers that infer the
    format from it (matplotlib) still can; the file gets the mode an ordinary ``open``
    would give it. On any error the temporary file is removed and ``path`` is untouched.

    Raises
    ------
    HeavecompInputError
        One line if the folder is missing or not writable.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix,
                                   dir=folder)
    except OSError as exc:
        raise HeavecompInputError(
            f"cannot write {path}: {exc.strerror} (folder {folder}); choose a writable folder"
        ) from None
    os.close(fd)
    try:
        write(Path(tmp))
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise HeavecompInputError(f"cannot write {path}: {exc.strerror}") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text_atomic(path: Path | str, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically (:func:`write_atomic`)."""
    write_atomic(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def json_safe(obj: object) -> object:
    """``obj`` with NaN and infinities (also inside dicts, lists and tuples) as None, so
    that ``json.dumps(..., allow_nan=False)`` writes valid JSON; numpy scalars become
    Python numbers."""
    if hasattr(obj, "item") and not isinstance(obj, dict | list | tuple):
        try:
            obj = obj.item()
        except (TypeError, ValueError):
            pass
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    return obj
