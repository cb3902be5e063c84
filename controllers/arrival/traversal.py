"""Which passage a robot's route uses next, and how: its *traversal*.

A route's waypoints (:class:`~controllers.abstraction.graph.Route`) are its start, one
point in each exit overlap and one in the goal; stage ``s`` drives along the segment
from waypoint ``s`` to waypoint ``s + 1``. The traversal from stage ``s`` on is the first
run of consecutive segments that meet one passage's zone:

* ``entry``: the mouth nearest to the waypoint where the run starts, or ``-1`` when that
  waypoint lies inside the zone (the route starts in the passage);
* ``exit``: the mouth nearest to the waypoint where it ends, or ``-1`` when the route
  ends inside the zone (its goal is in the passage);
* ``ahead``: how many stages before the run starts (0: the current stage enters it);
* ``depth``: [m] for a route that ends inside, how far its goal lies from the entry
  mouth; ``inf`` for one that goes through (the order of a file of robots at a mouth:
  the deepest first, so that none parks in front of another, :mod:`.board`).

Segments against zones is one vectorised shapely test per plan, done once and kept
(:class:`Traversals`); a plan's traversal per stage is then a lookup.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely
from numpy.typing import NDArray

from controllers.abstraction.graph import Route
from controllers.abstraction.plan import RobotPlan
from controllers.arrival.passages import Passage

CACHE = 4096  # plans whose segment hits are kept (least recently added first out)


@dataclass(frozen=True)
class Traversal:
    """One route's use of one passage (see the module docstring)."""

    passage: int
    entry: int
    exit: int
    ahead: int
    depth: float = math.inf

    def conflicts(self, other: Traversal) -> bool:
        """Whether the two would use one arm of the passage both ways: one comes out
        where the other goes in, or one stays inside and the other does not follow it."""
        if other.passage != self.passage:
            return False
        if self.exit < 0 or other.exit < 0:
            return self.entry != other.entry
        return self.entry == other.exit or self.exit == other.entry


@dataclass(eq=False)
class Traversals:
    """The traversals of plans over one map's passages, computed once per plan."""

    passages: list[Passage]
    _hits: dict[int, tuple[RobotPlan, NDArray[np.bool_]]] = field(default_factory=dict)

    def hits(self, plan: RobotPlan) -> NDArray[np.bool_]:
        """``(S, P)`` whether segment ``s`` of the plan's route meets passage ``p``."""
        got = self._hits.get(id(plan))
        if got is not None and got[0] is plan:  # the plan is kept, so its id is not reused
            return got[1]
        hit = self._segment_hits(plan.route.waypoints)
        if len(self._hits) >= CACHE:
            self._hits.pop(next(iter(self._hits)))
        self._hits[id(plan)] = (plan, hit)
        return hit

    def _segment_hits(self, wp: NDArray[np.float64]) -> NDArray[np.bool_]:
        """``(S, P)`` whether the segment from waypoint ``s`` to ``s + 1`` meets passage ``p``."""
        segs = shapely.linestrings(np.stack([wp[:-1], wp[1:]], axis=1))
        if not self.passages:
            return np.zeros((len(segs), 0), dtype=bool)
        zones = np.array([p.zone for p in self.passages], dtype=object)
        return shapely.intersects(segs[:, None], zones[None, :])

    def first(self, route: Route) -> Traversal | None:
        """The first traversal of a route (not kept: a route judged before any plan is
        made of it, a refuge's way), or None."""
        wp = route.waypoints
        return self._traversal(self._segment_hits(wp), wp, 0, len(wp))

    def next(self, plan: RobotPlan, stage: int, ahead: int) -> Traversal | None:
        """The traversal from ``stage`` on that starts at most ``ahead`` stages later, or
        None (see the module docstring)."""
        return self._traversal(self.hits(plan), plan.route.waypoints, stage, ahead)

    def _traversal(
        self, hit: NDArray[np.bool_], wp: NDArray[np.float64], stage: int, ahead: int
    ) -> Traversal | None:
        n = hit.shape[0]
        if not hit.shape[1] or stage >= n:
            return None
        window = hit[stage : min(n, stage + ahead + 1)]
        rows = np.flatnonzero(window.any(axis=1))
        if not len(rows):
            return None
        first = stage + int(rows[0])
        k = int(np.flatnonzero(hit[first])[0])
        last = first
        while last + 1 < n and hit[last + 1, k]:
            last += 1
        passage = self.passages[k]
        start = wp[first]
        entry = -1 if passage.contains(start[0], start[1]) else passage.nearest_mouth(start)
        end = wp[last + 1]
        if last + 1 == n and passage.contains(end[0], end[1]):
            depth = float(np.hypot(*(end - passage.mouths[entry]))) if entry >= 0 else 0.0
            return Traversal(k, entry, -1, first - stage, depth)
        return Traversal(k, entry, passage.nearest_mouth(end), first - stage)


__all__ = ["CACHE", "Traversal", "Traversals"]
