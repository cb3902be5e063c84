"""The package's exception classes.

Every error a user can cause by bad input derives from :class:`ZonoEnvError`,
and its message names the field (or argument) and the offending value.
"""

from __future__ import annotations

import errno


class ZonoEnvError(Exception):
    """Base class of every zonoenv error."""


class ScenarioError(ZonoEnvError, ValueError):
    """A scenario file or object is invalid.

    Attributes:
        field: the dotted field path, e.g. ``"robots[1].start"``.
        value: the offending value.
    """

    def __init__(self, field: str, value: object, reason: str, source: str | None = None):
        self.field = field
        self.value = value
        self.reason = reason
        self.source = source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{field}: {reason}, got {value!r}")


class ActionError(ZonoEnvError, ValueError):
    """An action passed to ``step`` is invalid (the env is left unchanged)."""


class EnvStateError(ZonoEnvError, RuntimeError):
    """The env was used out of order (``step`` before ``reset``, ...)."""


class DependencyNotInstalled(ZonoEnvError, ImportError):
    """An optional dependency is missing; the message says what to install."""


class OptionError(ZonoEnvError, ValueError):
    """An option of the env (``parallel_env(..., name=value)``) has a bad value.

    A ``ValueError`` too, so code that caught ``ValueError`` before keeps working.
    """


class FileRefusedError(ZonoEnvError, OSError):
    """A path the project will not read or write as asked (see :mod:`zonoenv.fileio`).

    An ``OSError`` too (with ``errno``, ``strerror`` and ``filename``), so code that
    handles file errors handles these.

    Attributes:
        path: the path refused.
        reason: why, in words.
    """

    errno_code = errno.EPERM

    def __init__(self, path: str, reason: str):
        self.path = path
        self.reason = reason
        super().__init__(self.errno_code, reason, path)

    def __str__(self) -> str:
        return f"{self.path}: {self.reason}"


class LinkRefusedError(FileRefusedError):
    """A symbolic link where links are not followed, or a path outside its folder."""

    errno_code = errno.ELOOP


class NotRegularFileError(FileRefusedError):
    """A folder, FIFO, device or socket where a regular file is needed."""

    errno_code = errno.EISDIR


class FileTooLargeError(FileRefusedError):
    """A file larger than the bytes a reader accepts.

    Attributes:
        size: the file's bytes (at least this many if it grew while read).
        limit: the most bytes accepted.
    """

    errno_code = errno.EFBIG

    def __init__(self, path: str, size: int, limit: int, grew: bool = False):
        self.size = int(size)
        self.limit = int(limit)
        reason = (
            f"grew while read past the limit of {self.limit} bytes"
            if grew
            else f"has {self.size} bytes, more than the limit of {self.limit}"
        )
        super().__init__(path, reason)
