"""Routes around parked robots at the graph level (beyond the paper).

A robot that no longer acts (parked at its goal, or crashed) is an obstacle for
good. :meth:`~controllers.coordination.deadlock.DeadlockResolver._plan_home` plans
around it by giving its square to the local controllers
(:meth:`~controllers.abstraction.planner.OfflinePlanner.plan` with ``obstacles``);
but the route itself comes from the planner's route graph, which does not know
the square. When the square lies in the exit overlap of a route cell (a goal at the
corner of four cells, next to a door), that cell's controller has no winning
domain, and the planner's few retries (``MAX_REROUTES``, each excluding the cell
that failed) may not find the route that goes around: measured on
``doorways:n_robots=10`` layout 53535937, a robot parked at a goal in the corner of
four cells left the robot behind it no plan ("parked ... unresolved"), though the
room had free space on the other side of it.

Here the route comes from a route graph of the map *with* the squares as
obstacles (:class:`ParkedRoutes`): its free geometry, grown by each robot's
clearance (radius plus eps) as every obstacle is, has the squares cut out, so a
route that passes Lemma 1 on it goes around them through overlaps that stay open.
The local controllers along it are then synthesised around the same squares, as
before. Nothing of the local layer changes: this only finds more routes.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike
from shapely.geometry.base import BaseGeometry

from controllers.abstraction.graph import RouteGraph
from controllers.abstraction.planner import OfflinePlanner, RobotPlan
from controllers.errors import ControllerError

GRAPH_CACHE = 16  # route graphs kept (one per set of parked squares)


@dataclass(frozen=True, eq=False)
class ParkedMap:
    """What :class:`RouteGraph` reads of a scenario, with extra obstacles.

    Attributes:
        scenario: the scenario (bounds, workspace, robots, abstraction parameters).
        obstacle_union: its obstacles united with the parked squares.
    """

    scenario: Any
    obstacle_union: BaseGeometry

    def __getattr__(self, name: str) -> Any:
        return getattr(self.scenario, name)


@dataclass(eq=False)
class ParkedRoutes:
    """Plans around parked squares whose route is found with the squares in the graph.

    Args:
        planner: the scenario's offline stage.
    """

    planner: OfflinePlanner
    _graphs: dict[tuple, RouteGraph] = field(default_factory=dict, repr=False)

    def graph(self, squares: Iterable[tuple[float, float, float]]) -> RouteGraph:
        """The route graph of the map with the squares ``(x, y, half-width)`` [m] added
        to the obstacles (built on first use, cached per set of squares)."""
        key = tuple(sorted(squares))
        got = self._graphs.get(key)
        if got is not None:
            return got
        sc = self.planner.scenario
        boxes = [shapely.box(x - h, y - h, x + h, y + h) for x, y, h in key]
        union = shapely.union_all([sc.obstacle_union, *boxes])
        base = self.planner.graph
        clearance = {i: base.clearance_of(i) for i in range(sc.n_robots)}
        graph = RouteGraph(
            ParkedMap(sc, union),
            self.planner.covering,
            clearance,
            min_width=base.min_width,
            hop_cost=base.hop_cost,
        )
        if len(self._graphs) >= GRAPH_CACHE:
            self._graphs.pop(next(iter(self._graphs)))
        self._graphs[key] = graph
        return graph

    def plan(
        self, robot: int, start: ArrayLike, squares: Iterable[tuple[float, float, float]]
    ) -> RobotPlan | None:
        """A plan of ``robot`` from the pose ``start`` ``(3,)`` to its goal on a route of
        :meth:`graph` (``squares`` as extra obstacles of the route and of the local
        controllers), or None if there is none or a local controller along it fails."""
        squares = tuple(sorted(squares))
        if not squares:
            return None
        pose = np.asarray(start, dtype=np.float64)
        try:
            route = self.graph(squares).route(robot, start=pose[:2])
            return self.planner.plan_route(robot, route, pose, obstacles=squares)
        except (ControllerError, ValueError):
            return None


__all__ = ["GRAPH_CACHE", "ParkedMap", "ParkedRoutes"]
