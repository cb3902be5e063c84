"""What goes into and comes out of one robot's decision (Alg. 4, one control period).

:meth:`CoordinationAgent.decide <controllers.coordination.agent.CoordinationAgent.decide>`
takes the robot's :class:`RobotState` of this step, its prediction and its
neighbours, and returns a :class:`Decision`; it changes nothing of the agent, and
:meth:`~controllers.coordination.agent.CoordinationAgent.commit` then applies it.
The caller writes the decision's :class:`Event` s to the event log.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from controllers.coordination.modes import Mode
from controllers.coordination.prediction import Prediction


@dataclass(slots=True)
class RobotState:
    """What a robot knows of itself at one step (its own ``infos[agent]``); read-only
    by convention (not frozen: one is made per robot and step, and frozen dataclasses
    cost several microseconds to build).

    Attributes:
        pose: ``(3,)`` exact pose ``(x [m], y [m], theta [rad])``.
        step: the env step.
        time: the env time [s].
        active: whether the env applies this step's action (``infos["active"]``);
            None: decided from the robot's start time.
    """

    pose: NDArray[np.float64]
    step: int
    time: float = 0.0
    active: bool | None = None


@dataclass(frozen=True)
class Event:
    """One event of a decision, for :meth:`EventLog.event
    <controllers.coordination.messages.EventLog.event>` (kinds: see ``EventLog``)."""

    kind: str
    neighbour: str | None = None
    detail: dict[str, Any] = field(default_factory=dict)


@dataclass(slots=True)
class Decision:
    """One robot's decision for one step; read-only by convention (see :class:`RobotState`).

    Attributes:
        action: ``(2,)`` the input ``(v [m/s], omega [rad/s])`` to apply.
        mode: the mode it decided in.
        prediction: what it will do over the horizon (its final broadcast).
        local: ``(K, 2)`` the rest of its local plan after this step, or None.
        searched: whether the decision ran the local search (timed as DET).
        conflicts: this step's detections (Alg. 3), names of neighbours.
        hold: the arrival layer's hold it stood for (``controllers.arrival``), or None.
        blockers: when it stands and not for a hold, the neighbours in the way of the
            path it wanted, and on a make-way plan its askers (the arrival layer's
            wait-for graph).
        push: lower-priority robots asked to make way (``inheritance``).
        wanted: ``(N, 4)`` the swept eps-boxes of the path it wanted, when it asks.
        events: what to log, in order.
    """

    action: NDArray[np.float64]
    mode: Mode
    prediction: Prediction
    local: NDArray[np.float64] | None
    searched: bool = False
    conflicts: list[str] = field(default_factory=list)
    hold: Any = None
    blockers: tuple[str, ...] = ()
    push: frozenset[str] = frozenset()
    wanted: NDArray[np.float64] | None = None
    events: tuple[Event, ...] = ()


class Move(NamedTuple):
    """One branch's choice in ``decide``: the mode, the action ``(2,)``, the prediction
    and the rest ``(K, 2)`` of the local plan (or None)."""

    mode: Mode
    action: NDArray[np.float64]
    prediction: Prediction
    local: NDArray[np.float64] | None


__all__ = ["Decision", "Event", "Move", "RobotState"]
