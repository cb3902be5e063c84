"""Deadlock detection and resolution by graph-level re-routing (beyond the paper).

A *deadlock* is a robot that has made no progress (its cost to go has not
improved) for ``steps`` steps while blocked by a neighbour (condition (9)) that
makes no progress either, or that no longer acts; this also catches livelocks,
where two robots keep stepping back and forth in front of each other. The
robot that gives way is the lower-priority one of the pair, or the blocked one
if its blocker no longer acts. It removes the covering
cells that hold the blocker from its graph, plans a new route from where it
stands (local controllers for new cells are synthesised on demand and
cached), and drives on. If no route avoids those cells it takes refuge: it
plans to the nearest cell off the blocker's remaining route, waits there until
the blocker has moved on (out of its sensing radius, or off the cells of its
way home from the refuge), and re-plans to its goal; a robot that makes no
progress towards its refuge for twice ``steps`` steps gives the refuge up and
re-plans to its goal. Every deadlock gets a ``deadlock`` event and
one of ``reroute`` / ``refuge`` / ``unresolved`` events, and an ``ended``
event when both robots move again.

Prevention comes first where it can: a robot that no longer acts (parked at
its goal, or crashed) stays where it is for good, so a robot whose prediction
meets one re-plans at once with it as an obstacle of its abstraction (a
``parked`` event; :meth:`DeadlockResolver._avoid_parked`), and later re-plans
(re-routes, the way home from a refuge, recovery) keep planning around it.
In ``random:n_robots=10`` most deadlocks were a robot facing a parked one.
Those re-plans may take a route found on a route graph that knows the parked
robots (:mod:`parked_routes`), and a robot whose parking would close the way of a
robot still to come holds in a refuge first (:mod:`parking`; ``park_hold`` /
``park_release`` events). A refuge whose way crosses a door that another robot
holds is refused (:func:`~controllers.coordination.doors.crosses_held_door`).

On a map with narrow passages or doors (:mod:`doors`) the resolver also keeps the
fleet's passage claims (:class:`~controllers.coordination.passages.PassageBoard`,
updated after each step; ``claim`` / ``grant`` / ``release`` events), and a robot
that holds for a grant is waiting its turn, not deadlocked: it is never made a
deadlock's loser for that.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely

from controllers.abstraction.planner import OfflinePlanner
from controllers.coordination.doors import crosses_held_door, find_doors, passage_board
from controllers.coordination.exits import exit_clearers
from controllers.coordination.messages import EventLog
from controllers.coordination.modes import Mode
from controllers.coordination.parked_routes import ParkedRoutes
from controllers.coordination.parking import ParkingBoard, leave_parking, order_parking
from controllers.coordination.passages import PassageBoard
from controllers.coordination.refuge import plan_home_loose, plan_refuge
from controllers.errors import ControllerError


@dataclass
class _Refuge:
    blocker: str
    since: float
    cells: tuple[int, ...] = ()
    parking: bool = False  # holds before parking at its goal (:mod:`parking`)


@dataclass(eq=False)
class DeadlockResolver:
    """Watches the agents after each step and resolves deadlocks."""

    planner: OfflinePlanner
    agents: dict
    log: EventLog
    steps: int = 10
    _tau: float = 0.3
    active: dict[tuple[str, str], dict] = field(default_factory=dict)
    refuges: dict[str, _Refuge] = field(default_factory=dict)
    attempts: dict[tuple[str, str], int] = field(default_factory=dict)
    # passage claims (:mod:`passages`): "manager" (each passage's manager, reached
    # within R of it, plus robot-to-robot relaying), "relay" (robot to robot only), "" (off)
    claims: str = "manager"
    board: PassageBoard | None = None
    doors: bool = True  # doors in thin walls get claims too (:mod:`doors`)
    # routes around parked robots from a route graph that knows them (:mod:`parked_routes`)
    parked_routes: ParkedRoutes | None = None
    # parking order: robots whose parked goal would block others hold first (:mod:`parking`)
    parking: ParkingBoard | None = None
    loose_home: bool = True  # out of a refuge, a plan home may start off the domains

    def __post_init__(self) -> None:
        zones = next((ag.zones for ag in self.agents.values() if ag.zones), None) or []
        sc = self.planner.scenario
        doors = find_doors(sc.bounds, sc.obstacle_union) if self.claims and self.doors else []
        if not self.claims or not (zones or doors):
            return
        reach = float(sc.sensing_radius) if self.claims == "manager" else None
        polys = self.planner.covering.polygons
        self.board = passage_board(list(zones), doors, sc, polys, self.log, reach)
        for name, ag in self.agents.items():
            ag.zones = self.board.view(name, list(self.board.zones))

    def _stands(self, name: str, live: set[str]) -> bool:
        if name not in live:
            return True
        ag = self.agents[name]
        return ag.no_progress >= max(1, self.steps // 2) or ag.mode is Mode.IDLE

    def update(self, now: float, live: list[str], infos: dict) -> None:
        """Check for deadlocks after this step's decisions and act on them."""
        live_set = set(live)
        self._avoid_parked(now, live_set, infos)
        self._end_finished(now, live_set)
        self._leave_refuges(now, live_set, infos)
        order_parking(self, now, live_set, infos)
        self._recover(now, live)
        for a in live:
            ag = self.agents[a]
            if ag.no_progress < self.steps or not ag.blocked_by or a in self.refuges:
                continue
            if self.board is not None and ag.held > 0:
                continue  # waits for a passage grant (first come first served), not stuck
            for b in sorted(ag.blocked_by):
                if not self._stands(b, live_set):
                    continue
                pair = tuple(sorted((a, b)))
                state = self.active.get(pair)
                if state is not None and now < state["retry"]:
                    continue
                if self._resolve(now, pair, a, b, live_set, infos, state):
                    break
        if self.board is not None:
            self._clear_exits(now, live_set, infos)
            self.board.update(round(now / self._tau), now, self.agents, live, infos)

    def _clear_exits(self, now: float, live: set[str], infos: dict) -> None:
        """A robot that waits for a grant in front of a mouth where a granted robot is
        to come out takes refuge off that robot's route (and comes back when it has
        gone by, see :meth:`_leave_refuges`): :func:`~controllers.coordination.exits.
        exit_clearers` says who (corridors and junctions; not doors)."""
        for name, who in exit_clearers(self.board, self.agents, live, self.refuges):
            self._take_refuge(now, name, who, infos)

    def _resolve(
        self, now: float, pair: tuple, a: str, b: str, live: set[str], infos: dict, state
    ) -> bool:
        """Try the next way out for this pair; returns True if something was done.

        The ways, in order, cycling when the same two robots deadlock again (the
        attempt count survives the deadlock "ending"): re-route the lower-priority
        robot, re-route the other, send the lower-priority one to a refuge, send
        the other. A robot that no longer acts is never asked to move.
        """
        order = [a]
        if b in live:
            order = sorted((a, b), key=lambda n: self.agents[n].priority, reverse=True)
        other_of = {a: b, b: a}
        ways = [("reroute", n) for n in order] + [("refuge", n) for n in order]
        tried = self.attempts.get(pair, 0)
        if state is None:
            self.log.event(
                now,
                order[0],
                "deadlock",
                other_of[order[0]],
                stuck_steps=int(self.agents[a].no_progress),
                attempt=tried + 1,
            )
        how, who = "unresolved", order[0]
        for k in range(len(ways)):
            kind, robot = ways[(tried + k) % len(ways)]
            done = (
                self._reroute(now, robot, other_of[robot], infos) != "unresolved"
                if kind == "reroute"
                else self._take_refuge(now, robot, other_of[robot], infos)
            )
            if done:
                how, who = kind, robot
                self.attempts[pair] = tried + k + 1
                break
        else:
            self.log.event(now, who, "unresolved", other_of[who])
        since = state["since"] if state is not None else now
        retry = now + self.steps * self._tau
        self.active[pair] = {"since": since, "how": how, "loser": who, "retry": retry}
        return True

    def _pose_of(self, name: str, viewer: str, infos: dict) -> np.ndarray:
        info = infos.get(viewer, {})
        for k, b in enumerate(info.get("neighbors", ())):
            if b == name:
                return np.asarray(info["neighbor_poses"][k])
        return np.asarray(infos[name]["pose"]) if name in infos else np.full(3, np.nan)

    def _blocked_cells(self, loser: str, pose: np.ndarray) -> list[int]:
        """Cells of ``loser``'s remaining route that hold the blocker (its eps-box)
        but not ``loser`` itself."""
        ag = self.agents[loser]
        polys = self.planner.covering.polygons
        eps = self.planner.params.eps
        box = shapely.box(pose[0] - eps, pose[1] - eps, pose[0] + eps, pose[1] + eps)
        me = shapely.Point(ag.pose[0], ag.pose[1])
        cells = {st.cell for st in ag.plan.stages[ag.stage :]}
        return sorted(c for c in cells if polys[c].intersects(box) and not polys[c].covers(me))

    def _reroute(self, now: float, loser: str, other: str, infos: dict) -> str:
        ag = self.agents[loser]
        blocker = self._pose_of(other, loser, infos)
        exclude = self._blocked_cells(loser, blocker)
        if not exclude:
            return "unresolved"
        try:
            plan = self.planner.plan(
                ag.index,
                exclude=exclude,
                start=ag.next_pose,
                obstacles=tuple(sorted(ag.parked.values())),
            )
        except ControllerError:
            return "unresolved"
        ag.replace_plan(plan, ag.next_pose)
        self.log.event(now, loser, "reroute", other, excluded=exclude, cells=list(plan.route.cells))
        return "reroute"

    def _take_refuge(
        self, now: float, loser: str, other: str, infos: dict, avoid: frozenset[int] = frozenset()
    ) -> bool:
        if loser not in self.agents:
            return False
        ag = self.agents[loser]
        their = set(avoid)
        if other in self.agents:
            oa = self.agents[other]
            their |= {st.cell for st in oa.plan.stages[oa.stage :]}
        holding = set(self._blocked_cells(loser, self._pose_of(other, loser, infos)))
        their |= holding
        # nor where the blocker stands, nor where another robot already shelters
        polys = self.planner.covering.polygons
        blocker = self._pose_of(other, loser, infos)
        if np.all(np.isfinite(blocker)):
            spot = shapely.Point(blocker[0], blocker[1])
            their |= {c for c, poly in enumerate(polys) if poly.covers(spot)}
        for name, ref in self.refuges.items():
            if name != loser:
                their |= set(ref.cells)
        try:
            plan = plan_refuge(
                self.planner,
                ag.index,
                ag.next_pose,
                avoid_cells=their,
                exclude=holding,
                check_start=False,
                accept=lambda plan: not crosses_held_door(self.board, plan, loser),
            )
        except ControllerError:
            return False
        ag.replace_plan(plan, ag.next_pose)
        self.refuges[loser] = _Refuge(blocker=other, since=now, cells=(plan.route.cells[-1],))
        self.log.event(now, loser, "refuge", other, cells=list(plan.route.cells))
        return True

    def _leave_refuges(self, now: float, live: set[str], infos: dict) -> None:
        for name, ref in list(self.refuges.items()):
            if name not in live:
                del self.refuges[name]
                if ref.parking and self.parking is not None:
                    self.parking.holding.pop(name, None)
                continue
            ag = self.agents[name]
            if ref.parking and self.parking is not None:
                leave_parking(self, now, name, live)
                continue
            if not ag.plan.at_goal(ag.pose):
                if ag.no_progress < 2 * self.steps:
                    continue  # still on the way to the refuge
                plan = self._plan_out(ag)  # stuck on the way: give the refuge up
                if plan is not None:
                    ag.replace_plan(plan, ag.next_pose)
                    del self.refuges[name]
                    self.log.event(now, name, "resume", ref.blocker, detail="refuge unreachable")
                continue
            info = infos[name]
            near = ref.blocker in info.get("neighbors", ())
            plan = self._plan_out(ag)
            if plan is None:
                continue
            if near and ref.blocker in live:
                oa = self.agents[ref.blocker]
                other_ref = self.refuges.get(ref.blocker)
                if other_ref is not None:
                    # both shelter: the higher-priority one goes first
                    if ag.priority > oa.priority:
                        continue
                else:
                    start = plan.stage_of(ag.next_pose, 0, lookahead=len(plan.stages)) or 0
                    mine = {st.cell for st in plan.stages[start:]}  # the way home from here
                    theirs = {st.cell for st in oa.plan.stages[oa.stage :]}
                    if mine & theirs:
                        continue  # the blocker still needs cells of our way home
            ag.replace_plan(plan, ag.next_pose)
            del self.refuges[name]
            self.log.event(now, name, "resume", ref.blocker, detail="left the refuge")

    def _recover(self, now: float, live: list[str]) -> None:
        """A robot whose next pose lies outside every remaining winning domain re-plans."""
        for name in live:
            ag = self.agents[name]
            if ag.prediction is None or name in self.refuges or ag.local is not None:
                continue  # mid local plan, the robot may be between winning domains
            pose = ag.next_pose
            if ag.plan.stage_of(pose, ag.stage) is not None:
                continue
            plan = self._plan_home(ag)
            if plan is not None:
                ag.replace_plan(plan, pose)
                self.log.event(now, name, "recover", None, cells=list(plan.route.cells))

    def _avoid_parked(self, now: float, live: set[str], infos: dict) -> None:
        """Robots that no longer act (parked at their goal, or crashed) stay where they
        are for good: a robot whose prediction meets one (condition (9)) re-plans with
        it as an obstacle of its abstraction, at once, instead of waiting for the
        deadlock test (a ``parked`` event; ``unresolved`` in its detail if no plan
        avoids it, and the robot keeps its plan). The obstacle is the square of
        half-width ``2 eps + eta - (radius + eps) / sqrt(2)`` around the sensed centre:
        grown by the robot's margin it covers every cell whose eps-box meets the
        parked robot's, so the new offline path passes the cell test of detection."""
        eps = self.planner.params.eps
        eta = max(self.planner.params.state_eta[:2])
        for name in sorted(live):
            ag = self.agents[name]
            if name in self.refuges or not ag.conflicts:
                continue
            new = [b for b in ag.conflicts if b not in live and b not in ag.parked]
            if not new:
                continue
            for b in new:
                pose = self._pose_of(b, name, infos)
                if not np.all(np.isfinite(pose)):
                    continue
                margin = self.planner.margin(ag.index)
                half = max(2 * eps + eta - margin / math.sqrt(2), self._radius(b))
                ag.parked[b] = (round(float(pose[0]), 4), round(float(pose[1]), 4), half)
            plan = self._plan_home(ag)
            detail = {"obstacles": sorted(ag.parked)}
            if plan is None:
                detail["unresolved"] = True
            else:
                ag.replace_plan(plan, ag.next_pose)
                detail["cells"] = list(plan.route.cells)
            self.log.event(now, name, "parked", ",".join(new), **detail)

    def _radius(self, name: str) -> float:
        if name in self.agents:
            return float(self.agents[name].radius)
        return float(self.planner.scenario.robots[int(name.rsplit("_", 1)[1])].radius)

    def _plan_out(self, ag):
        """A plan home out of a refuge: :meth:`_plan_home`'s, else one that may start
        outside the first controller's winning domain, as the plan to the refuge may
        (:func:`~controllers.coordination.refuge.plan_home_loose`); None if neither."""
        plan = self._plan_home(ag)
        if plan is not None or not self.loose_home:
            return plan
        boxes = tuple(sorted(ag.parked.values()))
        graph = self.parked_routes.graph(boxes) if boxes and self.parked_routes else None
        try:
            return plan_home_loose(self.planner, ag.index, ag.next_pose, graph, boxes)
        except (ControllerError, ValueError):
            return None

    def _plan_home(self, ag):
        """A plan to the robot's own goal from where it stands, around the robots it
        knows to be parked: its first plan if that still wins from here, else a new
        route around their detection boxes, else one around their bodies alone (None if
        neither exists)."""
        pose = ag.next_pose
        boxes = tuple(sorted(ag.parked.values()))
        if not boxes:
            first = self.planner.plan(ag.index)
            if first.stage_of(pose, 0, lookahead=len(first.stages)) is not None:
                return first
        try:
            return self.planner.plan(ag.index, start=pose, obstacles=boxes)
        except ControllerError:
            pass
        # the route graph does not know the boxes: a route found with them in the graph
        # may go around where the planner's retries found none (:mod:`parked_routes`)
        plan = self.parked_routes.plan(ag.index, pose, boxes) if self.parked_routes else None
        if plan is not None:
            return plan
        # No way keeps the cell test of detection clear of the parked robots (their boxes
        # close a gap next to a goal, say): plan around their bodies alone. The local
        # controllers still avoid each body grown by radius + eps, and near one the local
        # layer's close-range constraints (exact capsules) decide each step, so nothing is
        # loosened; without this the robot would wait in its refuge to the time limit.
        tight = tuple(sorted((x, y, self._radius(b)) for b, (x, y, _) in ag.parked.items()))
        if tight == boxes:
            return None
        try:
            return self.planner.plan(ag.index, start=pose, obstacles=tight)
        except ControllerError:
            pass
        return self.parked_routes.plan(ag.index, pose, tight) if self.parked_routes else None

    def _end_finished(self, now: float, live: set[str]) -> None:
        for pair, info in list(self.active.items()):
            a, b = pair
            gone = any(n not in live for n in pair)
            loser = info["loser"]
            moving = loser in live and self.agents[loser].no_progress == 0
            if moving:
                info["moving"] = info.get("moving", 0) + 1
            else:
                info["moving"] = 0
            if gone or info["moving"] >= max(2, self.steps // 2):
                how = "waited it out" if info["how"] == "unresolved" else info["how"]
                self.log.event(
                    now,
                    info["loser"],
                    "ended",
                    b if info["loser"] == a else a,
                    how=how,
                    lasted=round(now - info["since"], 3),
                )
                del self.active[pair]
