"""Typed errors of the abstraction pipeline (re-exported from :mod:`controllers.errors`)."""

from __future__ import annotations

from controllers.errors import ControllerError, RealisabilityError

__all__ = ["ControllerError", "RealisabilityError"]
