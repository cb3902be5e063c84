"""The product of a task automaton with the faces of the free space: which visits satisfy it.

A product state is ``(q, f)``: the automaton in state ``q`` with the robot's centre in
face ``f`` (:mod:`zonoenv.tasks.faces`). Each step the robot stays in ``f`` or moves
to an adjacent face ``g``, and the automaton reads that face's letter:
``(q, f) -> (delta[q, letter(g)], g)``. A product path that ends in an accepting
``q`` is a sequence of face visits whose trace satisfies the formula; none exists
when no path of the free space can satisfy it.

Paths are cheapest first (Dijkstra), a move costing the distance between the two
faces' points [m] and a stay :data:`STAY_COST`; transitions into states that are not
live (no accepting state can follow) are never taken. The first face at which the
automaton changes state along such a path is the robot's *next target*
(:meth:`ProductGraph.next_target`): the region visit its task needs next, which the
env reports and rewards and the baselines drive to.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from zonoenv.tasks.automaton import TaskAutomaton
from zonoenv.tasks.faces import Faces

STAY_COST = 1e-3  # [m] the cost of one step spent in the same face (prefers fewer steps)


@dataclass(frozen=True)
class Visit:
    """One step of a product path: automaton state ``q`` after entering face ``face``."""

    q: int
    face: int


@dataclass(eq=False)
class ProductGraph:
    """An automaton and the faces of one robot's free space, searched together.

    Args:
        automaton: the task's DFA.
        faces: the faces at the robot's clearance.
        weights: ``(k,)`` letter bit of each region for this automaton
            (:meth:`~zonoenv.tasks.labels.RegionSet.weights`).
    """

    automaton: TaskAutomaton
    faces: Faces
    weights: NDArray[np.int64]
    face_letters: NDArray[np.int64] = field(init=False, repr=False)
    _next: dict[tuple[int, int], tuple[Visit, ...] | None] = field(
        default_factory=dict, init=False, repr=False
    )

    def __post_init__(self) -> None:
        self.face_letters = self.faces.letters(self.weights)

    def cheapest(self, q: int, face: int) -> tuple[Visit, ...] | None:
        """The cheapest product path from ``(q, face)`` to an accepting state, as the visits
        after the current one (empty if ``q`` is accepting); None if there is none."""
        key = (int(q), int(face))
        if key in self._next:
            return self._next[key]
        a = self.automaton
        if a.accepting[q]:
            self._next[key] = ()
            return ()
        delta, live, letters = a.delta, a.live, self.face_letters
        adjacent, points = self.faces.adjacent, self.faces.points
        start = key
        dist = {start: 0.0}
        parent: dict[tuple[int, int], tuple[int, int]] = {}
        heap = [(0.0, start)]
        goal = None
        while heap:
            d, node = heapq.heappop(heap)
            if d > dist.get(node, np.inf):
                continue
            qq, ff = node
            if a.accepting[qq] and node != start:
                goal = node
                break
            for g in (ff, *adjacent[ff].tolist()):
                q2 = int(delta[qq, letters[g]])
                if not live[q2]:
                    continue
                step = STAY_COST if g == ff else float(np.hypot(*(points[g] - points[ff])))
                nxt = (q2, g)
                nd = d + step
                if nd < dist.get(nxt, np.inf):
                    dist[nxt] = nd
                    parent[nxt] = node
                    heapq.heappush(heap, (nd, nxt))
        if goal is None:
            self._next[key] = None
            return None
        path = [goal]
        while path[-1] != start:
            path.append(parent[path[-1]])
        visits = tuple(Visit(qq, ff) for qq, ff in reversed(path[:-1]))
        self._next[key] = visits
        return visits

    def next_target(self, q: int, face: int) -> Visit | None:
        """The first visit of the cheapest path at which the automaton leaves ``q``
        (the face the task needs next and the state it brings), or None when ``q``
        is accepting or no path accepts."""
        path = self.cheapest(q, face)
        if not path:
            return None
        for v in path:
            if v.q != q:
                return v
        return path[-1]  # pragma: no cover - an accepting path always leaves a rejecting q

    def start(self, start_letter: int, face: int) -> Visit:
        """The product state after the start: the automaton has read the start's letter."""
        return Visit(int(self.automaton.delta[self.automaton.initial, start_letter]), int(face))


__all__ = ["STAY_COST", "ProductGraph", "Visit"]
