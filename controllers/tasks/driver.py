"""Tasks in the controller: the offline stage plans each leg, the online step switches legs.

For every robot with a task, :class:`TaskDriver`:

* at ``reset`` searches the product of its automaton with the faces at the
  controller's clearance (:class:`~controllers.tasks.legs.TaskLegs`) for the cheapest
  accepted path from its start, and refuses the map (:class:`ControllerError` naming
  the robot and the formula) when there is none; then plans every leg of that path
  (from the start, then from a point of the previous target) as an ordinary offline
  plan: a route of the route graph into the leg's target face, with the faces to
  keep out of added to the obstacles of the graph and of the local reach-avoid
  controllers (:meth:`~controllers.abstraction.planner.OfflinePlanner.plan_route`'s
  ``extra``), so that a leg that cannot be planned is refused at reset too;
* online, when the env reports a new automaton state (``infos[agent]["task_state"]``),
  plans the next leg from the robot's pose (the same cells' controllers come from the
  planner's caches) and hands the policy the plan and the leg's safe cells
  (:meth:`update`); the policy swaps them in at one place.

REG/DET, the detection and the local search run unchanged on the leg's plan; the
local search's safe cells also exclude the leg's avoid set.

The map the planner sees (:func:`planning_scenario`) gives each task robot, as its
goal, a square inside the target of its last leg: where the env parks it, which the
arrival layer's parking rules read.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry.base import BaseGeometry

from controllers.abstraction.graph import RouteGraph
from controllers.abstraction.planner import OfflinePlanner, RobotPlan
from controllers.abstraction.regions import avoid_mask
from controllers.errors import ControllerError, RealisabilityError
from controllers.tasks.legs import Leg, TaskLegs, as_obstacles
from zonoenv.scenario import AbstractionParams, Region, Scenario

GRAPHS = 16  # route graphs with avoid sets kept (least recently used first out)
RETRIES = 3  # routes tried per leg when a local controller along one fails
GOAL_HALF = (0.3, 0.2, 0.15, 0.1, 0.05)  # [m] half sides tried for a planning goal square


def _clearance(s: Scenario, i: int) -> float:
    return s.robots[i].radius + (s.abstraction or AbstractionParams()).eps


def planning_scenario(s: Scenario) -> Scenario:
    """``s`` with each task robot's goal a square in the target of its task's last leg.

    Raises:
        ControllerError: a task has no accepted path at the controller's clearance.
    """
    robots = list(s.robots)
    for i, r in enumerate(s.robots):
        if r.task is None:
            continue
        legs = TaskLegs(s, i, _clearance(s, i))
        xy = np.asarray(r.start[:2])
        plan = legs.legs_from(legs.start_state(xy), xy)
        if plan is None:
            raise ControllerError(
                f"robot {i}: no path of the free space at the controller's clearance "
                f"{legs.clearance:g} m (radius + eps) satisfies its task {r.task!r}"
            )
        face = plan[-1].target if plan else legs.faces.polygons[int(legs.faces.locate(xy)[0])]
        robots[i] = replace(r, goal=_square_in(face, xy), task=None)
    return s.replace(robots=tuple(robots))


def _square_in(face: BaseGeometry, near: NDArray[np.float64]) -> Region:
    """A square inside ``face``, as large as :data:`GOAL_HALF` allows."""
    for h in GOAL_HALF:
        core = face.buffer(-h, join_style="mitre")
        if not core.is_empty:
            p = core.representative_point()
            return Region.box(p.x - h, p.x + h, p.y - h, p.y + h)
    p = face.representative_point()  # pragma: no cover - faces are wider than 0.1 m
    return Region.box(p.x - 0.01, p.x + 0.01, p.y - 0.01, p.y + 0.01)


@dataclass(frozen=True, eq=False)
class _MapWithAvoid:
    """What :class:`RouteGraph` reads of a scenario, with a leg's avoid set as obstacles."""

    scenario: Any
    obstacle_union: BaseGeometry

    def __getattr__(self, name: str) -> Any:
        return getattr(self.scenario, name)


@dataclass(eq=False)
class LegPlan:
    """A planned leg: the leg, its offline plan and the local search's safe cells."""

    leg: Leg
    plan: RobotPlan
    safe: NDArray[np.bool_]


@dataclass(eq=False)
class TaskDriver:
    """The task robots of one scenario over its offline stage.

    Args:
        planner: the offline stage of :func:`planning_scenario` of ``scenario``.
        scenario: the scenario with its tasks.
    """

    planner: OfflinePlanner
    scenario: Scenario
    legs: dict[int, TaskLegs] = field(default_factory=dict)
    current: dict[int, LegPlan | None] = field(default_factory=dict)
    _graphs: OrderedDict[bytes, RouteGraph] = field(default_factory=OrderedDict, repr=False)
    _safe: dict[bytes, NDArray[np.bool_]] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        for i, r in enumerate(self.scenario.robots):
            if r.task is not None:
                self.legs[i] = TaskLegs(self.scenario, i, self.planner.margin(i))

    @property
    def robots(self) -> list[int]:
        """The robots with tasks."""
        return sorted(self.legs)

    # -- reset ----------------------------------------------------------------------------

    def plan_all(self, poses: NDArray[np.float64]) -> dict[int, RobotPlan]:
        """Plan every leg of every task robot from ``poses`` ``(n, 3)`` (the episode's
        starts); return each robot's first leg plan (its state at the start accepting: no
        entry).

        Raises:
            ControllerError: a task with no accepted path, or a leg that cannot be planned.
        """
        first = {}
        self.current = {}
        for i, legs in self.legs.items():
            pose = np.asarray(poses[i], dtype=np.float64)
            q = legs.start_state(pose[:2])
            path = legs.legs_from(q, pose[:2])
            if path is None:
                raise ControllerError(
                    f"robot {i}: no path of the free space at the controller's clearance "
                    f"{legs.clearance:g} m satisfies its task {self.scenario.robots[i].task!r}"
                )
            at = pose
            planned = []
            for k, leg in enumerate(path):
                try:
                    planned.append(self.plan_leg(i, leg, at, check_start=k == 0))
                except (RealisabilityError, ValueError) as err:
                    raise ControllerError(
                        f"robot {i}: leg {k + 1} of its task {self.scenario.robots[i].task!r} "
                        f"(into {self._names(legs, leg)}) cannot be planned: {err}"
                    ) from None
                p = leg.target.representative_point()
                at = np.array([p.x, p.y, at[2]])
            self.current[i] = planned[0] if planned else None
            if planned:
                first[i] = planned[0].plan
        return first

    # -- online ---------------------------------------------------------------------------

    def update(self, robot: int, state: int, pose: NDArray[np.float64]) -> LegPlan | None:
        """The robot's next leg once the automaton is in ``state`` at ``pose`` ``(3,)``,
        or None while the current leg still applies (or the task is over)."""
        cur = self.current.get(robot)
        if cur is not None and cur.leg.q_from == state:
            return None
        legs = self.legs[robot]
        if legs.automaton.accepting[state]:
            self.current[robot] = None
            return None
        path = legs.legs_from(state, pose[:2])
        if not path:
            self.current[robot] = None
            return None
        try:
            nxt = self.plan_leg(robot, path[0], pose, check_start=True)
        except (RealisabilityError, ValueError):
            try:
                nxt = self.plan_leg(robot, path[0], pose, check_start=False)
            except (RealisabilityError, ValueError):
                self.current[robot] = None
                return None
        self.current[robot] = nxt
        return nxt

    def reclaim(self, robot: int, plan: RobotPlan, pose: NDArray[np.float64]) -> LegPlan | None:
        """The current leg again, from ``pose`` ``(3,)``, when another layer gave the robot
        ``plan`` toward its planning goal (a re-plan "home" after a refuge or a re-route
        aims at the square of the last leg) while legs before the last remain; else None.

        A plan into a refuge is left alone: the robot comes back from it with a plan home,
        which this then turns into the current leg."""
        cur = self.current.get(robot)
        if cur is None or cur.leg.final or plan is cur.plan:
            return None
        goal = self.planner.scenario.robots[robot].goal.polygon
        if not plan.route.exits[-1].intersects(goal):
            return None  # a refuge (or anything but the way home)
        try:
            nxt = self.plan_leg(robot, cur.leg, pose, check_start=True)
        except (RealisabilityError, ValueError):
            try:
                nxt = self.plan_leg(robot, cur.leg, pose, check_start=False)
            except (RealisabilityError, ValueError):
                return None
        self.current[robot] = nxt
        return nxt

    # -- one leg --------------------------------------------------------------------------

    def plan_leg(
        self, robot: int, leg: Leg, pose: NDArray[np.float64], check_start: bool
    ) -> LegPlan:
        """The offline plan of ``leg`` from ``pose`` ``(3,)``.

        Raises:
            RealisabilityError: no route, or every route tried fails at synthesis.
        """
        radius = self.scenario.robots[robot].radius
        extra = as_obstacles(leg.avoid, radius)
        graph = self._graph(extra)
        exclude: list[int] = []
        err: Exception | None = None
        for _ in range(RETRIES + 1):
            route = graph.route(robot, exclude=exclude, start=pose[:2], goal=leg.target)
            try:
                plan = self.planner.plan_route(
                    robot, route, pose, check_start=check_start, extra=extra
                )
                return LegPlan(leg, plan, self._safe_cells(robot, extra))
            except RealisabilityError as e:
                err = e
                if e.cell is None or e.cell in exclude or e.cell == route.cells[-1]:
                    raise
                exclude.append(e.cell)
        raise err  # type: ignore[misc]

    def _graph(self, extra: BaseGeometry) -> RouteGraph:
        if extra.is_empty:
            return self.planner.graph
        key = shapely.to_wkb(extra)
        got = self._graphs.get(key)
        if got is not None:
            self._graphs.move_to_end(key)
            return got
        base = self.planner.graph
        sc = self.planner.scenario
        union = shapely.union_all([sc.obstacle_union, extra])
        clearance = {i: base.clearance_of(i) for i in range(sc.n_robots)}
        got = RouteGraph(
            _MapWithAvoid(sc, union),
            self.planner.covering,
            clearance,
            min_width=base.min_width,
            hop_cost=base.hop_cost,
        )
        self._graphs[key] = got
        if len(self._graphs) > GRAPHS:
            self._graphs.popitem(last=False)
        return got

    def _safe_cells(self, robot: int, extra: BaseGeometry) -> NDArray[np.bool_]:
        margin = self.planner.margin(robot)
        key = shapely.to_wkb(extra) + repr(margin).encode()
        got = self._safe.get(key)
        if got is None:
            sc = self.planner.scenario
            union = shapely.union_all([sc.obstacle_union, extra])
            got = self._safe[key] = ~avoid_mask(self.planner.grid, union, sc.workspace, margin)
        return got

    @staticmethod
    def _names(legs: TaskLegs, leg: Leg) -> list[str]:
        return [
            n
            for n, on in zip(legs.regions.names, legs.faces.labels[leg.target_face], strict=True)
            if on
        ]


__all__ = ["GRAPHS", "LegPlan", "TaskDriver", "planning_scenario"]
