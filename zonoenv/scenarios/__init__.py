"""Shipped scenarios (``*.toml`` in this folder) and scenario generators."""

from __future__ import annotations

from zonoenv.scenario import register_generator
from zonoenv.scenarios.generators import circle_swap, random_scenario

register_generator("circle_swap", circle_swap)
register_generator("random", random_scenario)

__all__ = ["circle_swap", "random_scenario"]
