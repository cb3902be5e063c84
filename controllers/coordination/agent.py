"""One robot's online controller: REG / DET modes (Alg. 4), detection (Alg. 3), problem (11).

Each step a robot

1. predicts its next N steps exactly (``prediction``) and broadcasts the
   abstract positions to the robots within R;
2. decides, after the robots of higher priority within R have announced their
   decisions for this step (messages are delivered in priority order within a
   control period; every robot still uses only its neighbours' messages):

   * Detection (Alg. 3, condition (9)): for neighbours whose routes share a
     cell with its own (joint vertices; zonotopes that overlap count as shared,
     because after the eps expansion of (6) neighbouring cells overlap and
     robots on different but overlapping cells can meet), a conflict exists if
     for some h the swept eps-boxes of steps ``h -> h + 1`` meet.
   * Constraints its motion must respect this step (that is what keeps every
     robot collision-free, detected or not): the final plans of higher-priority
     neighbours (all steps), the current cell of lower-priority neighbours
     (step 0 only: whatever else they do, they can always stop, and they plan
     around us), and the cells of robots that no longer act (all steps).
   * REG if its prediction meets the constraints; otherwise DET: the local
     search of problem (11); if it finds a plan, the robot follows it and its
     mode returns to REG when the plan is used up; if it finds none, the robot
     stops (v = 0, omega = 0 keeps it exactly in place) and is a static
     obstacle for the others, and it retries the next step.

**Priority (who yields).** The robot with the smaller key
``(stop_rank, index)`` goes first; ``stop_rank`` is 0 for every robot unless a
deadlock re-route raised it, so by default the lower robot index has priority.
Both robots of a conflict hold both keys (they are in the messages), so they
agree who yields without another exchange.

**Why stopping is always safe.** By induction over steps: every robot's step
avoids the current cells of the lower-priority robots and the whole plans of
the higher-priority ones, so a robot that stops is avoided by everyone.

**Close range.** When two robots first sense each other their eps-boxes may
already overlap (possible when R < 2 sqrt(2) eps + 2 v_max tau); the cell test
would then forbid every motion of both, stopping them for good. For such a
pair only, the constraint is the exact one: the two step chords as capsules
(radius + sagitta) must not meet.

**Too close (mode SEPARATE).** Robots closer than even that allows standing
still (packed starts) find no plan at all; instead of stopping for good such a
robot takes one exact step apart (:mod:`separate`), then decides again.

**Make way.** A robot that ends its decision standing asks the lower-priority
robots in its wanted path to leave it; an asked robot first searches for a plan
that ends out of that path (:mod:`reservations`, priority inheritance).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from controllers.abstraction.planner import RobotPlan
from controllers.coordination.cells import point_boxes
from controllers.coordination.geometry import boxes_meet_one, quantise, span_box_one
from controllers.coordination.messages import EventLog, Message
from controllers.coordination.modes import Mode
from controllers.coordination.prediction import Prediction, predict, shift
from controllers.coordination.reservations import (
    HOLD_STEPS,
    make_way_constraints,
    passage_holder,
    push_targets,
    pushers,
)
from controllers.coordination.search import Capsules, Constraints, LocalSearch
from controllers.coordination.separate import Separation, separation_step
from zonoenv.dynamics import arc_sagitta


@dataclass
class Neighbour:
    """What a robot knows of one neighbour this step."""

    name: str
    message: Message | None  # None: a robot that no longer acts (only its pose is sensed)
    pose: NDArray[np.float64]
    radius: float
    higher: bool  # decides before us (its message is final)


@dataclass(eq=False)
class CoordinationAgent:
    """The REG/DET controller of one robot.

    Args:
        name: agent name.
        index: robot index.
        plan: its offline controller.
        search: its local search (problem (11)).
        horizon: N.
        tau: step [s].
        half: eps in grid units.
        radius: disk radius [m].
        start_step: first step at which the robot may move.
        route_overlap: ``(M, M)`` bool, which covering cells overlap.
    """

    name: str
    index: int
    plan: RobotPlan
    search: LocalSearch
    horizon: int
    tau: float
    half: tuple[float, float]
    radius: float
    start_step: int
    route_overlap: NDArray[np.bool_]
    v_max: float = 1.0
    w_max: float = 1.5
    stop_rank: int = 0
    mode: Mode = Mode.REG
    searched: bool = False  # whether the last decision ran the local search
    stage: int = 0
    local: NDArray[np.float64] | None = None  # rest of a DET plan
    stationary_steps: int = 0
    blocked_by: set[str] = field(default_factory=set)
    best_cost: int | None = None
    no_progress: int = 0
    conflicts: list[str] = field(default_factory=list)  # this step's detections (Alg. 3)
    # robots that no longer act and that this one plans around: name -> (x, y, half) [m]
    parked: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    push: frozenset[str] = frozenset()  # lower robots asked to make way (reservations)
    make_way: bool = True  # whether to ask and to answer such requests
    ask_ahead: bool = False  # also ask lower robots in conflict while moving (no gain measured)
    zones: list = field(default_factory=list)  # narrow passages of the map (reservations)
    held: int = 0  # steps held in a row before a narrow passage
    _wanted: NDArray[np.float64] | None = None
    _pred: Prediction | None = None
    _pose: NDArray[np.float64] | None = None
    _sagitta: float | None = None
    _active: bool | None = None
    _route_key: tuple | None = None
    _route_cells: frozenset[int] = frozenset()
    _boxes_of: Prediction | None = None
    _shared_key: tuple | None = None
    _shared: frozenset[int] = frozenset()
    _boxes_val: tuple = ()

    @property
    def sagitta(self) -> float:
        """Bound on this robot's arc-to-chord distance in one step [m]."""
        if self._sagitta is None:
            self._sagitta = float(arc_sagitta(self.v_max, self.w_max, self.tau))
        return self._sagitta

    @property
    def priority(self) -> tuple:
        """Priority key: smaller decides first (see the module docstring)."""
        return (self.stop_rank, self.index)

    @property
    def pose(self) -> NDArray[np.float64] | None:
        """``(3,)`` the exact pose of this step (from :meth:`intend`); None before the first."""
        return self._pose

    @property
    def prediction(self) -> Prediction | None:
        """This step's N-step prediction: the intention after :meth:`intend`, the
        decision after :meth:`decide`; None before the first step or after a re-plan."""
        return self._pred

    @property
    def next_pose(self) -> NDArray[np.float64] | None:
        """``(3,)`` the pose after this step's decided action (the prediction's second
        state; the current pose when there is no prediction)."""
        return self._pred.states[1] if self._pred is not None else self._pose

    def route_cells(self) -> frozenset[int]:
        """Covering cells of the remaining route."""
        key = (id(self.plan), self.stage)
        if self._route_key != key:
            self._route_key = key
            self._route_cells = frozenset(st.cell for st in self.plan.stages[self.stage :])
        return self._route_cells

    def replace_plan(self, plan: RobotPlan, pose: NDArray[np.float64] | None = None) -> None:
        """Switch to a new offline controller (after a re-route), from ``pose`` on."""
        self.plan = plan
        self.search.use_plan(plan)
        pose = self._pose if pose is None else pose
        found = plan.stage_of(pose, 0, lookahead=len(plan.stages)) if pose is not None else None
        self.stage = found or 0
        self.local = None
        self._pred = None
        self.best_cost = None
        self.no_progress = 0
        self.blocked_by = set()

    # -- step 1: intention ------------------------------------------------------------

    def intend(self, pose: NDArray[np.float64], step: int, active: bool | None = None) -> None:
        """Predict the next N steps from the current intention (see :meth:`message`).

        Args:
            pose: ``(3,)`` exact pose.
            step: the env step.
            active: whether the env applies this step's action (``infos["active"]``);
                None: from the robot's start time.
        """
        pose = np.asarray(pose, dtype=np.float64)
        wait = max(0, self.start_step - step)
        if active is not None:
            wait = 0 if active else max(1, wait)
            self._active = bool(active)
        last = self._pose
        moved = last is None or last[0] != pose[0] or last[1] != pose[1]
        if (
            wait == 0
            and self.mode is Mode.REG
            and self.local is None
            and self._pred is not None
            and _close(self._pred.states[1], pose)
        ):
            # REG went as predicted (the env integrates the same exact flow; the two
            # agree to ~1e-15 m): reuse the prediction and add one step
            pred = shift(self._pred, self.plan, self.tau)
            pred.states[0] = pose
            self.stage = int(pred.stages[0])
        else:
            s = self.plan.stage_of(pose, self.stage)
            self.stage = self.stage if s is None else s
            pred = predict(
                self.plan,
                pose,
                self.stage,
                self.horizon,
                self.tau,
                prefix=self.local,
                wait=wait,
                hold_after_prefix=True,
            )
        self.stationary_steps = 0 if moved else self.stationary_steps + 1
        self._pose = pose
        self._pred = pred

    def _boxes(self) -> tuple[NDArray[np.float64], NDArray[np.float64], bool]:
        """Swept eps-boxes ``(N, 4)`` and current box ``(4,)`` of the prediction, and
        whether it stays in one cell; computed once per prediction (scalar arithmetic,
        the same values as :func:`swept_boxes` and :func:`point_boxes`)."""
        pred = self._pred
        if self._boxes_of is not pred:
            hx, hy = self.half
            c = pred.cells.tolist()
            swept = np.array(
                [
                    (
                        min(a[0], b[0]) - hx,
                        max(a[0], b[0]) + hx,
                        min(a[1], b[1]) - hy,
                        max(a[1], b[1]) + hy,
                    )
                    for a, b in itertools.pairwise(c)
                ],
                dtype=np.float64,
            ).reshape(-1, 4)
            box0 = np.array([c[0][0] - hx, c[0][0] + hx, c[0][1] - hy, c[0][1] + hy])
            self._boxes_val = (swept, box0, all(q == c[0] for q in c))
            self._boxes_of = pred
        return self._boxes_val

    def message(self, final: bool) -> Message:
        """This robot's broadcast of its current prediction (its intention before
        :meth:`decide`, its decision after it)."""
        pred = self._pred
        swept, box0, stationary = self._boxes()
        return Message(
            sender=self.name,
            priority=self.priority,
            cells=pred.cells,
            states=pred.states,
            route_cells=self.route_cells(),
            final=final,
            radius=self.radius,
            sagitta=self.sagitta,
            stationary=stationary,
            standing=self.mode.standing or self.stationary_steps >= 1,
            swept=swept,
            box0=box0,
            wanted=self._wanted if final else None,
            push=self.push if final else frozenset(),
        )

    # -- step 2: decision -------------------------------------------------------------

    def constraints(self, neighbours: list[Neighbour]) -> Constraints:
        """What this step's motion must avoid, from the neighbours' messages."""
        n = self.horizon
        boxes: list[list[NDArray[np.float64]]] = [[] for _ in range(n)]
        segs: list[NDArray[np.float64]] = []
        radii: list[float] = []
        mine0 = self._box0()
        for nb in neighbours:
            msg = nb.message
            if msg is None or not nb.higher:
                # A robot that no longer acts, or a lower-priority one: its current
                # cell, over the whole horizon if it stands still (a static obstacle),
                # else at step 0 only (it will move on, or yield to us).
                box = msg.box0 if msg is not None else point_boxes(self._cell(nb.pose), self.half)
                p0 = msg.states[0, :2] if msg is not None else nb.pose[:2]
                static = msg is None or msg.standing
                if _meet(mine0, box):
                    seg = np.zeros((n, 2, 2))
                    seg[:] = p0
                    if not static:
                        seg[1:] = np.nan  # constrains step 0 only
                    segs.append(seg)
                    radii.append(nb.radius + 1e-6)
                else:
                    for h in range(n) if static else range(1):
                        boxes[h].append(box)
            elif _meet(mine0, msg.box0):
                seg = np.stack([msg.states[:-1, :2], msg.states[1:, :2]], axis=1)
                segs.append(seg)
                radii.append(msg.radius + msg.sagitta + 1e-6)
            else:
                for h in range(n):
                    boxes[h].append(msg.swept[h])
        out = [np.asarray(b).reshape(-1, 4) for b in boxes]
        caps = None
        if segs:
            caps = Capsules(segments=np.stack(segs, axis=1), radius=np.asarray(radii))
        return Constraints(boxes=out, capsules=caps, own_radius=self.radius + self.sagitta)

    def _box0(self) -> NDArray[np.float64]:
        return self._boxes()[1]

    def _cell(self, pose: NDArray[np.float64]) -> NDArray[np.int64]:
        g = self.plan.grid
        return quantise(pose[:2], g.first[:2], g.step[:2])

    def _ok(self, pred: Prediction, cons: Constraints) -> bool:
        """Whether this one predicted path meets every constraint (scalar arithmetic)."""
        hx, hy = self.half
        c = pred.cells.tolist()
        for h in range(self.horizon):
            (i0, j0), (i1, j1) = c[h], c[h + 1]
            mine = span_box_one(i0, j0, i1, j1, hx, hy)
            for box in cons.boxes[h].tolist():
                if boxes_meet_one(mine, box):
                    return False
        if cons.capsules is not None:
            for h in range(self.horizon):
                hit = cons.violated(
                    h,
                    pred.states[h][None],
                    pred.states[h + 1][None],
                    pred.cells[h][None],
                    pred.cells[h + 1][None],
                    self.half,
                )
                if hit[0]:
                    return False
        return True

    def detect(self, neighbours: list[Neighbour]) -> list[str]:
        """Alg. 3: neighbours on joint cells whose predictions meet ours (condition (9))."""
        mine = self._boxes()[0].tolist()
        shared = self._shared_cells()
        out = []
        for nb in neighbours:
            msg = nb.message
            if msg is None:
                box = point_boxes(self._cell(nb.pose), self.half).tolist()
                theirs = [box] * self.horizon
            else:
                if msg.route_cells and shared.isdisjoint(msg.route_cells):
                    continue  # no joint vertex
                theirs = msg.swept.tolist()
            for a, b in zip(mine, theirs, strict=True):  # condition (9), step by step
                if boxes_meet_one(a, b):
                    out.append(nb.name)
                    break
        return out

    def _shared_cells(self) -> frozenset[int]:
        """Covering cells that overlap one of our next three route cells (joint vertices)."""
        key = (id(self.plan), self.stage)
        if self._shared_key != key:
            near = [st.cell for st in self.plan.stages[self.stage : self.stage + 3]]
            mask = self.route_overlap[near].any(axis=0)
            self._shared_key = key
            self._shared = frozenset(np.flatnonzero(mask).tolist())
        return self._shared

    def decide(
        self, neighbours: list[Neighbour], step: int, now: float, log: EventLog
    ) -> NDArray[np.float64]:
        """Alg. 4 for this step: the action (the final broadcast is :meth:`message`)."""
        pred = self._pred
        conflicts = self.detect(neighbours) if neighbours else []
        cons = self.constraints(neighbours) if neighbours else None
        searched = False
        idle = (not self._active) if self._active is not None else step < self.start_step
        asks = pushers(self.name, neighbours) if neighbours and self.make_way else []
        intent = self._boxes()[0]
        way = None
        if asks and not idle:
            searched = True
            way = self._make_way(pred, cons, asks, now, log)
        if idle:
            self.mode = Mode.IDLE
            action = np.zeros(2)
        elif way is not None:
            action = way
        elif (holder := self._passage_hold(pred, neighbours)) is not None:
            # a narrow passage ahead is in use the other way: stand (see reservations)
            if self.held == 1:
                log.event(now, self.name, "hold", holder)
            self.mode = Mode.WAIT
            self.local = None
            pred = predict(
                self.plan, pred.states[0], self.stage, self.horizon, self.tau, stopped=True
            )
            self._pred = pred
            action = np.zeros(2)
        elif (cons is None or self._ok(pred, cons)) and (pred.on_plan or self.mode is Mode.STOP):
            if self.mode is Mode.STOP and not conflicts:
                log.event(now, self.name, "resume")
            self.mode = Mode.DET if self.local is not None else Mode.REG
            action = pred.inputs[0]
            self._advance_local()
        else:
            searched = True
            if not pred.on_plan and not self.mode.searching:
                log.event(now, self.name, "off_plan")
            elif not self.mode.searching:
                for j in conflicts or [nb.name for nb in neighbours]:
                    log.event(now, self.name, "detect", j)
            # Right of way: blocked only by robots that yield to us and stand still,
            # waiting would never end, so prefer plans that move (around them).
            blockers = [nb for nb in neighbours if nb.name in conflicts] or neighbours
            right_of_way = all(
                nb.message is None or (nb.message.standing and not nb.higher) for nb in blockers
            )
            if cons is None:  # off plan with nobody near: only the map constrains the search
                cons = Constraints(boxes=[np.zeros((0, 4))] * self.horizon)
            found = self.search.solve(pred.states[0], self.stage, cons, prefer_motion=right_of_way)
            if found is not None:
                moving = bool(np.any(found.inputs[:, 0] > 0))
                self.local = found.inputs
                pred = predict(
                    self.plan, pred.states[0], self.stage, self.horizon, self.tau, prefix=self.local
                )
                self._pred = pred
                action = pred.inputs[0]
                self._advance_local()
                new_mode = Mode.DET if moving else Mode.WAIT
                if new_mode != self.mode:
                    kind = "resolve" if moving else "stop"
                    log.event(
                        now,
                        self.name,
                        kind,
                        ",".join(conflicts) or None,
                        cost=found.cost,
                        expanded=found.expanded,
                    )
                self.mode = new_mode
            else:
                sep = self._separate(pred, cons)
                if sep is not None:
                    # closer than the cells resolve: one exact step apart (see separate)
                    if self.mode is not Mode.SEPARATE:
                        log.event(
                            now,
                            self.name,
                            "separate",
                            ",".join(conflicts) or None,
                            distance=round(sep.before, 4),
                        )
                    self.mode = Mode.SEPARATE
                    self.local = None
                    pred = predict(
                        self.plan,
                        pred.states[0],
                        self.stage,
                        self.horizon,
                        self.tau,
                        prefix=sep.input[None],
                        hold_after_prefix=True,
                    )
                    self._pred = pred
                    action = sep.input
                else:
                    if self.mode is not Mode.STOP:
                        log.event(now, self.name, "stop", ",".join(conflicts) or None)
                    self.mode = Mode.STOP
                    self.local = None
                    pred = predict(
                        self.plan, pred.states[0], self.stage, self.horizon, self.tau, stopped=True
                    )
                    self._pred = pred
                    action = np.zeros(2)
        self._track_progress(conflicts, step)
        self.conflicts = conflicts
        standing = self.mode in (Mode.STOP, Mode.WAIT)
        self.push, self._wanted = frozenset(), None
        if self.make_way and standing:
            self.push = push_targets(intent, neighbours)
            self._wanted = intent if self.push else None
        elif self.make_way and self.ask_ahead and conflicts and self.mode in (Mode.REG, Mode.DET):
            mine = self._boxes()[0]  # the decided path: ask lower robots in conflict
            lower = [nb for nb in neighbours if nb.name in conflicts]
            self.push = push_targets(mine, lower)
            self._wanted = mine if self.push else None
        self.searched = searched
        return np.asarray(action, dtype=np.float64)

    def _passage_hold(self, pred: Prediction, neighbours: list[Neighbour]) -> str | None:
        """The neighbour to wait for before a narrow passage, or None (counts ``held``)."""
        holder = None
        if self.zones and neighbours and self.held < HOLD_STEPS:
            holder = passage_holder(pred.states, self.zones, neighbours)
        self.held = self.held + 1 if holder is not None else 0
        return holder

    def _make_way(
        self, pred: Prediction, cons: Constraints | None, asks: list, now: float, log: EventLog
    ) -> NDArray[np.float64] | None:
        """Answer requests to make way (:mod:`reservations`): the first input of a
        moving plan that ends out of the askers' wanted paths, or None (decide as usual;
        also when the intention already leaves their way)."""
        way = make_way_constraints(cons, asks, self.horizon)
        if pred.on_plan and self.local is None and self._ok(pred, way):
            return None  # the offline controller already drives out of the way
        found = self.search.solve(pred.states[0], self.stage, way, prefer_motion=True)
        if found is None or not np.any(found.inputs[:, 0] > 0):
            return None
        self.local = found.inputs
        self._pred = predict(
            self.plan, pred.states[0], self.stage, self.horizon, self.tau, prefix=self.local
        )
        log.event(
            now,
            self.name,
            "make_way",
            ",".join(m.sender for m in asks),
            cost=found.cost,
            expanded=found.expanded,
        )
        self.mode = Mode.DET
        action = self._pred.inputs[0]
        self._advance_local()
        return action

    def _separate(self, pred: Prediction, cons: Constraints) -> Separation | None:
        """A step apart from neighbours closer than the close-range constraint allows
        even standing still (see :mod:`separate`), or None."""
        if cons.capsules is None:
            return None
        g = self.plan.grid
        return separation_step(
            pred.states[0],
            self.radius,
            self.search.inputs,
            self.tau,
            cons,
            self.search.safe,
            g.first[:2],
            g.step[:2],
            self.half,
            cost_to_go=lambda x: self.plan.cost_to_go(x, self.stage),
        )

    def _track_progress(self, conflicts: list[str], step: int) -> None:
        """Count steps without progress (the cost to go not improving) while blocked."""
        if self.mode is Mode.IDLE:
            return
        cost = self.plan.cost_to_go(self._pose, self.stage)
        if cost is not None and (self.best_cost is None or cost < self.best_cost):
            self.best_cost = cost
            self.no_progress = 0
            self.blocked_by = set()
        else:
            self.no_progress += 1
            if conflicts:
                self.blocked_by = set(conflicts)

    def _advance_local(self) -> None:
        if self.local is not None:
            self.local = self.local[1:] if len(self.local) > 1 else None


def _meet(a: NDArray[np.float64], b: NDArray[np.float64]) -> bool:
    """Whether two closed boxes ``(4,)`` meet (scalar arithmetic)."""
    return bool(boxes_meet_one(a, b))


def _close(a: NDArray[np.float64], b: NDArray[np.float64], tol: float = 1e-9) -> bool:
    """Whether two poses agree to ``tol`` (scalar arithmetic: 3 numbers)."""
    return abs(a[0] - b[0]) <= tol and abs(a[1] - b[1]) <= tol and abs(a[2] - b[2]) <= tol


def route_overlaps(polygons) -> NDArray[np.bool_]:
    """``(M, M)`` which covering cells overlap (their polygons intersect)."""
    import shapely

    tree = shapely.STRtree(polygons)
    a, b = tree.query(polygons, predicate="intersects")
    m = len(polygons)
    out = np.zeros((m, m), dtype=bool)
    out[a, b] = True
    return out


def cells_half(eps: float, eta: NDArray[np.float64]) -> tuple[float, float]:
    """eps in grid units (x, y)."""
    return (float(eps / eta[0]), float(eps / eta[1]))


__all__ = ["CoordinationAgent", "Neighbour", "cells_half", "route_overlaps"]
