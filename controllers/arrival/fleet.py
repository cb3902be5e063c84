"""What the arrival layer reads of the fleet each step, and what it decided.

:class:`RobotView` is one live robot after the step's REG/DET decision (built by the
policy from the agent's public state); :class:`ArrivalPlan` is the layer's decision
for the step: the directives and the next state of the layer, which
:meth:`~controllers.arrival.layer.ArrivalLayer.commit` applies.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from controllers.abstraction.plan import RobotPlan
from controllers.arrival.board import Claim
from controllers.arrival.directives import ArrivalEvent, Directive, Hold
from controllers.arrival.parking import Body
from controllers.arrival.waitfor import Wait


@dataclass(frozen=True, eq=False)
class RobotView:
    """One live robot after this step's decision.

    Attributes:
        name, index: its name and index.
        pose: ``(3,)`` its pose after the decided action [m, m, rad].
        plan, stage: its offline plan and the stage it is in.
        states: ``(N + 1, 3)`` its decided prediction.
        standing: its decided step keeps it where it is (in position: it may turn in
            place; not before its start time).
        stood: it did not move in position the step before either.
        halted: its decided input is zero (it neither drives nor turns).
        hold: the hold it stood for, or None.
        blockers: when standing and not held, the robots in the way of its wanted path.
        conflicts: this step's detections (Alg. 3).
        local: it follows a local plan (it may be between winning domains).
        radius, margin: its radius and its obstacle growth (radius + eps) [m].
        priority: its priority key (smaller decides first).
    """

    name: str
    index: int
    pose: NDArray[np.float64]
    plan: RobotPlan
    stage: int
    states: NDArray[np.float64]
    standing: bool
    stood: bool
    halted: bool
    hold: Hold | None
    blockers: tuple[str, ...]
    conflicts: tuple[str, ...]
    local: bool
    radius: float
    margin: float
    priority: tuple


@dataclass(frozen=True)
class Shelter:
    """A robot in a refuge: whom it gave way to (it comes back when they have gone by).

    Attributes:
        gave_way_to: the robots it gave way to.
        handed: the refuge cells (each refuge's last route cell) it was sent to since it
            last moved in position, ``at``: a refuge among them is no way (it did not
            move for it: sent there again, it stands again, the refuge hopping,
            ``docs/arrival.md``).
        at: ``(x, y)`` [m] where it stood when it was sent to them.
    """

    gave_way_to: tuple[str, ...]
    handed: frozenset[int] = frozenset()
    at: tuple[float, float] | None = None

    def since(self, pose) -> frozenset[int]:
        """The refuge cells it was sent to without moving, for a robot at ``pose``
        ``(>=2,)`` [m] (none once it has moved in position)."""
        if self.at is None or (float(pose[0]), float(pose[1])) != self.at:
            return frozenset()
        return self.handed


@dataclass
class ArrivalPlan:
    """The layer's decision for one step (applied by ``ArrivalLayer.commit``).

    Attributes:
        directives: per live robot.
        claims: the passage claims from now on.
        parked: every robot parked for good (or ended by a contact), by name.
        known: per robot, the parked robots its plan goes around.
        shelters: the robots in refuges.
        yields: per robot, how often it gave way in a deadlock (its priority rises).
        attempts: per deadlock (its members), how many ways out were taken.
        waits: this step's wait-for edges.
        deadlocked: the members of this step's deadlocks.
        fresh: robots at work on a new target, with the steps since (not counted as
            waiting until they move in position, halt, or have turned in place for as
            many steps as a half turn takes).
        rerouted: per robot re-routed in a deadlock, ``((x, y), routes)``: where [m] it
            stood then and the routes (cell tuples) it was re-routed onto from there
            (while it stands there, a re-route onto one of them is no way:
            :func:`~.escalation.escalate`).
        events: what to log.
    """

    directives: dict[str, Directive]
    claims: dict[str, Claim]
    parked: dict[str, Body]
    known: dict[str, frozenset[str]]
    shelters: dict[str, Shelter]
    yields: dict[str, int]
    attempts: dict[tuple[str, ...], int]
    waits: list[Wait] = field(default_factory=list)
    deadlocked: frozenset[str] = frozenset()
    fresh: Mapping[str, int] = field(default_factory=dict)
    rerouted: dict[str, tuple[tuple[float, float], frozenset]] = field(default_factory=dict)
    events: list[ArrivalEvent] = field(default_factory=list)


__all__ = ["ArrivalPlan", "RobotView", "Shelter"]
