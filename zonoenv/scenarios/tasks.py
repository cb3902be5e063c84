"""The ``tasks`` generator: LTLf tasks drawn on the families' maps.

``tasks:family=doorways,n_robots=3,seed=0`` takes the family's map, starts and goals
(:mod:`.families`, :mod:`.crowds`), names each robot's goal ``goal_<i>``, draws one
waypoint region ``wp_<i>`` per robot and gives the robot one of the task templates
(:data:`TEMPLATES`), by the seed. A waypoint is a square of side
:data:`WAYPOINT_SIDE` on free ground (at least :data:`CLEARANCE` from obstacles and
walls), clear of every start, goal and other waypoint; a draw whose tasks some robot
cannot satisfy through the free space at the controller's clearance (radius + eps,
:func:`zonoenv.tasks.check.satisfiable_from`) is redrawn. Deterministic in its
arguments.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import shapely

from zonoenv.scenario.model import Scenario
from zonoenv.scenario.parts import AbstractionParams, NamedRegion, Region

TEMPLATES = (
    "F(wp_{i} & F goal_{i})",  # visit the waypoint, then end at the goal
    "(!goal_{i} U wp_{i}) & F goal_{i}",  # the same, never entering the goal before
)
WAYPOINT_SIDE = 0.8  # [m]
CLEARANCE = 0.45  # [m] from a waypoint to obstacles and walls
ATTEMPTS = 40


def task_scenario(family: str = "doorways", seed: int = 0, **params) -> Scenario:
    """A family's map with an LTLf task per robot (see the module docstring).

    Args:
        family: a family of :data:`zonoenv.scenarios.FAMILIES`.
        seed: random seed (``>= 0``): the family's layout and the draws here.
        **params: the family's own parameters (``n_robots``, ``size``, ...).

    Raises:
        ValueError: an unknown family, or no draw fits after :data:`ATTEMPTS`.
    """
    from zonoenv.scenarios.family_table import FAMILIES
    from zonoenv.tasks.check import satisfiable_from
    from zonoenv.tasks.faces import Faces

    if family not in FAMILIES:
        raise ValueError(f"tasks: family must be one of {sorted(FAMILIES)}, got {family!r}")
    base = FAMILIES[family](seed=seed, **params)
    rng = np.random.default_rng([int(seed), 22])
    half = WAYPOINT_SIDE / 2
    ground = base.free_space(CLEARANCE + half)
    goals = [r.goal.polygon for r in base.robots]
    starts = [shapely.Point(r.start[:2]).buffer(0.5) for r in base.robots]
    eps = (base.abstraction or AbstractionParams()).eps
    for _ in range(ATTEMPTS):
        taken = shapely.union_all([*goals, *starts]).buffer(0.3)
        regions = [NamedRegion(f"goal_{i}", r.goal) for i, r in enumerate(base.robots)]
        ok = True
        for i in range(base.n_robots):
            spot = _draw_point(rng, ground.difference(taken.buffer(half)))  # box clear too
            if spot is None:
                ok = False
                break
            x, y = spot
            wp = Region.box(x - half, x + half, y - half, y + half)
            regions.append(NamedRegion(f"wp_{i}", wp))
            taken = taken.union(wp.polygon.buffer(0.3))
        if not ok:
            continue
        robots = tuple(
            replace(r, goal=None, task=TEMPLATES[int(rng.integers(len(TEMPLATES)))].format(i=i))
            for i, r in enumerate(base.robots)
        )
        try:
            s = base.replace(
                name=f"tasks-{base.name}",
                description=f"LTLf tasks (a waypoint, then the goal) on {base.description}",
                regions=tuple(regions),
                robots=robots,
            )
        except ValueError:
            continue
        faces = Faces.build(s.free_space(s.robots[0].radius + eps), _region_set(s))
        if all(
            satisfiable_from(_automaton(r.task), faces, _region_set(s), np.array([r.start[:2]]))
            for r in s.robots
        ):
            return s
    raise ValueError(f"tasks: could not place waypoints on {family} (seed {seed})")


def _draw_point(rng: np.random.Generator, area) -> tuple[float, float] | None:
    """A uniform point of ``area`` (rejection from its bounds), or None if it is empty."""
    if area.is_empty or area.area <= 0:
        return None
    x0, y0, x1, y1 = area.bounds
    for _ in range(200):
        x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
        if area.contains(shapely.Point(x, y)):
            return round(float(x), 3), round(float(y), 3)
    return None


def _region_set(s: Scenario):
    from zonoenv.tasks.labels import RegionSet

    return RegionSet.build(s.regions)


def _automaton(text: str):
    from zonoenv.tasks.cache import automaton

    return automaton(text)


__all__ = ["TEMPLATES", "task_scenario"]
