"""Where :func:`~zonoenv.scenarios.generators.random_scenario` puts the starts and goals.

Candidates are drawn in batches (256 starts, 512 goal centres per attempt) and the
first candidate of a batch that passes every test is kept. The distance tests
(to the starts and goals placed so far) are one compiled pass over the batch
(:func:`_start_mask`, :func:`_goal_mask`) with the same floating-point operations
as the numpy expressions they replace (``np.sqrt(dx * dx + dy * dy) >= d`` and the
max-norm ``(|dx| > t) | (|dy| > t)``: IEEE subtraction, products, sum and a
correctly rounded square root, no fused multiply-add), so the same booleans.
The point-in-polygon test (shapely's ``contains_xy`` against the buffered free
space and the goal area) is then answered for the candidates that passed, in
order, up to the first inside, by one compiled pass over the area's rings
(:mod:`zonoenv.scenarios.point_in_area`, which gives ``contains_xy``'s answers and
asks shapely itself about a point within rounding of a ring): the same first
candidate as testing the whole batch. The layouts are pinned by
``tests/zonoenv/scenarios/random_scenario_fingerprints.json``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import shapely
from numba import njit
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from zonoenv.scenario.parts import Region, RobotSpec
from zonoenv.scenarios.point_in_area import area_rings, first_contained

_N_START, _N_GOAL = 256, 512  # candidates per attempt


def _r(x: float) -> float:
    return float(round(x, 4))


@njit(cache=True)
def _start_mask(cand, starts, goals, t_start):  # pragma: no cover - compiled
    """``(m,)`` the candidates ``(m, 2)`` >= 1 m from every start ``(k, 2)`` and farther
    than ``t_start`` from every goal centre ``(g, 2)`` in the max-norm."""
    m = cand.shape[0]
    out = np.empty(m, dtype=np.bool_)
    for a in range(m):
        x, y = cand[a, 0], cand[a, 1]
        ok = True
        for b in range(starts.shape[0]):
            dx, dy = x - starts[b, 0], y - starts[b, 1]
            if not math.sqrt(dx * dx + dy * dy) >= 1.0:
                ok = False
                break
        if ok:
            for b in range(goals.shape[0]):
                if not (abs(x - goals[b, 0]) > t_start or abs(y - goals[b, 1]) > t_start):
                    ok = False
                    break
        out[a] = ok
    return out


@njit(cache=True)
def _goal_mask(gc, sx, sy, starts, goals, min_travel, t_start, t_goal):  # pragma: no cover
    """``(m,)`` the goal centres ``(m, 2)`` at least ``min_travel`` from the start
    ``(sx, sy)``, farther than ``t_start`` from it and every start ``(k, 2)`` and than
    ``t_goal`` from every goal centre ``(g, 2)``, in the max-norm."""
    m = gc.shape[0]
    out = np.empty(m, dtype=np.bool_)
    for a in range(m):
        x, y = gc[a, 0], gc[a, 1]
        dx, dy = x - sx, y - sy
        ok = math.sqrt(dx * dx + dy * dy) >= min_travel
        if ok:
            ok = abs(dx) > t_start or abs(dy) > t_start
        if ok:
            for b in range(starts.shape[0]):
                if not (abs(x - starts[b, 0]) > t_start or abs(y - starts[b, 1]) > t_start):
                    ok = False
                    break
        if ok:
            for b in range(goals.shape[0]):
                if not (abs(x - goals[b, 0]) > t_goal or abs(y - goals[b, 1]) > t_goal):
                    ok = False
                    break
        out[a] = ok
    return out


def place_robots(
    rng: np.random.Generator,
    comp: Polygon,
    goal_area: BaseGeometry,
    n: int,
    size: float,
    goal_size: float,
    robot_kw: dict[str, Any],
) -> list[RobotSpec] | None:
    """Draw ``n`` starts in ``comp`` and goals centred in ``goal_area`` (see
    :func:`~zonoenv.scenarios.generators.random_scenario`); None if some robot does not
    fit in 20 attempts. Starts at least 1 m apart; a start or goal centre farther than
    ``goal_size / 2 + 0.3`` from every goal centre, goal centres ``goal_size + 0.1``
    apart (max-norm), each goal at least ``min(size / 3, 4)`` m from its start.

    Args:
        rng: the generator's random stream (advanced by the draws made).
        comp: the free-space component the starts lie in.
        goal_area: where goal centres may lie.
        n: robots; size: workspace side [m]; goal_size: side of the goal squares [m].
        robot_kw: the other ``RobotSpec`` fields (radius, input ranges).
    """
    h = goal_size / 2
    if goal_area.is_empty:
        return None
    comp_rings, goal_rings = area_rings(comp), area_rings(goal_area)
    for geom, rings in ((comp, comp_rings), (goal_area, goal_rings)):
        if rings is None:  # shapely answers every query: index the geometry once
            shapely.prepare(geom)
    starts = np.zeros((0, 2))
    goals = np.zeros((0, 2))
    min_travel = min(size / 3.0, 4.0)
    t_start = h + 0.3  # max-norm distance of a start (or goal) from a goal centre
    t_goal = goal_size + 0.1  # between goal centres
    for _ in range(n):
        placed = False
        for _attempt in range(20):
            cand = rng.uniform(0.0, size, size=(_N_START, 2))
            i = first_contained(comp, comp_rings, cand, _start_mask(cand, starts, goals, t_start))
            if i < 0:
                continue
            sx, sy = float(cand[i, 0]), float(cand[i, 1])
            gc = rng.uniform(0.0, size, size=(_N_GOAL, 2))
            ok = _goal_mask(gc, sx, sy, starts, goals, min_travel, t_start, t_goal)
            j = first_contained(goal_area, goal_rings, gc, ok)
            if j < 0:
                continue
            starts = np.concatenate([starts, [[sx, sy]]])
            goals = np.concatenate([goals, gc[j : j + 1]])
            placed = True
            break
        if not placed:
            return None
    thetas = rng.uniform(-math.pi, math.pi, size=n)
    return [
        RobotSpec(
            start=(_r(sx), _r(sy), _r(th)),
            goal=Region.box(_r(gx - h), _r(gx + h), _r(gy - h), _r(gy + h)),
            **robot_kw,
        )
        for (sx, sy), (gx, gy), th in zip(starts.tolist(), goals.tolist(), thetas, strict=True)
    ]


__all__ = ["place_robots"]
