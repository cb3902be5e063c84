"""The last resorts of :meth:`OfflinePlanner.plan <controllers.abstraction.planner.
OfflinePlanner.plan>` when its routes fail on the coarse layer.

* :func:`plan_prefixed`: from a pose that lies in several covering cells, the graph's
  route with another cell that holds the pose put first;
* :func:`plan_refined`: a route solved with the fine layer where the coarse one has no
  winning domain, refining the next cell too where a fine controller still fails.

Both build ordinary plans (:meth:`~controllers.abstraction.planner.OfflinePlanner.
plan_route`: Lemma 1 on the route, the start checked against the first winning
domain); they read only the planner's public graph, covering and plans.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from controllers.abstraction.graph import Route
from controllers.abstraction.plan import PlanKey, RobotPlan
from controllers.errors import ControllerError, RealisabilityError

if TYPE_CHECKING:
    from controllers.abstraction.planner import OfflinePlanner


def plan_prefixed(
    planner: OfflinePlanner, key: PlanKey, robot: int, start: ArrayLike
) -> RobotPlan | None:
    """The graph's route of ``robot`` from ``start`` ``(3,)`` with another cell that
    holds the pose put first, or None (the plan's ``key`` gives the excluded cells and
    the obstacles).

    The graph starts a route in the cheapest cell holding the start; when that cell's
    controller does not win from the pose (near its edge) and the retries exclude it,
    no route may be left, while a neighbouring cell whose exit is that overlap wins
    from it."""
    pose = np.asarray(start, dtype=np.float64)
    try:
        first = planner.graph.route(robot, exclude=list(key.exclude), start=pose[:2])
    except RealisabilityError:
        return None
    point = shapely.Point(float(pose[0]), float(pose[1]))
    for cell in range(planner.covering.m):
        if cell in first.cells or cell in key.exclude:
            continue
        if not planner.covering.polygons[cell].covers(point):
            continue
        try:
            route = planner.graph.route_through(robot, [cell, *first.cells], start=pose[:2])
            return planner.plan_route(robot, route, pose, obstacles=key.obstacles)
        except (ControllerError, ValueError):
            continue
    return None


def plan_refined(
    planner: OfflinePlanner,
    robot: int,
    route: Route,
    pose: NDArray[np.float64],
    obstacles: tuple[tuple[float, float, float], ...],
) -> RobotPlan:
    """``planner.plan_route`` with refinement: a cell whose fine controller fails too
    may fail because the next cell's coarse domain is too small where they meet, so
    that next cell is refined as well and the route solved again (each cell at most
    once; the stages solved before are reused from the cache).

    Raises:
        RealisabilityError: the route fails with every cell it may refine.
    """
    forced: set[int] = set()
    while True:
        try:
            return planner.plan_route(
                robot, route, pose, obstacles=obstacles, refine=True, fine=frozenset(forced)
            )
        except RealisabilityError as err:
            k = route.cells.index(err.cell) if err.cell in route.cells else len(route.cells)
            if k + 1 >= len(route.cells) or route.cells[k + 1] in forced:
                raise
            forced.add(route.cells[k + 1])


__all__ = ["plan_prefixed", "plan_refined"]
