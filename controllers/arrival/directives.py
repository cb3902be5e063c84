"""What the arrival layer tells the robots: waits, priority ranks and new targets.

The layer decides once per step, from the fleet's state after the step's decisions
(:meth:`~controllers.arrival.layer.ArrivalLayer.decide`, which changes nothing) and
returns one :class:`Directive` per robot; :meth:`~controllers.arrival.layer.ArrivalLayer.commit`
applies them in one place. A directive only adds a wait (a :class:`Hold`: the robot
stands rather than enter a zone), sets the first part of the robot's priority key, or
gives it a new :class:`~controllers.arrival.target.Target`; REG/DET checks every step
beneath it, so no directive can make a robot touch anything.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry.base import BaseGeometry

from controllers.arrival.target import Target


class WaitReason(str, Enum):
    """Why one robot waits for another (an edge of the wait-for graph, :mod:`.waitfor`)."""

    PASSAGE = "passage"  # its request for a passage waits for a conflicting claim
    FILE = "file"  # granted, it waits for the robot before it at the mouth to go in
    PARKING = "parking"  # parked at its goal it would cut the other from its own goal
    REFUGE = "refuge"  # it shelters until the other has gone by
    CROSS = "cross"  # it would cross a passage that the other holds
    BLOCKED = "blocked"  # it stands because the other is in the way of its path

    def __str__(self) -> str:
        return self.value


# ranks, the first part of the priority key (smaller decides first): robots in a door
# they hold clear it first, then the robots that hold a passage; robots that wait for a
# resource (a passage, their place in a file, a parking) yield to everyone
RANK_INSIDE = -2
RANK_PASSAGE = -1
RANK_DEFAULT = 0
RANK_YIELD = 1


@dataclass(frozen=True, eq=False)
class Hold:
    """A zone a robot must not enter this step (it stands instead, mode WAIT).

    Attributes:
        zone: the closed zone (prepared polygon).
        apron: a larger zone it must not enter from outside either (a passage's apron:
            it waits clear of the mouths), or None.
        waits_for: the robots it waits for (empty: none known).
        reason: why.
        passage: the passage's index, or -1 (a goal region).
    """

    zone: BaseGeometry
    apron: BaseGeometry | None
    waits_for: tuple[str, ...]
    reason: WaitReason
    passage: int = -1

    def blocks(self, states: NDArray[np.float64]) -> bool:
        """Whether a predicted path ``(N + 1, 3)`` enters the zone (or the apron from
        outside it) after its first state; a robot already inside never holds."""
        pts = np.asarray(states)[:, :2]
        inside = shapely.contains_xy(self.zone, pts[:, 0], pts[:, 1])
        if inside[0]:
            return False
        if inside[1:].any():
            return True
        if self.apron is None:
            return False
        near = shapely.contains_xy(self.apron, pts[:, 0], pts[:, 1])
        return bool(not near[0] and near[1:].any())


@dataclass(frozen=True)
class ArrivalEvent:
    """One event of the layer, for the episode's event log (kinds: see ``EventLog``)."""

    robot: str
    kind: str
    neighbour: str | None = None
    detail: tuple[tuple[str, Any], ...] = ()


@dataclass(frozen=True)
class Directive:
    """What one robot is told for the next step.

    Attributes:
        holds: the zones it must not enter.
        rank: the first part of its priority key (``RANK_*``).
        target: a new target (its plan is switched to ``target.plan``), or None.
    """

    holds: tuple[Hold, ...] = ()
    rank: int = RANK_DEFAULT
    target: Target | None = None


__all__ = [
    "RANK_DEFAULT",
    "RANK_INSIDE",
    "RANK_PASSAGE",
    "RANK_YIELD",
    "ArrivalEvent",
    "Directive",
    "Hold",
    "WaitReason",
]
