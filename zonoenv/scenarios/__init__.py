"""Shipped scenarios (``*.toml`` in this folder) and scenario generators.

Generators: ``circle_swap`` and ``random`` (:mod:`.generators`), and the
families ``maze``, ``doorways``, ``corridor``, ``junction``
(:mod:`.families`), ``packed`` and ``staggered`` (:mod:`.crowds`).
"""

from __future__ import annotations

from zonoenv.scenario import register_generator
from zonoenv.scenarios.crowds import packed, staggered
from zonoenv.scenarios.families import corridor, doorways, junction, maze
from zonoenv.scenarios.generators import circle_swap, random_scenario

FAMILIES = {
    "maze": maze,
    "doorways": doorways,
    "corridor": corridor,
    "junction": junction,
    "packed": packed,
    "staggered": staggered,
}
"""The scenario families of issue 9, by the name they load under."""

register_generator("circle_swap", circle_swap)
register_generator("random", random_scenario)
for _name, _fn in FAMILIES.items():
    register_generator(_name, _fn)

__all__ = [
    "FAMILIES",
    "circle_swap",
    "corridor",
    "doorways",
    "junction",
    "maze",
    "packed",
    "random_scenario",
    "staggered",
]
