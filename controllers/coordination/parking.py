"""Parking order: a robot whose goal would block a robot still to come waits first
(beyond the paper).

A robot that reaches its goal is ended by the env and stays there for good, a body
that the others must go around (:meth:`DeadlockResolver._avoid_parked`,
:mod:`parked_routes`). Parked beside a door, at the mouth of a room's way in, or
between the goals deeper in a room, it can close the only way of a robot behind
it (measured on ``corridor:n_robots=20`` and ``doorways:n_robots=10``: the robot
behind had no plan around it, not even around its body, and timed out). Here a
robot about to park checks first (:class:`ParkingBoard`, called by the deadlock
resolver after each step):

* **Who it would block.** Robot A, within ``PARK_NEAR`` of its goal, *blocks*
  robot B (live, not parked) when B has a route to its goal from where it stands
  on the route graph with the parked robots as obstacles, and none once A's goal
  square is added (:mod:`parked_routes`: the square of side about 1 m that B
  would plan around, at the goal's centre, grown by B's clearance as every
  obstacle). Only robots B whose remaining route has a cell meeting A's goal
  square are tested (the others do not pass by it). Results are kept per cell B
  is in and per set of parked robots, and at most ``PARK_QUERIES`` route queries
  are made per step (about 20 ms each).
* **Hold.** A robot that blocks someone takes a refuge off that robot's remaining
  route (the resolver's refuges, :mod:`refuge`), a ``park_hold`` event naming the
  robots it waits for, and waits there while it still blocks a robot.
* **Release.** It goes home (a ``park_release`` event) when it blocks no one any
  more (they have gone by, or parked themselves), or after ``PARK_HOLD_MAX``
  seconds of holding in all (then ``detail: "time-out"``).
* **No deadlock.** A robot never holds for a robot that itself holds and has a
  smaller index, so two robots whose goals shut each other in never both wait (one
  of them cannot arrive in any order), and the time-out bounds every robot's
  holding: the order cannot wait forever.

Measured (``zonoenv bench``, seed 0, default noise and jitter, 2026-12-24, on a
2-core machine shared with two other benches, so wall-time budgets vary run to run),
before these changes / with them, :mod:`parked_routes`, the way home out of a refuge
(:func:`~controllers.coordination.refuge.plan_home_loose`) and no refuge through a
held door (:func:`~controllers.coordination.doors.crosses_held_door`): episodes in
which every robot arrives, ``doorways:n_robots=10`` 18/20 -> 20/20 (20/20 without
this parking order too: there the routes around parked robots and the door rule did
it), ``doorways:n_robots=20`` 4/5 -> 5/5, ``corridor:n_robots=20`` 0/5 (89/100 robots)
-> 5/5 (without this parking order 4/5, 97/100: a small effect in 5 episodes), zero
contacts throughout; ``junction``, ``maze``, ``packed`` at 10 robots 20/20 before
and after (20 episodes), ``corridor:n_robots=10`` 19/20 -> 18/20 (the episode lost,
layout 832335423, arrives 10/10 in three reruns alone, with and without the order,
and in an earlier bench of this branch). On
``random:n_robots=4`` (pinned episode 2) a hold that turned out not to be needed cost
3 s of makespan.

The test uses every unfinished robot's remaining route, which is fleet-level
knowledge, as the deadlock resolver's refuges use a blocker's route. Only waits
are added (a refuge is an offline plan like any other), so the safety argument of
:mod:`agent` holds unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely

from controllers.abstraction.planner import OfflinePlanner
from controllers.coordination.messages import EventLog
from controllers.coordination.parked_routes import ParkedRoutes
from controllers.errors import ControllerError

PARK_NEAR = 1.5  # [m] a robot this near its goal's centre checks whom its parking blocks
PARK_HOLD_MAX = 60.0  # [s] a robot holds at most this long in all, then parks anyway
PARK_QUERIES = 8  # route queries per step at most (the rest wait for the next step)


@dataclass(eq=False)
class ParkingBoard:
    """Which robots about to park would block others, and their holds.

    Args:
        planner: the scenario's offline stage.
        agents: the fleet's agents by name.
        routes: route graphs with parked squares (:class:`ParkedRoutes`).
        log: the episode's event log.
        tau: the control period [s].

    Attributes:
        holding: robot -> the robots it holds for (while in its parking refuge).
        held_seconds: robot -> seconds held so far in all.
    """

    planner: OfflinePlanner
    agents: dict
    routes: ParkedRoutes
    log: EventLog
    tau: float = 0.3
    holding: dict[str, tuple[str, ...]] = field(default_factory=dict)
    held_seconds: dict[str, float] = field(default_factory=dict)
    _reach: dict[tuple, bool] = field(default_factory=dict, repr=False)
    _queries: int = field(default=0, repr=False)

    def goal_square(self, a: str, viewer: str) -> tuple[float, float, float]:
        """The square ``(x, y, half)`` [m] that ``viewer`` would plan around with ``a``
        parked at its goal's centre (as :meth:`DeadlockResolver._avoid_parked` does)."""
        goal = self.planner.scenario.robots[self.agents[a].index].goal.polygon
        c = goal.centroid
        return (round(c.x, 4), round(c.y, 4), self._half(viewer, float(self.agents[a].radius)))

    def _half(self, viewer: str, radius: float) -> float:
        eps = self.planner.params.eps
        eta = max(self.planner.params.state_eta[:2])
        margin = self.planner.margin(self.agents[viewer].index)
        return round(max(2 * eps + eta - margin / math.sqrt(2), radius), 4)

    def parked_squares(self, viewer: str, parked: dict[str, np.ndarray]) -> tuple:
        """The squares of the robots parked for good (``parked``: name -> pose ``(3,)``)
        as ``viewer`` plans around them."""
        out = []
        for b, pose in sorted(parked.items()):
            r = float(self.planner.scenario.robots[int(b.rsplit("_", 1)[1])].radius)
            out.append((round(float(pose[0]), 4), round(float(pose[1]), 4), self._half(viewer, r)))
        return tuple(sorted(out))

    def _reachable(self, b: str, squares: tuple) -> bool | None:
        """Whether ``b`` has a route home from where it stands around ``squares``
        (None: not known yet, the step's query budget is spent)."""
        ag = self.agents[b]
        pose = ag.next_pose
        if pose is None:
            return None
        cell = ag.plan.stages[min(ag.stage, len(ag.plan.stages) - 1)].cell
        key = (b, id(ag.plan), cell, squares)
        got = self._reach.get(key)
        if got is not None:
            return got
        if self._queries >= PARK_QUERIES:
            return None
        self._queries += 1
        try:
            self.routes.graph(squares).route(ag.index, start=np.asarray(pose[:2]))
            got = True
        except (ControllerError, ValueError):
            got = False
        if len(self._reach) > 4096:
            self._reach.clear()
        self._reach[key] = got
        return got

    def blocked(
        self, a: str, live: set[str], parked: dict[str, np.ndarray]
    ) -> tuple[list[str], bool]:
        """The live robots (besides ``a``) that ``a`` parked at its goal would block:
        they have a route home around the parked robots now, and none with ``a`` too;
        and whether some robot could not be tested this step (query budget spent)."""
        out = []
        unknown = False
        polys = self.planner.covering.polygons
        for b in sorted(live):
            if b == a or b not in self.agents:
                continue
            held = self.holding.get(b)
            if held is not None and self.agents[b].index < self.agents[a].index:
                continue  # it holds itself and goes after us: no cycle of holds
            bg = self.agents[b]
            x, y, h = self.goal_square(a, b)
            grow = h + self.planner.margin(bg.index)
            box = shapely.box(x - grow, y - grow, x + grow, y + grow)
            cells = {st.cell for st in bg.plan.stages[bg.stage :]}
            if not any(polys[c].intersects(box) for c in cells):
                continue  # its remaining route does not pass by our goal
            base = self.parked_squares(b, parked)
            now_ok = self._reachable(b, base)
            if now_ok is None:
                unknown = True
            if not now_ok:
                continue  # blocked already (or not known yet): our parking changes nothing
            with_a = self._reachable(b, tuple(sorted((*base, (x, y, h)))))
            if with_a is None:
                unknown = True
            elif not with_a:
                out.append(b)
        return out, unknown

    def near_goal(self, a: str) -> bool:
        """Whether ``a``'s next pose lies within ``PARK_NEAR`` of its goal's centre."""
        ag = self.agents[a]
        pose = ag.next_pose
        if pose is None:
            return False
        c = self.planner.scenario.robots[ag.index].goal.polygon.centroid
        return math.hypot(pose[0] - c.x, pose[1] - c.y) <= PARK_NEAR

    def may_hold(self, a: str) -> bool:
        """Whether ``a`` has holding time left (``PARK_HOLD_MAX``)."""
        return self.held_seconds.get(a, 0.0) < PARK_HOLD_MAX

    def start_step(self) -> None:
        """Reset the step's query budget."""
        self._queries = 0

    def hold(self, now: float, a: str, whom: list[str]) -> None:
        """Record that ``a`` holds (in a refuge) for ``whom``."""
        self.holding[a] = tuple(whom)
        self.log.event(now, a, "park_hold", ",".join(whom))

    def tick(self, a: str) -> None:
        """Count one step of holding for ``a``."""
        self.held_seconds[a] = self.held_seconds.get(a, 0.0) + self.tau

    def release(self, now: float, a: str, detail: str) -> None:
        """``a`` stops holding and goes home."""
        whom = self.holding.pop(a, ())
        self.log.event(now, a, "park_release", ",".join(whom), detail=detail)


def parked_poses(agents: dict, live: set[str]) -> dict[str, np.ndarray]:
    """Robots of the fleet that no longer act, by name: the pose ``(3,)`` after their
    last decided step (where the env ended them)."""
    out = {}
    for name, ag in agents.items():
        if name not in live and ag.next_pose is not None:
            out[name] = np.asarray(ag.next_pose)
    return out


def order_parking(resolver, now: float, live: set[str], infos: dict) -> None:
    """After a step: a robot near its goal whose parking there would block a robot
    still to come takes a refuge off those robots' ways and holds (``park_hold``).

    Args:
        resolver: the fleet's :class:`~controllers.coordination.deadlock.DeadlockResolver`
            (its ``parking`` board, agents, refuges).
        now: the env time [s].
        live: the robots that still act.
        infos: this step's infos by agent name.
    """
    board = resolver.parking
    if board is None:
        return
    board.start_step()
    agents = resolver.agents
    parked = None
    for a in sorted(live, key=lambda n: agents[n].priority):
        if a in resolver.refuges or not board.near_goal(a) or not board.may_hold(a):
            continue
        if parked is None:
            parked = parked_poses(agents, live)
        whom, _ = board.blocked(a, live, parked)
        if not whom:
            continue
        avoid: set[int] = set()
        for b in whom:
            bg = agents[b]
            avoid |= {st.cell for st in bg.plan.stages[bg.stage :]}
        if resolver._take_refuge(now, a, whom[0], infos, avoid=frozenset(avoid)):
            resolver.refuges[a].parking = True
            board.hold(now, a, whom)


def leave_parking(resolver, now: float, name: str, live: set[str]) -> None:
    """A robot holding before its goal (in a parking refuge of ``resolver``) goes home
    when it blocks no one any more, or when its holding time is spent (``park_release``);
    arguments as :func:`order_parking`'s."""
    board = resolver.parking
    ag = resolver.agents[name]
    board.tick(name)
    detail = "time-out"
    if board.may_hold(name):
        whom, unknown = board.blocked(name, live, parked_poses(resolver.agents, live))
        if whom or unknown:
            return  # still in someone's way (or not known yet): keep holding
        detail = "passed"
    plan = resolver._plan_out(ag)
    if plan is None:
        return
    ag.replace_plan(plan, ag.next_pose)
    del resolver.refuges[name]
    board.release(now, name, detail)


__all__ = [
    "PARK_HOLD_MAX",
    "PARK_NEAR",
    "PARK_QUERIES",
    "ParkingBoard",
    "leave_parking",
    "order_parking",
    "parked_poses",
]
