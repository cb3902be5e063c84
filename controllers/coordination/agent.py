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
``(stop_rank, -yields, index)`` (:attr:`CoordinationAgent.priority`) goes first;
``stop_rank`` and ``yields`` are 0 unless the arrival layer (:mod:`controllers.arrival`)
sets them between steps, so by default the lower robot index has priority. Both robots
of a conflict hold both keys (they are in the messages), so they agree who yields
without another exchange.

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
that ends out of that path (:mod:`inheritance`, priority inheritance). An asked robot
whose plan waits first, standing, counts its askers among its blockers (it waits for
them): where they stand for it in turn, the same plan comes every step and nobody
moves (``doorways:n_robots=10``, bench seed 3119, episode 5: robot_7 in a door, 351
times the plan of cost 18 that waits first), and only the wait-for graph's cycle
(:mod:`controllers.arrival.waitfor`) escalates it.

**Holds.** The arrival layer may tell a robot zones not to enter (``holds``: a passage
in use the other way, a goal it may not park in yet); a robot whose intention enters one
stands instead (WAIT). A hold only adds a stop, which everyone already avoids.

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
    blocking,
    detect,
    meets_constraints,
    step_constraints,
)
from controllers.coordination.inheritance import push_targets, pushers
from controllers.coordination.messages import Message, Neighbour
from controllers.coordination.modes import Mode
from controllers.coordination.prediction import Prediction, predict, shift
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
        make_way: whether to ask and to answer requests to make way (:mod:`inheritance`).
        ask_ahead: also ask lower robots in conflict while moving (no gain measured).
        stop_rank: the first part of the priority key (0 unless set between steps).
        yields: how often it gave way in a deadlock (the second part, negated).
        holds: zones it must not enter (set by the arrival layer between steps).

    Attributes:
        mode: the mode of the last decision.
        stage: the plan stage the robot is in.
        local: ``(K, 2)`` the rest of a local plan, or None.
        searched: whether the last decision ran the local search.
        conflicts: the last decision's detections (Alg. 3).
        hold: the hold the last decision stood for, or None.
        blockers: when the last decision keeps it in place (not for a hold), the
            neighbours in the way of the path it wanted, and, on a make-way plan, the
            robots that asked for it.
        push: lower robots asked to make way by the last decision.
        stationary_steps: steps in a row without moving in position.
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
    stop_rank: int = 0
    yields: int = 0
    holds: tuple = ()
    mode: Mode = Mode.REG
    stage: int = 0
    local: NDArray[np.float64] | None = None
    searched: bool = False
    conflicts: list[str] = field(default_factory=list)
    hold: object | None = None
    blockers: tuple[str, ...] = ()
    push: frozenset[str] = frozenset()
    stationary_steps: int = 0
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
    def priority(self) -> tuple[int, int, int]:
        """Priority key: smaller decides first (see the module docstring)."""
        return (self.stop_rank, -self.yields, self.index)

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
        that ask for it; WAIT before a zone it is held from (``holds``); the intention itself
        (REG, or the rest of a DET plan) if it meets the constraints; else DET's
        local search (:func:`~controllers.coordination.det_mode.resolve`). Last, a
        robot that ends standing asks the lower robots in its way to make way.
        """
        conflicts = self.detect(prediction, neighbours) if neighbours else []
        cons = self.constraints(prediction, neighbours) if neighbours else None
        idle = (not state.active) if state.active is not None else state.step < self.start_step
        events: list[Event] = []
        searched = False
        hold = None
        move = None
        askers: set[str] = set()
        if idle:
            move = Move(Mode.IDLE, np.zeros(2), prediction, self.local)
        elif asks := (pushers(self.name, neighbours) if neighbours and self.make_way else []):
            searched = True
            move = make_way(self, prediction, cons, asks, events)
            if move is not None:
                askers = {m.sender for m in asks}
        if move is None:
            hold = next((h for h in self.holds if h.blocks(prediction.states)), None)
            if hold is not None:
                # a zone ahead is closed to it (see controllers.arrival): stand
                if self.hold is None or self.mode is not Mode.WAIT:
                    events.append(Event("hold", ",".join(hold.waits_for) or None))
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
        blockers: tuple[str, ...] = ()
        if hold is None and move.mode is not Mode.IDLE and neighbours and _stays(move.prediction):
            # who is in the way of the offline controller's path from here (what it wants)
            want = prediction
            if self.local is not None:
                x = prediction.states[0]
                want = predict(self.plan, x, self.stage, self.horizon, self.tau)
            swept = self.boxes(want).swept
            blockers = tuple(blocking(swept, neighbours, self.plan.grid, self.half))
            if askers:
                # standing on a make-way plan that waits first, it waits for its askers:
                # an edge of the wait-for graph, so that where they stand for it in turn
                # (the wait never ends, every step the same plan) the cycle is found
                blockers = tuple(sorted(set(blockers) | askers))
        return Decision(
            action=np.asarray(move.action, dtype=np.float64),
            mode=move.mode,
            prediction=move.prediction,
            local=move.local,
            searched=searched,
            conflicts=conflicts,
            hold=hold,
            blockers=blockers,
            push=push,
            wanted=wanted,
            events=tuple(events),
        )

    def _requests(
        self, intent: Prediction, move: Move, conflicts: list[str], neighbours: list[Neighbour]
    ) -> tuple[frozenset[str], NDArray[np.float64] | None]:
        """Whom to ask to make way and the swept boxes ``(N, 4)`` of the path wanted:
        standing, the lower robots in the intended path; with ``ask_ahead``, moving, the
        lower robots in conflict with the decided path (:mod:`inheritance`)."""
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
        """Apply a decision of :meth:`decide`: mode, plan, broadcast."""
        self.mode = decision.mode
        self.local = decision.local
        self._pred = decision.prediction
        self.hold = decision.hold
        self.blockers = decision.blockers
        self.conflicts = decision.conflicts
        self.push, self._wanted = decision.push, decision.wanted
        self.searched = decision.searched


def _stays(pred: Prediction) -> bool:
    """Whether a decided prediction keeps the robot where it is this step (in position;
    it may turn in place).

    Read from the decided input: under the exact flow a zero linear velocity keeps the
    position exactly (the displacement is ``v t sinc(omega t / 2)``), whatever the turn.
    The predicted states alone do not say it: a prediction reused from the last step
    (``shift``) starts at the env's pose but goes on from its own, and the two agree only
    to ~1e-15 m, so a robot standing on it would read as moving.
    """
    a, b = pred.states[0], pred.states[1]
    return pred.inputs[0][0] == 0.0 or (a[0] == b[0] and a[1] == b[1])


def _close(a: NDArray[np.float64], b: NDArray[np.float64], tol: float = 1e-9) -> bool:
    """Whether two poses agree to ``tol`` (scalar arithmetic: 3 numbers)."""
    return abs(a[0] - b[0]) <= tol and abs(a[1] - b[1]) <= tol and abs(a[2] - b[2]) <= tol


__all__ = ["CoordinationAgent", "Neighbour"]
