"""The package's exception classes.

Every error a user can cause by bad input derives from :class:`ZonoEnvError`,
and its message names the field (or argument) and the offending value.
"""

from __future__ import annotations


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
