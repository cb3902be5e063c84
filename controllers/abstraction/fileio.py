"""Moved to :mod:`zonoenv.fileio`, the project's one atomic write and bounded read.

These names stay importable from here for code written against the old module.
"""

from __future__ import annotations

from zonoenv.fileio import STALE_SECONDS, atomic_write, clean_stale_temps, temp_path

__all__ = ["STALE_SECONDS", "atomic_write", "clean_stale_temps", "temp_path"]
