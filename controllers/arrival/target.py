"""A robot's current target: the one thing the arrival layer changes about where it goes.

Every robot drives an offline plan (:class:`~controllers.abstraction.plan.RobotPlan`)
into a region. Which region, and with which plan, is its :class:`Target`:

* ``GOAL``: its task region (the scenario's goal, or the region a mission is at now);
* ``SLOT``: a part of a goal region shared with other robots (:mod:`.slots`);
* ``REFUGE``: a place off other robots' routes where it waits (:mod:`.replan`); ``back``
  is the target it left, which it re-plans to when it leaves.

``final`` says whether reaching ``goal`` ends the robot's episode (the env parks it there
for good, so its goal cells become a held resource, see :mod:`.parking`); a mission's
intermediate region is not final. The layer keeps one target per robot
(:attr:`~controllers.arrival.layer.ArrivalLayer.targets`) and changes it only by its
directives, applied in one place; a task layer swaps a robot's goal with
:meth:`~controllers.arrival.layer.ArrivalLayer.set_goal`.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np
import shapely
from numpy.typing import NDArray

from controllers.abstraction.plan import RobotPlan
from zonoenv.scenario import Region


class TargetKind(str, Enum):
    """What a robot's current plan drives it into."""

    GOAL = "goal"
    SLOT = "slot"
    REFUGE = "refuge"

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True, eq=False)
class Target:
    """A robot's current target.

    Attributes:
        kind: goal, slot of a shared goal, or refuge.
        region: the region its plan drives into (the plan's last stage's target).
        plan: the offline plan into ``region``.
        goal: the task region it is bound for (``region`` itself unless a refuge or slot).
        final: reaching ``goal`` ends the robot (it parks there for good).
        back: for a refuge, the target it left (goal or slot); else None.
    """

    kind: TargetKind
    region: Region
    plan: RobotPlan
    goal: Region
    final: bool = True
    back: Target | None = None

    @property
    def parks(self) -> bool:
        """Whether reaching ``region`` parks the robot for good (a final goal or slot)."""
        return self.final and self.kind is not TargetKind.REFUGE

    def with_plan(self, plan: RobotPlan) -> Target:
        """The same target with another plan into it (a re-plan around parked robots)."""
        return Target(self.kind, self.region, plan, self.goal, self.final, self.back)

    def refuge(self, region: Region, plan: RobotPlan) -> Target:
        """A refuge target that comes back to this one (or to this one's ``back``)."""
        back = self.back if self.kind is TargetKind.REFUGE else self
        return Target(TargetKind.REFUGE, region, plan, self.goal, self.final, back)


def on_way_to_refuge(target: Target, pose: NDArray[np.float64]) -> bool:
    """Whether a robot sheltering from a deadlock, at ``pose`` ``(>=2,)`` [m] and bound
    for ``target``, is on its way to its refuge (not in it yet). Such a robot ranks as a
    passage holder: with its yield count above theirs it decides before the robots it
    gave way to, so it gets out of their way rather than plan around them (ranked
    below a robot holding a door, it stood in that robot's way out, and was sent to
    the same refuge again and again)."""
    if target.kind is not TargetKind.REFUGE:
        return False
    return not bool(shapely.contains_xy(target.region.polygon, float(pose[0]), float(pose[1])))


__all__ = ["Target", "TargetKind", "on_way_to_refuge"]
