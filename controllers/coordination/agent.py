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
``(stop_rank, index)`` (:attr:`CoordinationAgent.priority`) goes first;
``stop_rank`` is 0 unless the narrow-passage claims set it between steps, so by
default the lower robot index has priority. Both robots of a conflict hold both
keys (they are in the messages), so they agree who yields without another exchange.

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

The modes are :class:`~controllers.coordination.modes.Mode`; detection and the
constraints live in :mod:`detection`, the decision's data in :mod:`decision`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from controllers.abstraction.planner import RobotPlan
from controllers.coordination.constraints import Constraints
from controllers.coordination.decision import Decision, Event, Move, RobotState
from controllers.coordination.det_mode import make_way, predict_from, resolve, rest_of
from controllers.coordination.detection import (
    AgentCache,
    PredictionBoxes,
    detect,
    meets_constraints,
    step_constraints,
)
from controllers.coordination.messages import Message, Neighbour
from controllers.coordination.modes import Mode
from controllers.coordination.prediction import Prediction, predict, shift
from controllers.coordination.reservations import (
    HOLD_STEPS,
    passage_holder,
    push_targets,
    pushers,
)
from controllers.coordination.search import LocalSearch
from zonoenv.dynamics import arc_sagitta


@dataclass(eq=False)
class CoordinationAgent:
    """The REG/DET controller of one robot.

    Each step: :meth:`intend` (predict), :meth:`message` (broadcast the
    intention), :meth:`decide` (Alg. 4; changes nothing), :meth:`commit` (apply
    the decision), :meth:`message` again (broadcast the decision).

    Args:
        name: agent name.
        index: robot index (with ``stop_rank``, the priority).
        plan: its offline controller.
        search: its local search (problem (11)).
        horizon: N.
        tau: step [s].
        half: eps in grid units.
        radius: disk radius [m].
        start_step: first step at which the robot may move.
        route_overlap: ``(M, M)`` bool, which covering cells overlap.
        v_max, w_max: bounds on ``|v|`` [m/s] and ``|omega|`` [rad/s].
        make_way: whether to ask and to answer requests to make way (reservations).
        ask_ahead: also ask lower robots in conflict while moving (no gain measured).
        zones: the map's narrow passages (reservations).
        stop_rank: the first part of the priority key (0 unless set between steps).

    Attributes:
        mode: the mode of the last decision.
        stage: the plan stage the robot is in.
        local: ``(K, 2)`` the rest of a local plan, or None.
        searched: whether the last decision ran the local search.
        conflicts: the last decision's detections (Alg. 3).
        held: steps held in a row before a narrow passage.
        push: lower robots asked to make way by the last decision.
        stationary_steps: steps in a row without moving in position.
        best_cost, no_progress, blocked_by: the best cost to go so far, the steps
            since it improved, and the neighbours in conflict meanwhile (deadlocks).
        parked: robots that no longer act, planned around: name -> (x, y, half) [m].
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
    make_way: bool = True
    ask_ahead: bool = False
    zones: list = field(default_factory=list)
    stop_rank: int = 0
    mode: Mode = Mode.REG
    stage: int = 0
    local: NDArray[np.float64] | None = None
    searched: bool = False
    conflicts: list[str] = field(default_factory=list)
    held: int = 0
    push: frozenset[str] = frozenset()
    stationary_steps: int = 0
    best_cost: int | None = None
    no_progress: int = 0
    blocked_by: set[str] = field(default_factory=set)
    parked: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    cache: AgentCache = field(default_factory=AgentCache, repr=False)
    _pose: NDArray[np.float64] | None = field(default=None, repr=False)
    _pred: Prediction | None = field(default=None, repr=False)
    _wanted: NDArray[np.float64] | None = field(default=None, repr=False)
    _sagitta: float | None = field(default=None, repr=False)

    @property
    def sagitta(self) -> float:
        """Bound on this robot's arc-to-chord distance in one step [m]."""
        if self._sagitta is None:
            self._sagitta = float(arc_sagitta(self.v_max, self.w_max, self.tau))
        return self._sagitta

    @property
    def priority(self) -> tuple[int, int]:
        """Priority key: smaller decides first (see the module docstring)."""
        return (self.stop_rank, self.index)

    @property
    def pose(self) -> NDArray[np.float64] | None:
        """``(3,)`` the exact pose of this step (from :meth:`intend`); None before the first."""
        return self._pose

    @property
    def prediction(self) -> Prediction | None:
        """This step's N-step prediction: the intention after :meth:`intend`, the
        decision after :meth:`commit`; None before the first step or after a re-plan."""
        return self._pred

    @property
    def next_pose(self) -> NDArray[np.float64] | None:
        """``(3,)`` the pose after this step's decided action (the prediction's second
        state; the current pose when there is no prediction)."""
        return self._pred.states[1] if self._pred is not None else self._pose

    def route_cells(self) -> frozenset[int]:
        """Covering cells of the remaining route."""
        return self.cache.route_cells(self.plan, self.stage)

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

    def intend(self, state: RobotState) -> Prediction:
        """Predict the next N steps from the current intention: the rest of a local
        plan, then the offline controller (or standing, before the start time)."""
        pose = np.asarray(state.pose, dtype=np.float64)
        wait = max(0, self.start_step - state.step)
        if state.active is not None:
            wait = 0 if state.active else max(1, wait)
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
        return pred

    def boxes(self, pred: Prediction) -> PredictionBoxes:
        """The eps-boxes of one of this robot's predictions (computed once)."""
        return self.cache.boxes_of_prediction(pred, self.half)

    def message(self, final: bool) -> Message:
        """This robot's broadcast of its current prediction (its intention before
        :meth:`commit`, its decision after it)."""
        pred = self._pred
        swept, box0, stationary = self.boxes(pred)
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

    def detect(self, pred: Prediction, neighbours: list[Neighbour]) -> list[str]:
        """Alg. 3: neighbours on joint cells whose predictions meet ``pred`` (condition (9))."""
        shared = self.cache.shared_cells(self.plan, self.stage, self.route_overlap)
        return detect(self.boxes(pred).swept, shared, neighbours, self.plan.grid, self.half)

    def constraints(self, pred: Prediction, neighbours: list[Neighbour]) -> Constraints:
        """What this step's motion from ``pred``'s first state must avoid."""
        return step_constraints(
            self.boxes(pred).box0,
            neighbours,
            self.horizon,
            self.plan.grid,
            self.half,
            self.radius + self.sagitta,
        )

    def decide(
        self, state: RobotState, prediction: Prediction, neighbours: list[Neighbour]
    ) -> Decision:
        """Alg. 4 for this step, from the intention ``prediction`` (see the module
        docstring); the agent is not changed (:meth:`commit` applies the decision).

        Detection (Alg. 3) and this step's constraints first; then the first branch
        that applies: IDLE before the start time; a plan out of the way of robots
        that ask for it; WAIT before a narrow passage in use; the intention itself
        (REG, or the rest of a DET plan) if it meets the constraints; else DET's
        local search (:func:`~controllers.coordination.det_mode.resolve`). Last, a
        robot that ends standing asks the lower robots in its way to make way.
        """
        conflicts = self.detect(prediction, neighbours) if neighbours else []
        cons = self.constraints(prediction, neighbours) if neighbours else None
        idle = (not state.active) if state.active is not None else state.step < self.start_step
        events: list[Event] = []
        searched = False
        held = self.held
        move = None
        if idle:
            move = Move(Mode.IDLE, np.zeros(2), prediction, self.local)
        elif asks := (pushers(self.name, neighbours) if neighbours and self.make_way else []):
            searched = True
            move = make_way(self, prediction, cons, asks, events)
        if move is None:
            holder = self._passage_holder(prediction, neighbours)
            held = held + 1 if holder is not None else 0
            if holder is not None:
                # a narrow passage ahead is in use the other way: stand (see reservations)
                if held == 1:
                    events.append(Event("hold", holder))
                move = Move(Mode.WAIT, np.zeros(2), predict_from(self, prediction), None)
            elif (cons is None or meets_constraints(prediction, cons, self.half)) and (
                prediction.on_plan or self.mode is Mode.STOP
            ):
                if self.mode is Mode.STOP and not conflicts:
                    events.append(Event("resume"))
                mode = Mode.DET if self.local is not None else Mode.REG
                move = Move(mode, prediction.inputs[0], prediction, rest_of(self.local))
            else:
                searched = True
                move = resolve(self, prediction, cons, conflicts, neighbours, events)
        push, wanted = self._requests(prediction, move, conflicts, neighbours)
        return Decision(
            action=np.asarray(move.action, dtype=np.float64),
            mode=move.mode,
            prediction=move.prediction,
            local=move.local,
            searched=searched,
            conflicts=conflicts,
            held=held,
            push=push,
            wanted=wanted,
            events=tuple(events),
        )

    def _passage_holder(self, pred: Prediction, neighbours: list[Neighbour]) -> str | None:
        """The robot to wait for before a narrow passage ahead, or None (at most
        ``HOLD_STEPS`` in a row; a passage view with claims holds a robot that hears
        nobody too)."""
        claims = hasattr(self.zones, "holder")  # the whole passage's claims
        uncapped = claims and self.zones.uncapped()  # before a corridor: no cap
        if self.zones and (neighbours or claims) and (uncapped or self.held < HOLD_STEPS):
            return passage_holder(pred.states, self.zones, neighbours)
        return None

    def _requests(
        self, intent: Prediction, move: Move, conflicts: list[str], neighbours: list[Neighbour]
    ) -> tuple[frozenset[str], NDArray[np.float64] | None]:
        """Whom to ask to make way and the swept boxes ``(N, 4)`` of the path wanted:
        standing, the lower robots in the intended path; with ``ask_ahead``, moving, the
        lower robots in conflict with the decided path (:mod:`reservations`)."""
        if not self.make_way:
            return frozenset(), None
        if move.mode in (Mode.STOP, Mode.WAIT):
            wanted = self.boxes(intent).swept
            push = push_targets(wanted, neighbours)
        elif self.ask_ahead and conflicts and move.mode in (Mode.REG, Mode.DET):
            wanted = self.boxes(move.prediction).swept
            push = push_targets(wanted, [nb for nb in neighbours if nb.name in conflicts])
        else:
            return frozenset(), None
        return push, (wanted if push else None)

    def commit(self, decision: Decision) -> None:
        """Apply a decision of :meth:`decide`: mode, plan, broadcast, progress count."""
        self.mode = decision.mode
        self.local = decision.local
        self._pred = decision.prediction
        self.held = decision.held
        self.conflicts = decision.conflicts
        self.push, self._wanted = decision.push, decision.wanted
        self.searched = decision.searched
        if decision.mode is not Mode.IDLE:
            self._track_progress(decision.prediction.states[0], decision.conflicts)

    def _track_progress(self, pose: NDArray[np.float64], conflicts: list[str]) -> None:
        """Count steps without progress (the cost to go not improving) while blocked."""
        cost = self.plan.cost_to_go(pose, self.stage)
        if cost is not None and (self.best_cost is None or cost < self.best_cost):
            self.best_cost = cost
            self.no_progress = 0
            self.blocked_by = set()
        else:
            self.no_progress += 1
            if conflicts:
                self.blocked_by = set(conflicts)


def _close(a: NDArray[np.float64], b: NDArray[np.float64], tol: float = 1e-9) -> bool:
    """Whether two poses agree to ``tol`` (scalar arithmetic: 3 numbers)."""
    return abs(a[0] - b[0]) <= tol and abs(a[1] - b[1]) <= tol and abs(a[2] - b[2]) <= tol


__all__ = ["CoordinationAgent", "Neighbour"]
