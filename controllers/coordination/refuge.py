"""Refuges: where a robot that yields in a deadlock goes to wait, and its plan there.

When two robots block each other for good (:mod:`controllers.coordination.deadlock`),
the one that yields leaves the other's way: it drives to the nearest free cell off
the other's remaining route and waits there until the way is clear. The refuge
is a goal like any other, so the plan to it is an offline plan (a route that
passes Lemma 1 and local reach-avoid controllers along it): the robot keeps the
offline guarantees on its way there.

The refuge's goal is a square of side ``2 * REFUGE_HALF_SIDE`` centred on a point
at least ``REFUGE_HALF_SIDE`` inside the cell's largest free part, so the whole
square lies in the free part: a target of about a robot's footprint plus the
precision eps on the shipped maps, large enough to hold posts of the common
grid and small enough to fit the cells of the families' rooms.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import replace

import numpy as np
import shapely
import shapely.ops
from numpy.typing import ArrayLike, NDArray

from controllers.abstraction.graph import Route, RouteGraph
from controllers.abstraction.planner import OfflinePlanner, RobotPlan
from controllers.errors import RealisabilityError
from zonoenv.errors import ScenarioError
from zonoenv.scenario import AbstractionParams, Region, Scenario

REFUGE_HALF_SIDE = 0.3  # [m] half the side of a refuge's goal square, and its depth in the cell
REFUGE_TRIES = 6  # candidate cells tried, nearest first, before giving up


def plan_refuge(
    planner: OfflinePlanner,
    robot: int,
    start: ArrayLike,
    avoid_cells: Iterable[int],
    exclude: Iterable[int] = (),
    tries: int = REFUGE_TRIES,
    check_start: bool = True,
    accept: Callable[[RobotPlan], bool] | None = None,
) -> RobotPlan:
    """A plan from ``start`` to the nearest free cell not in ``avoid_cells`` (a refuge).

    Candidate cells are taken by the distance of their centre from ``start``; each
    gets a goal square (see the module docstring) and a route to it on the planner's
    route graph (its free geometry is reused). The way there may cross ``avoid_cells`` but not
    ``exclude`` (the cells holding the blocker). With ``check_start=False`` the
    start may lie outside the first controller's winning domain (the online local
    search then steers the robot into it).

    Args:
        planner: the scenario's offline stage (covering, graph, local controllers).
        robot: robot index.
        start: ``(3,)`` the pose to start from.
        avoid_cells: cells the refuge must not be (the other robot's route).
        exclude: cells the way there must not use.
        tries: how many candidate cells with a free square to try.
        check_start: as in :meth:`OfflinePlanner.plan_route`.
        accept: a test a plan must pass, else the next candidate is tried (e.g. its way
            must not cross a door that another robot holds).

    Raises:
        RealisabilityError: no refuge is reachable (the message holds the last reason).
    """
    pose = np.asarray(start, dtype=np.float64)
    avoid = set(int(c) for c in avoid_cells)
    blocked = sorted(set(int(c) for c in exclude))
    graph_nodes = set(planner.graph.graph.nodes)
    centres = planner.covering.centers
    order = np.argsort(np.linalg.norm(centres - pose[:2], axis=1), kind="stable")
    half = REFUGE_HALF_SIDE
    # the route starts from the start, or (check_start=False) from the nearest point of
    # the free space when the start is closer than the clearance to a wall: a robot
    # squeezed into a corner by the others must still find a way out
    origin = pose[:2] if check_start else free_point(planner, robot, pose[:2])
    last_err: Exception | None = None
    tried = 0
    for c in order:
        c = int(c)
        if c in avoid or c in blocked or c not in graph_nodes:
            continue
        parts = planner.graph.free_parts(c, robot)
        if not parts:
            continue
        region = max(parts, key=lambda g: g.area)
        core = region.buffer(-half)
        if core.is_empty:
            continue
        p = core.representative_point()
        goal = Region.box(p.x - half, p.x + half, p.y - half, p.y + half)
        robots = list(planner.scenario.robots)
        robots[robot] = replace(robots[robot], goal=goal)
        try:
            scenario = planner.scenario.replace(robots=tuple(robots))  # checks the goal
            route = _route_to(planner, scenario, robot, goal, blocked, origin)
            plan = planner.plan_route(robot, route, pose, check_start=check_start)
            if accept is None or accept(plan):
                return plan
            last_err = RealisabilityError(robot, c, "the way there was refused")
        except (RealisabilityError, ScenarioError) as err:
            last_err = err
        tried += 1
        if tried >= tries:
            break
    raise RealisabilityError(robot, None, f"no refuge cell reachable ({last_err})")


def plan_home_loose(
    planner: OfflinePlanner,
    robot: int,
    start: ArrayLike,
    graph: RouteGraph | None = None,
    obstacles: tuple[tuple[float, float, float], ...] = (),
) -> RobotPlan:
    """A plan of ``robot`` to its own goal from ``start`` ``(3,)`` that, as a refuge's,
    may start outside the first controller's winning domain (the online local search
    steers the robot into it): the way back from a refuge whose pose no plan wins from.

    Measured on ``corridor:n_robots=20`` layout 1124186719: a robot reached its refuge
    near a corridor's mouth facing the wall, no plan home won from that pose (the
    planner's retries then excluded its start cell), and it stood in the refuge for the
    rest of the episode (250 s).

    Args:
        planner: the scenario's offline stage.
        robot: robot index.
        start: ``(3,)`` the pose to start from.
        graph: the route graph to route on (default the planner's; one with parked
            robots, :mod:`parked_routes`).
        obstacles: extra squares ``(x, y, half-width)`` [m] for the local controllers.

    Raises:
        RealisabilityError: no route, or a local controller along it fails.
    """
    pose = np.asarray(start, dtype=np.float64)
    origin = free_point(planner, robot, pose[:2])
    route = (graph or planner.graph).route(robot, start=origin)
    return planner.plan_route(robot, route, pose, check_start=False, obstacles=obstacles)


def free_point(
    planner: OfflinePlanner, robot: int, point: NDArray[np.float64], reach: float = 0.5
) -> NDArray[np.float64]:
    """``point`` ``(2,)`` [m] if it lies in a cell's free part at ``robot``'s clearance,
    else the nearest point of a free part within ``reach`` [m] (moved 1 cm inside it),
    else ``point``."""
    p = shapely.Point(float(point[0]), float(point[1]))
    polys = planner.covering.polygons
    parts = []
    for c in range(len(polys)):
        if polys[c].distance(p) <= reach:
            parts.extend(planner.graph.free_parts(c, robot))
    if not parts:
        return point
    free = shapely.union_all(parts)
    if free.covers(p) or free.distance(p) > reach:
        return point
    inner = free.buffer(-0.01)
    target = inner if not inner.is_empty else free
    q = shapely.ops.nearest_points(target, p)[0]
    return np.array([q.x, q.y], dtype=np.float64)


def _route_to(
    planner: OfflinePlanner,
    scenario: Scenario,
    robot: int,
    goal: Region,
    exclude: list[int],
    start: NDArray[np.float64],
) -> Route:
    """The route of ``robot`` from ``start`` ``(2,)`` [m] to a refuge's ``goal``.

    On the planner's own route graph (its free geometry and crossings reused, only the
    goal's overlaps computed) when that graph has the clearance ``scenario`` gives, which
    is the case unless the planner was made with other abstraction parameters than the
    scenario's; else on a route graph of ``scenario`` (the same route either way).
    """
    eps = float((scenario.abstraction or AbstractionParams()).eps)
    if eps == planner.graph.eps:
        return planner.graph.route(robot, exclude=exclude, start=start, goal=goal.polygon)
    graph = RouteGraph(scenario, planner.covering, min_width=planner.graph.min_width)
    return graph.route(robot, exclude=exclude, start=start)


__all__ = ["REFUGE_HALF_SIDE", "REFUGE_TRIES", "free_point", "plan_home_loose", "plan_refuge"]
