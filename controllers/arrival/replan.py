"""New plans for a robot: into any region, into a refuge, and home around parked robots.

Every plan here is an offline plan like the robot's first one (a Lemma 1 route of the
covering and reach-avoid controllers along it, :meth:`~controllers.abstraction.planner.
OfflinePlanner.plan_route`), so a robot keeps the offline guarantees on its way; only
where it goes changes. Synthesised local controllers are cached by the planner.

* :class:`Replanner.to_region`: a plan from a pose into a region (a goal, a slot of a
  shared goal, a mission's region), routing again without a cell whose local controller
  fails, at most ``RETRIES`` times.
* :class:`Replanner.refuge`: the nearest covering cell off given cells (the routes of the
  robots it gives way to) whose free part holds a square of side ``2 REFUGE_HALF``,
  at most ``REFUGE_TRIES`` candidates, nearest first.
* :class:`Replanner.home`: into a region around robots parked for good: around their
  detection squares (half-width ``2 eps + eta - margin / sqrt(2)``, which grown by the
  margin covers every cell whose eps-box meets theirs), else around their bodies alone
  (the local layer's exact constraints then decide near them), else on a route found
  in a route graph of the map with the squares as obstacles (the planner's graph does
  not know them: a square in the exit overlap of a route cell leaves that cell's
  controller no winning domain, and a route around it may need cells the planner's few
  retries never try), else with the fine layer where the coarse one fails
  (:meth:`Replanner.refined`: beside a parked robot the coarse controllers often have
  no winning domain at the pose, the fine ones do), else, for a robot that stands off
  every winning domain on both layers, a plan that may start outside the first one (the
  local search steers it in). Every plan of the first four starts in a winning domain
  that holds the pose, so Lemma 1 drives the robot from where it stands.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
import shapely.ops
from numpy.typing import NDArray
from shapely.geometry.base import BaseGeometry

from controllers.abstraction.graph import Route, RouteGraph
from controllers.abstraction.last_resorts import plan_refined
from controllers.abstraction.planner import OfflinePlanner, RobotPlan
from controllers.arrival.parking import Body
from controllers.errors import ControllerError, RealisabilityError
from zonoenv.scenario import Region

RETRIES = 3  # routes tried again without a failing cell
REFUGE_HALF = 0.3  # [m] half the side of a refuge's goal square, and its depth in the cell
REFUGE_TRIES = 6  # refuge cells tried, nearest first
PLAN_CACHE = 1024  # plans (and failures) kept per planner
GRAPHS = 16  # route graphs with parked squares kept (one per set of squares)


@dataclass(frozen=True, eq=False)
class _WithSquares:
    """What :class:`RouteGraph` reads of a scenario, with parked squares as obstacles."""

    scenario: Any
    obstacle_union: Any

    def __getattr__(self, name: str) -> Any:
        return getattr(self.scenario, name)


@dataclass(eq=False)
class Replanner:
    """New plans over one scenario's offline stage (see the module docstring)."""

    planner: OfflinePlanner
    _cache: OrderedDict[tuple, RobotPlan | None] = field(default_factory=OrderedDict)
    _graphs: OrderedDict[tuple, RouteGraph] = field(default_factory=OrderedDict, repr=False)

    def graph(self, squares: tuple[tuple[float, float, float], ...]) -> RouteGraph:
        """The route graph of the map with the squares ``(x, y, half)`` [m] added to its
        obstacles (grown by each robot's clearance like every obstacle; kept per set)."""
        key = tuple(sorted(squares))
        got = self._graphs.get(key)
        if got is None:
            sc = self.planner.scenario
            boxes = [shapely.box(x - h, y - h, x + h, y + h) for x, y, h in key]
            base = self.planner.graph
            got = RouteGraph(
                _WithSquares(sc, shapely.union_all([sc.obstacle_union, *boxes])),
                self.planner.covering,
                {i: base.clearance_of(i) for i in range(sc.n_robots)},
                min_width=base.min_width,
                hop_cost=base.hop_cost,
            )
            self._graphs[key] = got
            if len(self._graphs) > GRAPHS:
                self._graphs.popitem(last=False)
        else:
            self._graphs.move_to_end(key)
        return got

    def around(
        self, robot: int, region: Region, start: NDArray[np.float64], squares: tuple
    ) -> RobotPlan | None:
        """A plan into ``region`` on a route of :meth:`graph` of ``squares`` (the squares
        also obstacles of its local controllers), or None."""
        if not squares:
            return None
        key = ("around", robot, region.kind, region.coords, tuple(np.round(start, 9)), squares)
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        pose = np.asarray(start, dtype=np.float64)
        try:
            route = self.graph(squares).route(robot, start=pose[:2], goal=region.polygon)
            plan = self.planner.plan_route(robot, route, pose, obstacles=squares)
        except (ControllerError, ValueError):
            plan = None
        self._put(key, plan)
        return plan

    def square(self, robot: int, body: Body) -> tuple[float, float, float]:
        """The square ``(x, y, half)`` [m] that ``robot`` plans around for a parked body."""
        p = self.planner.params
        eta = max(p.state_eta[:2])
        half = max(2 * p.eps + eta - self.planner.margin(robot) / math.sqrt(2), body.radius)
        return (round(body.x, 4), round(body.y, 4), round(half, 4))

    def to_region(
        self,
        robot: int,
        region: Region,
        start: NDArray[np.float64],
        obstacles: Iterable[tuple[float, float, float]] = (),
        exclude: Iterable[int] = (),
        check_start: bool = True,
    ) -> RobotPlan:
        """A plan of ``robot`` from ``start`` ``(3,)`` into ``region``.

        Raises:
            RealisabilityError: no route, or no local controller along any tried route.
        """
        pose = np.asarray(start, dtype=np.float64)
        obstacles = tuple(sorted(tuple(float(v) for v in o) for o in obstacles))
        avoid = set(int(c) for c in exclude)
        key = (robot, region.kind, region.coords, tuple(np.round(pose, 9)), obstacles,
               tuple(sorted(avoid)), check_start)  # fmt: skip
        if key in self._cache:
            self._cache.move_to_end(key)
            got = self._cache[key]
            if got is None:
                raise RealisabilityError(robot, None, "no plan into the region (as before)")
            return got
        try:
            plan = self._plan(robot, region, pose, obstacles, avoid, check_start)
        except (RealisabilityError, ValueError) as err:
            self._put(key, None)
            if isinstance(err, RealisabilityError):
                raise
            raise RealisabilityError(robot, None, str(err)) from err
        self._put(key, plan)
        return plan

    def _put(self, key: tuple, plan: RobotPlan | None) -> None:
        self._cache[key] = plan
        if len(self._cache) > PLAN_CACHE:
            self._cache.popitem(last=False)

    def _plan(self, robot, region, pose, obstacles, avoid, check_start) -> RobotPlan:
        if check_start and region == self.planner.scenario.robots[robot].goal:
            # its own goal: the planner's plan (its caches, and its last-resort routes)
            return self.planner.plan(robot, exclude=avoid, start=pose, obstacles=obstacles)
        graph = self.planner.graph
        origin = pose[:2] if check_start else self.free_point(robot, pose[:2])
        for attempt in range(RETRIES + 1):
            route = graph.route(robot, exclude=sorted(avoid), start=origin, goal=region.polygon)
            try:
                return self.planner.plan_route(
                    robot, route, pose, check_start=check_start, obstacles=obstacles
                )
            except RealisabilityError as err:
                if err.cell is None or err.cell in avoid or attempt == RETRIES:
                    raise
                if err.cell == route.cells[-1] and len(route.cells) > 1:
                    avoid.add(route.cells[-2])  # keep the goal's cell: try another way in
                else:
                    avoid.add(err.cell)
        raise RealisabilityError(robot, None, "no route")  # pragma: no cover

    def refuge(
        self,
        robot: int,
        start: NDArray[np.float64],
        avoid_cells: Iterable[int],
        exclude: Iterable[int] = (),
        away_from: Iterable[NDArray[np.float64]] = (),
        accept: Callable[[Route], bool] | None = None,
        keep_off: BaseGeometry | None = None,
        obstacles: Iterable[tuple[float, float, float]] = (),
    ) -> tuple[Region, RobotPlan]:
        """The nearest refuge of ``robot`` off ``avoid_cells`` whose way does not use
        ``exclude``: ``(its goal square, the plan there)``; the plan may start outside
        the first winning domain (per cell, one that starts inside is tried first). Cells
        whose centre lies on the far side of ``start``
        from every point of ``away_from`` ``(2,)`` (the robots it gives way to) come first:
        a refuge behind a robot is no way out of its way. A way whose route ``accept``
        refuses (it uses a passage, say) is not taken: the route is judged before any
        local controller is synthesised, and a candidate refused so is no try (behind a
        robot in a room whose other cells are all behind doors, the tries went to those
        rooms and the cells of its own room beside it were never reached); the route of
        the plan taken is judged too. The square lies off ``keep_off`` (discs around the
        robots it gives way to, where their cells are not avoided). ``obstacles``: squares
        ``(x, y, half)`` [m] its local controllers plan around (the robots parked for good
        that it knows of, :meth:`square`), as every other re-plan of the layer does.

        Raises:
            RealisabilityError: no refuge among the ``REFUGE_TRIES`` nearest candidates.
        """
        planner = self.planner
        pose = np.asarray(start, dtype=np.float64)
        avoid_way = sorted(set(int(c) for c in exclude))
        avoid = set(int(c) for c in avoid_cells) | set(avoid_way)
        nodes = set(planner.graph.graph.nodes)
        centres = planner.covering.centers
        rel = centres - pose[:2]
        behind = np.ones(len(centres), dtype=bool)
        for q in away_from:
            behind &= rel @ (np.asarray(q, dtype=np.float64)[:2] - pose[:2]) <= 0.0
        dist = np.linalg.norm(rel, axis=1)
        order = np.lexsort((dist, ~behind))  # behind first, then nearest
        last: Exception | None = None
        tried = 0
        for c in (int(c) for c in order):
            if c in avoid or c not in nodes:
                continue
            parts = planner.graph.free_parts(c, robot)
            core = max(parts, key=lambda g: g.area).buffer(-REFUGE_HALF) if parts else None
            if core is not None and keep_off is not None:
                core = core.difference(keep_off)
            if core is None or core.is_empty:
                continue
            p = core.representative_point()
            h = REFUGE_HALF
            region = Region.box(p.x - h, p.x + h, p.y - h, p.y + h)
            if accept is not None and not self._route_accepted(
                robot, region, pose, avoid_way, accept
            ):
                last = RealisabilityError(robot, c, "the way there was refused")
                continue  # refused by its route, before any synthesis: not a try
            # a plan whose first winning domain holds the pose first: REG drives it there
            # at once (Lemma 1); one that starts outside needs the local search to steer
            # it in, which is what fails in a standstill, with the others close by
            for check in (True, False):
                try:
                    plan = self.to_region(
                        robot, region, pose, obstacles, exclude=exclude, check_start=check
                    )
                except RealisabilityError as err:
                    last = err
                    continue
                if accept is None or accept(plan.route):
                    return region, plan
                last = RealisabilityError(robot, c, "the way there was refused")
            tried += 1
            if tried >= REFUGE_TRIES:
                break
        raise RealisabilityError(robot, None, f"no refuge cell reachable ({last})")

    def _route_accepted(self, robot, region, pose, exclude, accept) -> bool:
        """Whether ``accept`` takes the route that :meth:`to_region` tries first from
        ``pose`` into ``region`` without the cells ``exclude`` (True where there is
        none: then the plan's own failure decides)."""
        try:
            route = self.planner.graph.route(
                robot, exclude=exclude, start=pose[:2], goal=region.polygon
            )
        except (ControllerError, ValueError):
            return True
        return bool(accept(route))

    def home(
        self,
        robot: int,
        region: Region,
        start: NDArray[np.float64],
        parked: Iterable[Body] = (),
        loose: bool = False,
    ) -> RobotPlan | None:
        """A plan into ``region`` from ``start`` around the parked bodies (see the module
        docstring), or None; ``loose``: it may start outside the first winning domain."""
        bodies = tuple(parked)
        tries = [tuple(sorted(self.square(robot, b) for b in bodies))]
        tight = tuple(sorted((round(b.x, 4), round(b.y, 4), b.radius) for b in bodies))
        if tight != tries[0]:
            tries.append(tight)
        for check in (True, False) if loose else (True,):
            for obstacles in tries:
                try:
                    return self.to_region(robot, region, start, obstacles, check_start=check)
                except ControllerError:
                    continue
            if check:
                pose = np.asarray(start, np.float64)
                plan = self.around(robot, region, pose, tries[0])
                if plan is not None:
                    return plan
                for obstacles in tries:  # finer where the coarse layer fails
                    plan = self.refined(robot, region, pose, obstacles)
                    if plan is not None:
                        return plan
        return None

    def refined(
        self, robot: int, region: Region, start: NDArray[np.float64], obstacles: tuple
    ) -> RobotPlan | None:
        """A plan into ``region`` from ``start`` ``(3,)`` whose first winning domain holds
        ``start``, with cells solved on the fine layer where the coarse one fails
        (:func:`~controllers.abstraction.last_resorts.plan_refined`; the first cell too,
        when its coarse controller does not win from the pose), routed on the coarse
        graph, then on the fine one; None without a fine layer or if both fail.

        A robot beside a parked one often stands where the coarse controllers, which
        keep radius + eps from the parked body, have no winning domain, while the fine
        layer's (radius + eps_f) holds it: then Lemma 1 drives it from where it stands
        and no local search has to steer it in.
        """
        planner = self.planner
        if planner.fine is None:
            return None
        pose = np.asarray(start, dtype=np.float64)
        key = ("refined", robot, region.kind, region.coords, tuple(np.round(pose, 9)), obstacles)
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        plan = None
        for graph in (planner.graph, planner.fine_graph):
            try:
                route = graph.route(robot, start=pose[:2], goal=region.polygon)
                plan = plan_refined(planner, robot, route, pose, obstacles)
                break
            except (ControllerError, ValueError):
                continue
        self._put(key, plan)
        return plan

    def free_point(self, robot: int, point: NDArray[np.float64], reach: float = 0.5) -> NDArray:
        """``point`` ``(2,)`` [m] if it lies in a cell's free part at ``robot``'s clearance,
        else the nearest point of a free part within ``reach`` [m] (1 cm inside it),
        else ``point``: a robot squeezed into a corner still routes from there."""
        p = shapely.Point(float(point[0]), float(point[1]))
        polys = self.planner.covering.polygons
        near = np.flatnonzero(shapely.distance(np.asarray(polys, dtype=object), p) <= reach)
        parts = [g for c in near for g in self.planner.graph.free_parts(int(c), robot)]
        if not parts:
            return point
        free = shapely.union_all(parts)
        if free.covers(p) or free.distance(p) > reach:
            return point
        inner = free.buffer(-0.01)
        q = shapely.ops.nearest_points(inner if not inner.is_empty else free, p)[0]
        return np.array([q.x, q.y], dtype=np.float64)


__all__ = ["GRAPHS", "PLAN_CACHE", "REFUGE_HALF", "REFUGE_TRIES", "RETRIES", "Replanner"]
