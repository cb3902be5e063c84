"""Shipped scenarios (``*.toml`` in this folder) and scenario generators.

Generators: ``circle_swap`` and ``random`` (:mod:`.generators`), and the
families ``maze``, ``doorways``, ``corridor``, ``junction``
(:mod:`.families`), ``packed`` and ``staggered`` (:mod:`.crowds`); ``tasks``
(:mod:`.tasks`): LTLf tasks drawn on a family's map.

The generators import only :mod:`zonoenv.scenario.model` and
:mod:`zonoenv.scenario.parts`; the catalog (:mod:`zonoenv.scenario.catalog`) reads
:data:`GENERATORS` on first use, so that nothing imports in a circle.
"""

from __future__ import annotations

from zonoenv.scenarios.crowds import packed, staggered
from zonoenv.scenarios.families import corridor, doorways, junction, maze
from zonoenv.scenarios.family_table import FAMILIES
from zonoenv.scenarios.generators import circle_swap, random_scenario
from zonoenv.scenarios.tasks import task_scenario

GENERATORS = {
    "circle_swap": circle_swap,
    "random": random_scenario,
    **FAMILIES,
    "tasks": task_scenario,
}
"""Every shipped generator by the name it loads under (:func:`zonoenv.scenario.load`)."""

__all__ = [
    "FAMILIES",
    "GENERATORS",
    "circle_swap",
    "corridor",
    "doorways",
    "junction",
    "maze",
    "packed",
    "random_scenario",
    "staggered",
    "task_scenario",
]
