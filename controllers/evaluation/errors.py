"""The benchmark harness's exception class."""

from __future__ import annotations

from controllers.errors import ControllerError


class BenchError(ControllerError, ValueError):
    """Bad benchmark input (a CLI option, a policy or scenario name, an output folder
    of another sweep); the message names the option and the value."""


__all__ = ["BenchError"]
