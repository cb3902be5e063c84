"""Goal reachability in the free space, at a cost bounded by counted work.

A goal is reachable when the robot's start and some point of its goal lie in
one component of the free space at the robot's radius ``r`` (the disk centres
that touch no obstacle and no wall). Computing that free space is the
expensive part of validation, so it is done once per *radius class*, on
simplified obstacles, and exactly only where that fast check cannot decide.

**Radius classes.** Radii fall into the classes ``[2^(k/8), 2^((k+1)/8))`` m
(a ratio of 1.09); a class is checked at ``R``, the largest radius of its
robots. The free space shrinks as the radius grows, and a start ``s`` within
``delta = R - r`` of the free space ``F(R)`` is joined to it inside ``F(r)``
(every point of the segment from ``s`` to its nearest point of ``F(R)`` is at
least ``R - delta = r`` from every obstacle and wall); likewise a point of the
goal within ``delta`` of that component. So "start and goal within ``delta``
of one component of ``F(R)``" proves the robot's goal reachable at ``r``.

**Simplified obstacles.** In that fast check a polygon of more than
:data:`HULL_VERTICES` vertices is replaced by its convex hull, which contains
it, so the fast free space lies inside the true one and a success still
proves reachability. (Buffering a jagged polygon costs up to the square of its
vertices; its hull buffers in linear time.) Disjoint obstacles are united by
``shapely.disjoint_subset_union_all``, which only overlays those that touch.

**Exact check and the work budget.** A robot the fast check does not prove
is checked exactly: the free space at its own radius, on the real obstacles
(as the validator always did). Work is counted in vertices:

- a fast free space costs the vertices it buffers (4 per box, a hull's vertices
  for a large polygon);
- an exact one costs ``V * (1 + V // 64)`` per polygon of ``V`` vertices (the
  worst case of buffering a jagged polygon grows with ``V^2``) and 4 per box.

When the total would pass ``zonoenv.limits max_validation_work`` the scenario is
refused with a :class:`~zonoenv.errors.ScenarioError` *before* that free space
is computed, naming the robot, the work and the limit. Every decision depends
on the file only: never on time or load.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from zonoenv import limits
from zonoenv.errors import ScenarioError

HULL_VERTICES = 64  # a polygon with more vertices is its convex hull in the fast check
CLASSES_PER_OCTAVE = 8  # radius classes per doubling of the radius
QUAD_SEGS = 16  # segments per quarter circle of an exact buffer (as Scenario.free_space)
FAST_QUAD_SEGS = 4  # of a fast one, whose polygon is drawn around the circle, not inside
TOUCH = 1e-9  # [m] a start this close to a component lies in it


@dataclass
class WorkCounter:
    """Vertices of work spent and allowed (see the module docstring).

    Attributes:
        limit: the most work allowed (``zonoenv.limits max_validation_work``).
        spent: work counted so far.
        fast: fast free spaces computed (one per radius class).
        exact: exact free spaces computed (one per distinct radius needing one).
    """

    limit: int
    spent: int = 0
    fast: int = 0
    exact: int = 0

    def charge(self, cost: int, robot: int, what: str) -> None:
        """Count ``cost``, or raise ScenarioError if it passes the limit (nothing computed)."""
        if self.spent + cost > self.limit:
            raise ScenarioError(
                f"robots[{robot}].goal",
                f"<{what}>",
                f"checking that the goal is reachable would take {self.spent + cost} vertices "
                f"of work ({self.fast} radius classes and {self.exact} exact radii so far), "
                f"more than the limit of {self.limit} (zonoenv.limits max_validation_work; "
                "fewer distinct radii, fewer or simpler polygons, or a larger limit)",
            )
        self.spent += cost


def radius_class(r: float) -> int:
    """The class index ``k`` of radius ``r`` [m]: ``2^(k/8) <= r < 2^((k+1)/8)``."""
    return math.floor(CLASSES_PER_OCTAVE * math.log2(r))


def _vertex_counts(polys: np.ndarray) -> np.ndarray:
    """``(m,)`` vertices of each polygon (its exterior ring, not closed)."""
    return shapely.get_num_coordinates(polys) - 1


class FreeSpaces:
    """The free-space components of one scenario at the radii asked for.

    Args:
        workspace: the workspace rectangle.
        obstacles: ``(m,)`` obstacle polygons.
        counter: the work counter.
    """

    def __init__(self, workspace: BaseGeometry, obstacles: np.ndarray, counter: WorkCounter):
        self.workspace = workspace
        self.exact_polys = obstacles
        nv = _vertex_counts(obstacles) if len(obstacles) else np.zeros(0, dtype=int)
        big = nv > HULL_VERTICES
        self.fast_polys = obstacles.copy()
        self.hulled = bool(big.any())
        if self.hulled:
            self.fast_polys[big] = shapely.convex_hull(obstacles[big])
        self.fast_cost = int(_vertex_counts(self.fast_polys).sum()) if len(obstacles) else 0
        self.exact_cost = int((nv * (1 + nv // 64)).sum())
        self.counter = counter
        self._fast: dict[int, tuple[float, list[BaseGeometry]]] = {}
        self._exact: dict[float, list[BaseGeometry]] = {}

    def _components(
        self, polys: np.ndarray, radius: float, grow: float, quad_segs: int
    ) -> list[BaseGeometry]:
        """Components of the workspace shrunk by ``radius`` minus ``polys`` grown by ``grow``."""
        inner = self.workspace.buffer(-radius, join_style="mitre")
        if not len(polys) or inner.is_empty:
            parts = list(shapely.get_parts(inner))
        else:
            grown = shapely.buffer(polys, grow, quad_segs=quad_segs)
            parts = _subtract(inner, shapely.get_parts(shapely.disjoint_subset_union_all(grown)))
        shapely.prepare(parts)
        return parts

    def fast(self, k: int, radius: float, robot: int) -> tuple[float, list[BaseGeometry]]:
        """The fast free space of class ``k`` at its radius ``radius`` (computed once)."""
        if k not in self._fast:
            self.counter.charge(self.fast_cost, robot, f"radius class {radius:g} m")
            self.counter.fast += 1
            grow = radius / math.cos(math.pi / (4 * FAST_QUAD_SEGS))  # circumscribed: contains
            parts = self._components(self.fast_polys, radius, grow, FAST_QUAD_SEGS)
            self._fast[k] = (radius, parts)
        return self._fast[k]

    def exact(self, radius: float, robot: int) -> list[BaseGeometry]:
        """The free space at exactly ``radius`` on the real obstacles (computed once)."""
        if radius not in self._exact:
            self.counter.charge(self.exact_cost, robot, f"exact radius {radius:g} m")
            self.counter.exact += 1
            parts = self._components(self.exact_polys, radius, radius, QUAD_SEGS)
            self._exact[radius] = parts
        return self._exact[radius]


def _subtract(inner: BaseGeometry, pieces: np.ndarray) -> list[BaseGeometry]:
    """The components of ``inner`` minus the pairwise disjoint ``pieces``.

    Only the pieces that reach the boundary of ``inner`` or have holes of their own
    can split it, so only they are overlaid; every other piece is a hole of the one
    component it lies in, added as a ring (no overlay of thousands of holes).
    """
    loose = shapely.contains_properly(inner, pieces) & (shapely.get_num_interior_rings(pieces) == 0)
    cut = pieces[~loose]
    base = inner.difference(shapely.union_all(cut)) if len(cut) else inner
    comps = np.asarray(list(shapely.get_parts(base)), dtype=object)
    holes = pieces[loose]
    if not len(holes) or not len(comps):
        return list(comps)
    hole_idx, comp_idx = shapely.STRtree(comps).query(
        shapely.point_on_surface(holes), predicate="within"
    )
    order = np.argsort(comp_idx, kind="stable")
    first = np.searchsorted(comp_idx[order], np.arange(len(comps) + 1))
    out = []
    for k, comp in enumerate(comps):
        mine = holes[hole_idx[order[first[k] : first[k + 1]]]]
        if len(mine):
            rings = [*comp.interiors, *shapely.get_exterior_ring(mine)]
            comp = shapely.Polygon(comp.exterior, rings)
        out.append(comp)
    return out


def _joined(parts: Sequence[BaseGeometry], start: BaseGeometry, goal: BaseGeometry, d: float):
    """Whether one of ``parts`` lies within ``d`` of both ``start`` and ``goal``."""
    if not parts:
        return False
    near = shapely.dwithin(np.asarray(parts, dtype=object), start, d + TOUCH)
    return any(parts[k].dwithin(goal, d) for k in np.flatnonzero(near))


def unreachable_goal(
    workspace: BaseGeometry,
    obstacles: Sequence[BaseGeometry],
    starts: np.ndarray,
    radii: np.ndarray,
    goals: Sequence[BaseGeometry],
    counter: WorkCounter | None = None,
) -> int | None:
    """The first robot whose goal is not reachable from its start, or None.

    Args:
        workspace: the workspace rectangle.
        obstacles: the obstacle polygons.
        starts: ``(n, 2)`` start positions [m].
        radii: ``(n,)`` robot radii [m].
        goals: the ``n`` goal polygons.
        counter: the work counter (default: a fresh one at the current limit).

    Raises:
        ScenarioError: the work would pass ``zonoenv.limits max_validation_work``.
    """
    counter = counter or WorkCounter(limits.current().max_validation_work)
    spaces = FreeSpaces(workspace, np.asarray(list(obstacles), dtype=object), counter)
    classes = [radius_class(float(r)) for r in radii]
    top: dict[int, float] = {}
    for k, r in zip(classes, radii, strict=True):
        top[k] = max(top.get(k, 0.0), float(r))
    points = shapely.points(np.asarray(starts, dtype=np.float64))
    for i, (k, r) in enumerate(zip(classes, radii, strict=True)):
        r = float(r)
        big_r, parts = spaces.fast(k, top[k], i)
        if _joined(parts, points[i], goals[i], big_r - r):
            continue
        exact = spaces.exact(r, i)
        near = [g for g in exact if g.distance(points[i]) <= TOUCH]
        if not any(g.intersects(goals[i]) for g in near):
            return i
    return None


__all__ = ["HULL_VERTICES", "FreeSpaces", "WorkCounter", "radius_class", "unreachable_goal"]
