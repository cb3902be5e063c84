"""The scenario families by name: one table, re-exported by :mod:`zonoenv.scenarios`.

It lives here so that :mod:`zonoenv.scenarios.tasks` (which draws tasks on a family's
map) reads it without importing the package that imports it (no import cycle).
"""

from __future__ import annotations

from zonoenv.scenarios.crowds import packed, staggered
from zonoenv.scenarios.families import corridor, doorways, junction, maze

FAMILIES = {
    "maze": maze,
    "doorways": doorways,
    "corridor": corridor,
    "junction": junction,
    "packed": packed,
    "staggered": staggered,
}
"""The scenario families of issue 9, by the name they load under."""

__all__ = ["FAMILIES"]
