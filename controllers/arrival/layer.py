"""The arrival layer: who may hold which part of the route graph, and who waits.

One layer over REG/DET (see ``docs/arrival.md`` for the argument). Each step, after
every robot's REG/DET decision, :meth:`ArrivalLayer.decide` reads the fleet
(:class:`~controllers.arrival.fleet.RobotView`) and returns an
:class:`~controllers.arrival.fleet.ArrivalPlan`, changing nothing;
:meth:`ArrivalLayer.commit` applies it to the agents in one place. The decision, in
order:

1. **Resources.** Passages (:mod:`.board`): claims, grants, holds. Goal cells
   (:mod:`.parking`): a robot about to park (its prediction enters its goal, or the
   passage its route ends in) whose parking would cut a robot still to come holds and
   yields (rank ``RANK_YIELD``). Robots parked for good: a robot whose detection meets
   one (an exact event) re-plans around every parked robot it knows of
   (:meth:`~.replan.Replanner.home`). Shared goal regions got slots at reset (:mod:`.slots`).
2. **Refuges.** A robot in a refuge goes home when none of the robots it gave way to
   still has, on its remaining route, a cell of its way home; held up short of its
   refuge, also only once none of them has its place on its route or stands for it
   (:func:`~.escalation.leave_refuges`).
3. **Wait-for graph** (:mod:`.waitfor`): the step's waits; a deadlock is a cycle of
   robots standing still for two steps. **One escalation**: its member of least
   priority that can gives way, first by a route around the cells that hold the others,
   else by a refuge off their routes, trying the next member and way on the next
   deadlock of the same robots (a count). The robot that gave way counts one more
   ``yield``, which ranks it above those it yielded to from then on (its priority key
   is ``(rank, -yields, index)``), so no robot gives way for ever.

A robot on its way to a refuge it took ranks as a passage holder (its yield count then
orders it before the robots it gave way to, :func:`on_way_to_refuge`).

Ranks set the local layer's priority order between steps, one total order per step,
and every directive only adds a wait or changes a target, so REG/DET's safety argument
holds unchanged. Nothing counts time: every rule is a condition on the state.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np
import shapely

from controllers.abstraction.planner import OfflinePlanner
from controllers.arrival.board import REQUEST_AHEAD, BoardRobot, Claim, step_board
from controllers.arrival.directives import (
    RANK_DEFAULT,
    RANK_INSIDE,
    RANK_PASSAGE,
    RANK_YIELD,
    ArrivalEvent,
    Directive,
    Hold,
    WaitReason,
)
from controllers.arrival.escalation import cell_tree, escalate, leave_refuges
from controllers.arrival.fleet import ArrivalPlan, RobotView, Shelter
from controllers.arrival.parking import Body, ParkingMap
from controllers.arrival.passages import Passage
from controllers.arrival.replan import Replanner
from controllers.arrival.target import Target, TargetKind, on_way_to_refuge
from controllers.arrival.traversal import Traversals
from controllers.arrival.waitfor import Wait, deadlocks
from zonoenv.scenario import Region

_ORDERED = frozenset({WaitReason.PASSAGE, WaitReason.FILE, WaitReason.PARKING})


@dataclass(eq=False)
class ArrivalLayer:
    """The fleet's arrival layer (see the module docstring).

    Args:
        planner: the scenario's offline stage.
        targets: every acting robot's first target, by name.
        passages: the map's passages (:func:`~.passages.find_passages`).
        parking: the safe cells' connectivity (:class:`~.parking.ParkingMap`).

    Attributes:
        targets: every robot's current target (read it; change it with :meth:`set_goal`).
        claims: the passage claims.
        parked: the robots parked for good, by name.
        deadlocked: the members of the last step's deadlocks.
    """

    planner: OfflinePlanner
    targets: dict[str, Target]
    passages: list[Passage]
    parking: ParkingMap
    claims: dict[str, Claim] = field(default_factory=dict)
    parked: dict[str, Body] = field(default_factory=dict)
    known: dict[str, frozenset[str]] = field(default_factory=dict)
    shelters: dict[str, Shelter] = field(default_factory=dict)
    yields: dict[str, int] = field(default_factory=dict)
    rerouted: dict[str, tuple[tuple[float, float], frozenset]] = field(default_factory=dict)
    attempts: dict[tuple[str, ...], int] = field(default_factory=dict)
    deadlocked: frozenset[str] = frozenset()
    waits: list[Wait] = field(default_factory=list)
    fresh: Mapping[str, int] = field(default_factory=dict)
    replanner: Replanner = field(init=False)
    traversals: Traversals = field(init=False)
    _pending: dict[str, Target] = field(default_factory=dict, repr=False)
    _tree: shapely.STRtree | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self.replanner = Replanner(self.planner)
        self.traversals = Traversals(self.passages)

    def cell_tree(self) -> shapely.STRtree:
        """An STRtree of the covering cells (built on first use)."""
        if self._tree is None:
            self._tree = cell_tree(self.planner.covering.polygons)
        return self._tree

    # -- the public interface of targets (a task layer swaps goals here) ----------------

    def target(self, name: str) -> Target:
        """The robot's current target."""
        return self.targets[name]

    def set_goal(self, name: str, target: Target) -> None:
        """Give robot ``name`` a new target from the next step on (a mission's next
        region, with its own plan): applied by the next :meth:`commit`, in one place
        with the layer's own directives. A refuge the robot is in is left."""
        if name not in self.targets:
            raise KeyError(f"ArrivalLayer.set_goal: unknown robot {name!r}")
        self._pending[name] = target

    # -- one step -----------------------------------------------------------------------

    def decide(
        self, step: int, robots: Mapping[str, RobotView], gone: Mapping[str, Body]
    ) -> ArrivalPlan:
        """The layer's decision after this step's REG/DET decisions (module docstring).

        Args:
            step: the env step.
            robots: the live robots after their decisions.
            gone: the robots that no longer act (parked or ended by a contact), with
                where they stand.
        """
        events: list[ArrivalEvent] = []
        parked = {**self.parked, **gone}
        for name in gone:
            if name not in self.parked:
                events.append(ArrivalEvent(name, "parked_for_good"))
        targets: dict[str, Target] = {}
        known = dict(self.known)
        shelters = dict(self.shelters)
        for name, t in self._pending.items():
            if name in robots:
                targets[name] = t
                shelters.pop(name, None)
                events.append(ArrivalEvent(name, "target", None, (("kind", t.kind.value),)))
        order = sorted(robots)
        board = step_board(
            self.passages,
            self.claims,
            [
                BoardRobot(
                    r.name,
                    r.index,
                    r.pose[:2],
                    self.traversals.next(r.plan, r.stage, REQUEST_AHEAD),
                )
                for r in (robots[n] for n in order)
            ],
            step,
        )
        for name, kind, k, detail in board.events:
            events.append(ArrivalEvent(name, kind, None, (("passage", k), *detail.items())))
        holds = {n: list(h) for n, h in board.holds.items()}
        waits = [
            Wait(n, w, h.reason)
            for n, hs in board.holds.items()
            for h in hs
            if h.reason is not WaitReason.CROSS or _same_hold(robots[n].hold, h)
            for w in h.waits_for
        ]
        yielding = set()
        for n in order:
            cut = self._parking_cut(robots[n], robots, parked, board.claims.get(n))
            if cut is not None:
                hold, whom = cut
                holds.setdefault(n, []).append(hold)
                waits.extend(Wait(n, w, WaitReason.PARKING) for w in whom)
                yielding.add(n)
        for n in order:
            r = robots[n]
            if n in targets:
                continue
            new = self._around_parked(r, parked, known, events)
            if new is None and n not in shelters:
                new = self._recover(r, parked, known, events)
            if new is not None:
                targets[n] = new
        leave_refuges(self, robots, parked, known, shelters, targets, waits, events)
        for n in order:
            r = robots[n]
            if r.standing and r.hold is None:
                waits.extend(Wait(n, b, WaitReason.BLOCKED) for b in r.blockers)
        # a robot with a new target is at work on it until it moves in position, decides
        # to stand (zero input), or has turned in place for as many steps as a half turn
        # takes at its largest turn rate: turning towards a refuge is not waiting, turning
        # back and forth for longer is
        fresh = {
            n: age + 1
            for n, age in self.fresh.items()
            if n in robots
            and robots[n].standing
            and not robots[n].halted
            and age < self._turn_steps(robots[n].index)
        }
        still = {n for n in order if robots[n].standing and robots[n].stood} - set(fresh)
        cycles = deadlocks(waits, still)
        attempts = dict(self.attempts)
        yields = dict(self.yields)
        rerouted = {
            n: (at, routes)
            for n, (at, routes) in self.rerouted.items()
            if n in robots and (float(robots[n].pose[0]), float(robots[n].pose[1])) == at
        }
        for cycle in cycles:
            if any(m in targets for m in cycle):
                continue  # one of them changes its plan already: see what that does
            escalate(self, cycle, robots, parked, known, targets, shelters, attempts,
                     yields, events, board.claims, rerouted)  # fmt: skip
        directives = {}
        waiting = {w.robot for w in waits if w.reason in _ORDERED}
        for n in order:
            # the order of the resources is the local layer's order too: robots that wait
            # for a resource yield to everyone, robots in a door go first, then the robots
            # that hold a passage
            rank = RANK_DEFAULT
            if n in waiting or n in yielding:
                rank = RANK_YIELD
            elif board.inside(n, self.passages, robots[n].pose[:2]):
                rank = RANK_INSIDE
            elif board.holding(n) or (
                n in shelters and on_way_to_refuge(targets.get(n, self.targets[n]), robots[n].pose)
            ):
                rank = RANK_PASSAGE
            directives[n] = Directive(tuple(holds.get(n, ())), rank, targets.get(n))
        fresh.update({n: 0 for n in targets})
        return ArrivalPlan(
            directives=directives,
            fresh=fresh,
            claims=board.claims,
            parked=parked,
            known=known,
            shelters=shelters,
            yields=yields,
            rerouted=rerouted,
            attempts=attempts,
            waits=waits,
            deadlocked=frozenset(m for c in cycles for m in c),
            events=events,
        )

    def commit(self, plan: ArrivalPlan, agents: Mapping) -> None:
        """Apply ``plan``: the holds, ranks and plans of the agents, and the layer's state.

        Args:
            plan: this step's :meth:`decide`.
            agents: name -> :class:`~controllers.coordination.agent.CoordinationAgent`.
        """
        for name, d in plan.directives.items():
            ag = agents[name]
            ag.holds = d.holds
            ag.stop_rank = d.rank
            ag.yields = plan.yields.get(name, 0)
            if d.target is not None:
                self.targets[name] = d.target
                ag.replace_plan(d.target.plan, ag.next_pose)
        self._pending = {n: t for n, t in self._pending.items() if n not in plan.directives}
        self.claims = plan.claims
        self.parked = plan.parked
        self.known = plan.known
        self.shelters = plan.shelters
        self.yields = plan.yields
        self.rerouted = plan.rerouted
        self.attempts = plan.attempts
        self.waits = plan.waits
        self.deadlocked = plan.deadlocked
        self.fresh = plan.fresh

    # -- the rules ----------------------------------------------------------------------

    def _turn_steps(self, index: int) -> int:
        """Steps a half turn in place takes robot ``index`` at its largest turn rate."""
        sc = self.planner.scenario
        w = max(abs(v) for v in sc.robots[index].omega_range)
        return math.ceil(math.pi / (w * sc.tau)) if w > 0 else 0

    def _others(self, me: str, robots: Mapping[str, RobotView]):
        """``(name, x, y, goal region, margin)`` of the other robots still to come."""
        for n, r in robots.items():
            if n == me:
                continue
            t = self.targets[n]
            home = t.back if t.kind is TargetKind.REFUGE and t.back is not None else t
            if home.parks:
                yield (n, float(r.pose[0]), float(r.pose[1]), home.region, r.margin)

    def _parking_cut(
        self, r: RobotView, robots: Mapping[str, RobotView], parked: Mapping[str, Body], claim
    ) -> tuple[Hold, list[str]] | None:
        """A hold before ``r``'s goal (or before the passage it parks in) and the robots its
        parking would cut, if it is about to park and would cut someone; else None."""
        t = self.targets[r.name]
        if not t.parks:
            return None
        pts = r.states[1:, :2]
        zone = t.region.polygon
        into = shapely.contains_xy(zone, pts[:, 0], pts[:, 1])
        entering = bool(into.any())
        passage = None
        if claim is not None and claim.traversal.exit < 0:
            p = self.passages[claim.passage]  # the passage its route ends in
            outside = not p.contains(float(r.pose[0]), float(r.pose[1]))
            if outside and shapely.contains_xy(p.apron, pts[:, 0], pts[:, 1]).any():
                passage = p
        if not entering and passage is None:
            return None
        if entering:
            x, y = pts[int(np.argmax(into))]
            spot = (x, x, y, y)
        else:
            spot = t.region.bounds
        whom = self.parking.cuts(spot, r.radius, parked.values(), self._others(r.name, robots))
        if not whom:
            return None
        if passage is not None:
            return Hold(passage.zone, passage.apron, tuple(whom), WaitReason.PARKING,
                        passage.index), whom  # fmt: skip
        shapely.prepare(zone)
        return Hold(zone, None, tuple(whom), WaitReason.PARKING), whom

    def _bodies(self, names, parked: Mapping[str, Body]) -> list[Body]:
        return [parked[n] for n in sorted(names) if n in parked]

    def _around_parked(
        self, r: RobotView, parked: Mapping[str, Body], known: dict, events: list
    ) -> Target | None:
        """A new plan around the parked robots, when ``r``'s detection meets one it did
        not know of (its plan stays if none is found)."""
        mine = known.get(r.name, frozenset())
        new = [b for b in r.conflicts if b in parked and b not in mine]
        if not new:
            return None
        known[r.name] = mine | frozenset(new)
        t = self.targets[r.name]
        plan = self.replanner.home(
            r.index, t.region, r.pose, self._bodies(known[r.name], parked), loose=True
        )
        detail = (("obstacles", sorted(known[r.name])),)
        if plan is None:
            events.append(
                ArrivalEvent(r.name, "parked", ",".join(new), (*detail, ("unresolved", True)))
            )
            return None
        events.append(
            ArrivalEvent(
                r.name, "parked", ",".join(new), (*detail, ("cells", list(plan.route.cells)))
            )
        )
        return t.with_plan(plan)

    def _recover(
        self, r: RobotView, parked: Mapping[str, Body], known: dict, events: list
    ) -> Target | None:
        """A new plan for a robot whose next pose lies outside every remaining winning
        domain (pushed off its plan), unless it follows a local plan.

        None, too, when the re-plan is the plan the robot already follows (the same
        route and the same local controllers; it stood off its domain and nothing
        changed): giving it again changes nothing but made the robot count as at work on
        a new target every step, so it was never in a deadlock and never given way to.
        That step logs ``recover`` with ``unresolved`` (no new plan), so the loop stays
        visible.
        """
        if r.local or r.plan.stage_of(r.pose, r.stage) is not None:
            return None
        t = self.targets[r.name]
        bodies = self._bodies(known.get(r.name, ()), parked)
        plan = self.replanner.home(r.index, t.region, r.pose, bodies, loose=True)
        if plan is None:
            return None
        if same_plan(plan, r.plan):
            events.append(ArrivalEvent(r.name, "recover", None, (("unresolved", True),)))
            return None
        events.append(ArrivalEvent(r.name, "recover", None, (("cells", list(plan.route.cells)),)))
        return t.with_plan(plan)


def same_plan(a, b) -> bool:
    """Whether two offline plans are one: the same route cells and the same local
    controllers, stage by stage (the stage builder keeps them, so equal ones are one
    object)."""
    if a is b:
        return True
    return (
        tuple(a.route.cells) == tuple(b.route.cells)
        and len(a.stages) == len(b.stages)
        and all(x.controller is y.controller for x, y in zip(a.stages, b.stages, strict=True))
    )


def _same_hold(a: Hold | None, b: Hold) -> bool:
    """Whether the hold that stopped a robot this step (``a``, from the last step's
    directives) is the board's hold ``b`` of this step: the same reason and passage."""
    return a is not None and a.reason is b.reason and a.passage == b.passage


def goal_target(plan, region: Region, final: bool = True) -> Target:
    """A robot's target at reset: its goal region and its offline plan."""
    return Target(TargetKind.GOAL, region, plan, region, final)


def slot_target(goal: Target, slot: Region, plan) -> Target:
    """A slot of ``goal``'s region as the robot's target (it still parks in its goal)."""
    return replace(goal, kind=TargetKind.SLOT, region=slot, plan=plan)


__all__ = ["ArrivalLayer", "goal_target", "on_way_to_refuge", "same_plan", "slot_target"]
