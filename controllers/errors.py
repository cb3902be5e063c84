"""The controllers package's exception classes.

Errors a user can cause (a bad problem file, a damaged controller file, an
unrealisable task) are typed, and their messages say what and where.
"""

from __future__ import annotations

from zonoenv.errors import ZonoEnvError


def format_bytes(n: float) -> str:
    """``n`` bytes in words: ``"1.5 GiB"`` (memory-limit messages)."""
    n = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} PiB"  # pragma: no cover


class ControllerError(ZonoEnvError):
    """Base class of the controllers package's errors."""


class ProblemError(ControllerError, ValueError):
    """A PROBLEM.toml (or problem dict) is invalid; names the key and the value."""

    def __init__(self, key: str, value: object, reason: str, source: str | None = None):
        self.key = key
        self.value = value
        self.reason = reason
        self.source = source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{key}: {reason}, got {value!r}")


class ControllerFileError(ControllerError, OSError):
    """A controller file cannot be used; the subclass says why."""


class TruncatedControllerError(ControllerFileError):
    """The file ends early (an interrupted write, a partial copy)."""


class CorruptControllerError(ControllerFileError):
    """The file's content does not match its checksum, or its arrays are malformed."""


class ForeignFileError(ControllerFileError):
    """The file is not a zonoenv controller at all."""


class StaleControllerError(ControllerFileError):
    """The file is a zonoenv controller, but of another format version, or was
    produced by other inputs or code than the caller expects."""


class MemoryLimitError(ControllerError, ValueError):
    """The work asked for would need more memory than the limit allows.

    Raised before the allocation, from an estimate of the sizes involved (see
    :mod:`controllers.abstraction.limits`; the limit is ``ZONOENV_MEMORY_LIMIT``).

    Attributes:
        field: what sets the size (``"abstraction.state_eta"``, ``"shape"``, ...).
        value: its value.
        estimate: estimated bytes.
        limit: the limit in bytes.
    """

    def __init__(
        self,
        field: str,
        value: object,
        estimate: int,
        limit: int,
        source: str | None = None,
        reason: str = "set ZONOENV_MEMORY_LIMIT to change it",
    ):
        self.field = field
        self.value = value
        self.estimate = int(estimate)
        self.limit = int(limit)
        where = f"{source}: " if source else ""
        super().__init__(
            f"{where}{field}: would need about {format_bytes(estimate)} of memory, over the "
            f"limit of {format_bytes(limit)} ({reason}), "
            f"got {value!r}"
        )


class ControllerTooLargeError(ControllerFileError, MemoryLimitError):
    """A controller file whose header claims arrays larger than the memory limit."""


class UntrustedCheckpointError(ControllerError, ValueError):
    """A checkpoint format that runs code when loaded (a pickle) was given without
    ``trusted=True``."""


class CheckpointError(ControllerError, ValueError):
    """A policy checkpoint file is malformed or of another format."""


class CheckpointNotFoundError(CheckpointError, FileNotFoundError):
    """A policy checkpoint file does not exist."""


class NotWinningError(ControllerError, ValueError):
    """``get_control`` was asked for a state outside the winning domain."""


class RealisabilityError(ControllerError, ValueError):
    """A robot's task fails Lemma 1 of the paper: no admissible route exists.

    Attributes:
        robot: index of the robot in ``scenario.robots``.
        cell: id of the covering cell where the route fails, or ``None`` when the
            failure is not at one cell (the start or the goal lies in no free cell,
            or no path joins them in the graph).
        reason: what fails there, in words.
    """

    def __init__(self, robot: int, cell: int | None, reason: str):
        self.robot = robot
        self.cell = cell
        self.reason = reason
        where = f" at cell {cell}" if cell is not None else ""
        super().__init__(f"robot {robot}: task not realisable{where}: {reason}")
