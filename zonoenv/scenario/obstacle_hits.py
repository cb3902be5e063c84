"""The obstacle tests of the robots' starts and goals, for the scenario validator.

:func:`robot_hits` is one robot's test (two STRtree queries);
:func:`obstacle_hits` is the same for every robot of a scenario in two queries in
all, which :func:`zonoenv.scenario.validate.validate` reads robot by robot, in the
order and after the checks it always made (so the same first error).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import shapely
from shapely.geometry import Point


def robot_hits(r: Any, polys: np.ndarray, tree: shapely.STRtree) -> tuple[bool, int]:
    """One robot's obstacle tests: whether its start disk overlaps an obstacle, and the
    least obstacle its goal overlaps by more than 1e-12 m^2 (-1: none, or a task)."""
    x, y = r.start[0], r.start[1]
    rad = r.radius
    centre = Point(x, y)
    near = tree.query(centre, predicate="dwithin", distance=rad)
    inside = bool(len(near) and shapely.distance(polys[near], centre).min() < rad)
    if r.goal is not None:
        goal = r.goal.polygon
        for k in sorted(tree.query(goal, predicate="intersects").tolist()):
            if goal.intersection(polys[k]).area > 1e-12:
                return inside, k
    return inside, -1


def obstacle_hits(
    robots: tuple, polys: np.ndarray, tree: shapely.STRtree
) -> tuple[np.ndarray, np.ndarray] | None:
    """:func:`robot_hits` of every robot, two shapely queries in all instead of two
    per robot: ``(n,)`` whether each start disk overlaps an
    obstacle (exact distance ``< radius``), and ``(n,)`` the least obstacle its goal
    overlaps by more than 1e-12 m^2 (-1: none, or a task).

    Each entry is what the per-robot test computes (the same GEOS predicates,
    distances and intersection areas, element by element); it is read only for a
    robot whose other fields passed. None when some robot is not well formed enough
    to be queried (its own checks then raise, in order): the per-robot tests run.
    """
    try:
        n = len(robots)
        xy = np.array([r.start[:2] for r in robots], dtype=np.float64).reshape(n, 2)
        rad = np.array([r.radius for r in robots], dtype=np.float64)
        if not (np.isfinite(xy).all() and np.isfinite(rad).all() and (rad > 0).all()):
            return None
        with_goal = [i for i, r in enumerate(robots) if r.goal is not None]
        goals = np.array([robots[i].goal.polygon for i in with_goal], dtype=object)
        centres = shapely.points(xy)
        q, k = tree.query(centres, predicate="dwithin", distance=rad)
        inside = np.zeros(n, dtype=bool)
        d = shapely.distance(polys[k], centres[q])
        np.logical_or.at(inside, q, d < rad[q])
        overlap = np.full(n, -1, dtype=np.int64)
        if len(goals):
            g, k = tree.query(goals, predicate="intersects")
            area = shapely.area(shapely.intersection(goals[g], polys[k]))
            big = area > 1e-12
            rows = np.asarray(with_goal, dtype=np.int64)[g[big]]
            first = np.full(n, np.iinfo(np.int64).max, dtype=np.int64)
            np.minimum.at(first, rows, k[big])
            overlap = np.where(first < np.iinfo(np.int64).max, first, -1)
    except (TypeError, ValueError, AttributeError, IndexError, shapely.errors.ShapelyError):
        return None
    return inside, overlap


__all__ = ["obstacle_hits", "robot_hits"]
