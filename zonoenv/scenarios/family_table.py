"""The scenario families by the name they load under (:data:`FAMILIES`).

A module of its own so that a generator built on the families
(:mod:`zonoenv.scenarios.tasks`) reads the table without importing the package that
imports it.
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
