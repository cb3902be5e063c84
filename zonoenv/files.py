"""Reading user files safely, and naming the files we write.

:func:`read_text` reads a scenario file: regular files only (a FIFO, a device
such as ``/dev/zero`` or a folder is refused without blocking), at most
``max_bytes``, UTF-8 only; every failure is a
:class:`~zonoenv.errors.ScenarioError` naming the path.

:func:`safe_stem` turns text from data (a scenario's ``name``) into a file
name that cannot leave its folder: no path separators, no ``..``, no NUL or
control characters, not empty, at most 100 characters. Output paths are built
as ``out_dir / safe_stem(...)`` and nothing else.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from zonoenv.errors import FileTooLargeError, NotRegularFileError, ScenarioError
from zonoenv.fileio import read_bounded

_UNSAFE = re.compile(r"[^A-Za-z0-9._+=-]+")
_DOTS = re.compile(r"\.{2,}")
_MAX_STEM = 100


def read_text(path: str | os.PathLike[str], max_bytes: int, field: str = "<file>") -> str:
    """The UTF-8 text of the regular file ``path``, of at most ``max_bytes`` bytes.

    Read with :func:`zonoenv.fileio.read_bounded` (no blocking on a FIFO, memory
    for the file's real size).

    Raises:
        ScenarioError: not a regular file, unreadable, larger than ``max_bytes``,
            or not UTF-8; the message names the path.
    """
    text = os.fspath(path)
    try:
        data = read_bounded(text, max_bytes)
    except FileTooLargeError as err:
        raise ScenarioError(field, text, f"{err.reason} (zonoenv.limits max_file_bytes)") from None
    except NotRegularFileError:
        why = "is not a regular file (a FIFO, device or folder)"
        raise ScenarioError(field, text, why) from None
    except (OSError, ValueError) as err:  # ValueError: NUL in the path
        reason = getattr(err, "strerror", None) or str(err)
        raise ScenarioError(field, text, f"cannot be read ({reason})") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ScenarioError(
            field,
            text,
            f"is not UTF-8 text (byte {err.start}: {data[err.start : err.start + 1]!r})",
        ) from None


def safe_stem(text: object, fallback: str = "scenario") -> str:
    """A file name (without suffix) from ``text`` that stays in its folder.

    Runs of characters other than letters, digits and ``._+=-`` become ``_``, and
    so do runs of dots (no ``..``); leading and trailing dots and underscores are
    dropped (no hidden files); at most 100 characters; ``fallback`` when nothing
    is left.
    """
    stem = _DOTS.sub("_", _UNSAFE.sub("_", str(text)))
    stem = stem.strip("._")[:_MAX_STEM].strip("._")
    return stem or fallback


def output_path(out_dir: str | os.PathLike[str], stem: object, suffix: str) -> Path:
    """``out_dir / (safe_stem(stem) + suffix)``: always a direct child of ``out_dir``."""
    path = Path(out_dir) / f"{safe_stem(stem)}{suffix}"
    if path.parent != Path(out_dir):  # pragma: no cover - safe_stem has no separators
        raise ValueError(f"output_path: {stem!r} leaves {out_dir}")
    return path


__all__ = ["output_path", "read_text", "safe_stem"]
