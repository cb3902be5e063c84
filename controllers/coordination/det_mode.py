"""DET mode (Alg. 4, lines 6-13): the local plans a robot's decision may take.

When the robot's intention breaks this step's constraints, :func:`resolve`
solves problem (11) (:class:`~controllers.coordination.search.LocalSearch`);
a found plan that moves is DET, one that only waits or turns is WAIT. If there
is none, a robot closer to a neighbour than the cells resolve takes one exact
step apart (SEPARATE, :mod:`separate`); else it stops as a static obstacle
(STOP: v = 0, omega = 0 keeps it exactly in place) and retries next step.
:func:`make_way` answers a higher-priority robot's request to make way
(:mod:`inheritance`) with a moving plan out of its wanted path.

These functions read the agent (plan, stage, search, mode) and change nothing;
what they choose is a :class:`~controllers.coordination.decision.Move`, and the
events to log are appended to ``events``.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from controllers.abstraction.planner import RobotPlan
from controllers.coordination.constraints import Constraints
from controllers.coordination.decision import Event, Move
from controllers.coordination.detection import meets_constraints
from controllers.coordination.inheritance import make_way_constraints
from controllers.coordination.messages import Message, Neighbour
from controllers.coordination.modes import Mode
from controllers.coordination.prediction import Prediction, predict
from controllers.coordination.search import LocalSearch
from controllers.coordination.separate import Separation, separation_step


class AgentView(Protocol):
    """What DET reads of a :class:`~controllers.coordination.agent.CoordinationAgent`."""

    plan: RobotPlan
    search: LocalSearch
    stage: int
    horizon: int
    tau: float
    half: tuple[float, float]
    radius: float
    mode: Mode
    local: NDArray[np.float64] | None


def predict_from(
    agent: AgentView, pred: Prediction, prefix: NDArray[np.float64] | None = None
) -> Prediction:
    """The prediction from ``pred``'s first state: standing, or ``prefix`` then the
    offline controller."""
    x = pred.states[0]
    if prefix is None:
        return predict(agent.plan, x, agent.stage, agent.horizon, agent.tau, stopped=True)
    return predict(agent.plan, x, agent.stage, agent.horizon, agent.tau, prefix=prefix)


def resolve(
    agent: AgentView,
    pred: Prediction,
    cons: Constraints | None,
    conflicts: list[str],
    neighbours: list[Neighbour],
    events: list[Event],
) -> Move:
    """DET (Alg. 4, lines 6-13): problem (11); else a step apart; else stop."""
    if not pred.on_plan and not agent.mode.searching:
        events.append(Event("off_plan"))
    elif not agent.mode.searching:
        events.extend(Event("detect", j) for j in conflicts or [nb.name for nb in neighbours])
    named = ",".join(conflicts) or None
    # Right of way: blocked only by robots that yield to us and stand still,
    # waiting would never end, so prefer plans that move (around them).
    blockers = [nb for nb in neighbours if nb.name in conflicts] or neighbours
    right_of_way = all(
        nb.message is None or (nb.message.standing and not nb.higher) for nb in blockers
    )
    if cons is None:  # off plan with nobody near: only the map constrains the search
        cons = Constraints(boxes=[np.zeros((0, 4))] * agent.horizon)
    found = agent.search.solve(pred.states[0], agent.stage, cons, prefer_motion=right_of_way)
    if found is not None:
        moving = bool(np.any(found.inputs[:, 0] > 0))
        new = predict_from(agent, pred, prefix=found.inputs)
        mode = Mode.DET if moving else Mode.WAIT
        if mode is not agent.mode:
            kind = "resolve" if moving else "stop"
            detail = {"cost": found.cost, "expanded": found.expanded}
            events.append(Event(kind, named, detail))
        return Move(mode, new.inputs[0], new, rest_of(found.inputs))
    sep = separate(agent, pred, cons)
    if sep is not None:
        # closer than the cells resolve: one exact step apart (see separate)
        if agent.mode is not Mode.SEPARATE:
            events.append(Event("separate", named, {"distance": round(sep.before, 4)}))
        new = predict(
            agent.plan,
            pred.states[0],
            agent.stage,
            agent.horizon,
            agent.tau,
            prefix=sep.input[None],
            hold_after_prefix=True,
        )
        return Move(Mode.SEPARATE, sep.input, new, None)
    if agent.mode is not Mode.STOP:
        events.append(Event("stop", named))
    return Move(Mode.STOP, np.zeros(2), predict_from(agent, pred), None)


def make_way(
    agent: AgentView,
    pred: Prediction,
    cons: Constraints | None,
    asks: list[Message],
    events: list[Event],
) -> Move | None:
    """Answer requests to make way (:mod:`inheritance`): a moving plan that ends
    out of the askers' wanted paths, or None (decide as usual; also when the
    intention already leaves their way)."""
    way = make_way_constraints(cons, asks, agent.horizon)
    if pred.on_plan and agent.local is None and meets_constraints(pred, way, agent.half):
        return None  # the offline controller already drives out of the way
    found = agent.search.solve(pred.states[0], agent.stage, way, prefer_motion=True)
    if found is None or not np.any(found.inputs[:, 0] > 0):
        return None
    new = predict_from(agent, pred, prefix=found.inputs)
    detail = {"cost": found.cost, "expanded": found.expanded}
    events.append(Event("make_way", ",".join(m.sender for m in asks), detail))
    return Move(Mode.DET, new.inputs[0], new, rest_of(found.inputs))


def separate(agent: AgentView, pred: Prediction, cons: Constraints) -> Separation | None:
    """A step apart from neighbours closer than the close-range constraint allows
    even standing still (see :mod:`separate`), or None."""
    if cons.capsules is None:
        return None
    g = agent.plan.grid
    return separation_step(
        pred.states[0],
        agent.radius,
        agent.search.inputs,
        agent.tau,
        cons,
        agent.search.safe,
        g.first[:2],
        g.step[:2],
        agent.half,
        cost_to_go=lambda x: agent.plan.cost_to_go(x, agent.stage),
    )


def rest_of(local: NDArray[np.float64] | None) -> NDArray[np.float64] | None:
    """A local plan after its first input is used (None when used up)."""
    return local[1:] if local is not None and len(local) > 1 else None


__all__ = ["AgentView", "make_way", "predict_from", "resolve", "rest_of", "separate"]
