"""A robot's task as legs: reach-avoid problems in the order its automaton needs them.

The product of the task's automaton with the faces of the free space at the
controller's clearance (radius plus eps; :mod:`zonoenv.tasks.product`) is searched
for the cheapest accepted path from where the robot is. The path changes the
automaton's state at some faces; each change closes a *leg*: drive from here into
that face (the target) without entering any face whose letter would move the
automaton elsewhere (the avoid set), while the automaton stays in ``q_from``. The
last leg ends in an accepting state, where the env parks the robot.

Legs are recomputed from the automaton state the env reports whenever it changes
(:mod:`.driver`), so a visit that the plan did not intend (a label on a boundary)
is handled like any other state: the cheapest path from there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry.base import BaseGeometry

from zonoenv.scenario import Scenario
from zonoenv.tasks import Faces, ProductGraph, RegionSet, TaskAutomaton, automaton


@dataclass(frozen=True, eq=False)
class Leg:
    """One reach-avoid leg of a task.

    Attributes:
        q_from: the automaton state while on the leg.
        q_to: the state that entering ``target`` brings.
        target_face: the face index of ``target``.
        target: the face to drive into (shapely polygon, robot centres) [m].
        avoid: the faces the centre must stay out of on the way (may be empty).
        final: ``q_to`` is accepting (the robot ends there).
    """

    q_from: int
    q_to: int
    target_face: int
    target: BaseGeometry
    avoid: BaseGeometry
    final: bool


@dataclass(eq=False)
class TaskLegs:
    """A robot's task over the faces at the controller's clearance.

    Args:
        scenario: the scenario.
        robot: the robot's index (it has a task).
        clearance: [m] the controller's margin, radius plus eps.
    """

    scenario: Scenario
    robot: int
    clearance: float

    def __post_init__(self) -> None:
        s = self.scenario
        self.automaton: TaskAutomaton = automaton(s.robots[self.robot].task)
        self.regions = RegionSet.build(s.regions)
        self.faces = Faces.build(s.free_space(self.clearance), self.regions)
        self.product = ProductGraph(
            self.automaton, self.faces, self.regions.weights(self.automaton.atoms)
        )

    def start_state(self, xy: NDArray[np.float64]) -> int:
        """The automaton state after the start letter at ``xy`` ``(2,)`` (as the env reads it)."""
        a = self.automaton
        letter = int(self.regions.letters(np.asarray(xy).reshape(1, 2), a.atoms)[0])
        return int(a.delta[a.initial, letter])

    def legs_from(self, q: int, xy: NDArray[np.float64]) -> list[Leg] | None:
        """The legs of the cheapest accepted path from state ``q`` at ``xy`` ``(2,)``;
        ``[]`` if ``q`` accepts, None if no path of the faces accepts."""
        face = int(self.faces.locate(np.asarray(xy).reshape(1, 2))[0])
        path = self.product.cheapest(q, face)
        if path is None:
            return None
        legs, current = [], q
        for visit in path:
            if visit.q != current:
                legs.append(self._leg(current, visit.q, visit.face))
                current = visit.q
        return legs

    def _leg(self, q_from: int, q_to: int, face: int) -> Leg:
        a, letters = self.automaton, self.product.face_letters
        moves = a.delta[q_from, letters]  # (f,) the state each face's letter brings
        avoid_idx = np.flatnonzero((moves != q_from) & (np.arange(len(moves)) != face))
        avoid = shapely.union_all(self.faces.polygons[avoid_idx]) if len(avoid_idx) else None
        return Leg(
            q_from=q_from,
            q_to=q_to,
            target_face=face,
            target=self.faces.polygons[face],
            avoid=avoid if avoid is not None else shapely.GeometryCollection(),
            final=bool(a.accepting[q_to]),
        )


def as_obstacles(avoid: BaseGeometry, radius: float) -> BaseGeometry:
    """The avoid set as extra obstacles of a planner that grows obstacles by ``radius +
    eps``: shrunk by ``radius`` first, so that only the centre (plus eps) keeps out of it
    (a part thinner than ``2 radius`` is kept whole, which keeps the body out too)."""
    if avoid.is_empty:
        return avoid
    parts = shapely.get_parts(avoid)
    shrunk = shapely.buffer(parts, -radius, join_style="mitre")
    keep = np.where(shapely.is_empty(shrunk), parts, shrunk)
    return shapely.union_all(keep)


__all__ = ["Leg", "TaskLegs", "as_obstacles"]
