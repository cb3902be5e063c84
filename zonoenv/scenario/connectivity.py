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
vertices; its hull buffers in linear time.) A smaller polygon is buffered as it
is, and counted as below. Disjoint obstacles are united by
``shapely.disjoint_subset_union_all``, which only overlays those that touch.

**Exact check and the work budget.** A robot the fast check does not prove
is checked exactly: the free space at its own radius, on the real obstacles
(as the validator always did). Work is counted in vertices, per free space,
for the buffer of each polygon by the free space's distance ``g``:

- a convex polygon (a box, a hull) costs its vertices ``V`` (4 per box);
- a concave one costs ``V + ceil(E * L / 2)``, ``L = ceil(log2 V)``, where ``E``
  counts its pairs of edges that lie on two different *convex chains* and come
  within ``2 g`` of each other. The chains cut the ring at every reflex vertex and
  where the turning passes a multiple of pi; the offset segments of one chain never
  cross, and two offset segments (``g`` from their edges) can only cross if their
  edges come within ``2 g``, so ``E`` bounds the crossings that GEOS must node. What
  grows is that noding: for thin spikes that all meet (``E`` near ``V^2 / 2``) it
  took 1.0 s at 500 vertices and 20 s at 2,000; over every family measured, 0.1-1.1
  us per ``E * L`` on the 2-core dev VM (``benchmarks/buffer_cost.py``,
  docs/files-memory-trust.md), so a unit counted costs at most about 2 us, below the
  4.4 us of a box's vertex;
- finding the pairs costs ``ceil(C / 8)``, ``C`` the pairs of edges of concave
  polygons whose envelopes come within ``2 g`` (all polygons together; 0.15-0.33 us
  each).

The count is done batch by batch, and stops as soon as it passes what is left of
``zonoenv.limits max_validation_work``: the scenario is then refused with a
:class:`~zonoenv.errors.ScenarioError` *before* that free space is computed,
naming the robot, the work (``at least`` it, when the count stopped early), the
costliest polygon and the limit. Every decision depends on the file only: never on
time or load.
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
CHAIN_TURN = math.pi  # [rad] a convex chain is cut where its turning passes a multiple
PAIR_BATCH = 1 << 20  # [pairs] the most candidate pairs one batch of the count may return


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

    def charge(
        self, cost: int, robot: int, what: str, *, at_least: bool = False, detail: str = ""
    ) -> None:
        """Count ``cost``, or raise ScenarioError if it passes the limit (nothing computed).

        ``at_least``: ``cost`` is a partial count (counting stopped once it passed the
        limit); ``detail``: said after the counts so far.
        """
        if self.spent + cost > self.limit:
            more = "at least " if at_least else ""
            raise ScenarioError(
                f"robots[{robot}].goal",
                f"<{what}>",
                f"checking that the goal is reachable would take {more}{self.spent + cost} "
                f"vertices of work ({self.fast} radius classes and {self.exact} exact radii "
                f"so far{detail}), "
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


@dataclass(frozen=True)
class _Rings:
    """The vertices of polygons, each with its turn, and their edges (vertex ``k`` to
    ``k + 1``, one per vertex)."""

    xy: np.ndarray  # (p, 2) the closed rings' points, one ring after the other [m]
    vertex: np.ndarray  # (p,) bool: a vertex (not the closing point of its ring)
    nxt: np.ndarray  # (p,) the point after each vertex
    poly: np.ndarray  # (p,) the polygon of each point
    reflex: np.ndarray  # (p,) bool: a reflex vertex
    turn: np.ndarray  # (p,) [rad] the turn at each vertex, in 0..pi


def _rings(polys: np.ndarray) -> _Rings:
    m = len(polys)
    rings = shapely.get_exterior_ring(polys)
    xy, poly = shapely.get_coordinates(rings, return_index=True)
    n = np.bincount(poly, minlength=m)  # (m,) points, the closing one included
    start = np.concatenate([[0], np.cumsum(n)[:-1]])
    k = np.arange(len(xy))
    first = k == start[poly]
    vertex = k != start[poly] + n[poly] - 1
    prev = np.where(first, start[poly] + n[poly] - 2, k - 1)
    nxt = np.minimum(k + 1, len(xy) - 1)
    u = xy - xy[prev]
    v = xy[nxt] - xy
    cross = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    ccw = np.where(shapely.is_ccw(rings), 1.0, -1.0)[poly]
    turn = np.arctan2(np.abs(cross), (u * v).sum(axis=1))
    return _Rings(xy, vertex, nxt, poly, (ccw * cross < 0) & vertex, turn)


def reflex_counts(polys: np.ndarray) -> np.ndarray:
    """``(m,)`` reflex vertices of each polygon (an interior angle over 180 degrees).

    A vertex that goes straight on is not reflex; one that rounding turns the wrong way
    by a hair is (an over-count only charges more).
    """
    if not len(polys):
        return np.zeros(0, dtype=np.int64)
    r = _rings(polys)
    return np.bincount(r.poly[r.reflex], minlength=len(polys)).astype(np.int64)


@dataclass(frozen=True)
class _ChainEdges:
    """The edges of the concave polygons, each with its convex chain (see
    :func:`buffer_work`), in an STRtree."""

    lines: np.ndarray  # (e,) the edges
    bounds: np.ndarray  # (e, 4) their envelopes
    poly: np.ndarray  # (e,) the polygon of each edge (an index into the polygons given)
    chain: np.ndarray  # (e,) the convex chain of each edge (an id unique over all)
    tree: shapely.STRtree


def _chain_edges(polys: np.ndarray, concave: np.ndarray) -> _ChainEdges | None:
    """The edges of ``polys[concave]``, their chains and their tree (None if none)."""
    idx = np.flatnonzero(concave)
    if not len(idx):
        return None
    r = _rings(polys[idx])
    e = np.flatnonzero(r.vertex)  # edge e runs from point e to point nxt[e]
    poly = r.poly[e]
    turned = np.cumsum(np.where(r.reflex[e], 0.0, r.turn[e]))  # (e,) [rad] convex turns so far
    before = np.concatenate([[0.0], turned[:-1]])
    new_ring = np.concatenate([[True], poly[1:] != poly[:-1]])
    cut = new_ring | r.reflex[e] | (np.floor(turned / CHAIN_TURN) > np.floor(before / CHAIN_TURN))
    lines = shapely.linestrings(np.stack([r.xy[e], r.xy[r.nxt[e]]], axis=1))
    return _ChainEdges(
        lines, shapely.bounds(lines), idx[poly], np.cumsum(cut), shapely.STRtree(lines)
    )


@dataclass(frozen=True)
class BufferWork:
    """The work of buffering some polygons by one distance (:func:`buffer_work`).

    Attributes:
        work: the work counted: all of it, or, if not ``complete``, as much as was counted
            when it passed the limit.
        complete: whether ``work`` is the whole count.
        per_polygon: ``(m,)`` each polygon's part, ``V + ceil(E * L / 2)`` (so far).
        pairs: ``(m,)`` each polygon's pairs ``E`` (so far).
        candidates: the candidate pairs ``C`` (so far).
    """

    work: int
    complete: bool
    per_polygon: np.ndarray
    pairs: np.ndarray
    candidates: int


def buffer_work(
    nv: np.ndarray, edges: _ChainEdges | None, grow: float, left: float = math.inf
) -> BufferWork:
    """The work of buffering polygons of ``nv`` vertices by ``grow`` [m].

    A polygon costs its vertices ``V``; a concave one (``edges``) also ``ceil(E * L / 2)``,
    ``E`` its pairs of edges of two different convex chains within ``2 * grow`` of each
    other and ``L = ceil(log2 V)``; finding those pairs costs ``ceil(C / 8)``, ``C`` the
    pairs of edges of concave polygons whose envelopes come that close (see the module
    docstring). Counted batch by batch, it stops once it passes ``left``.
    """
    nv = np.asarray(nv, dtype=np.int64)
    pairs = np.zeros(len(nv), dtype=np.int64)
    per = nv.copy()
    work = int(nv.sum())
    if edges is None or work > left:
        return BufferWork(work, edges is None, per, pairs, 0)
    logv = np.ceil(np.log2(np.maximum(nv, 2))).astype(np.int64)
    d = 2.0 * grow * (1.0 + 1e-9)  # (a hair more: a pair at the limit is counted)
    b = edges.bounds
    n = len(b)
    boxes = shapely.box(b[:, 0] - d, b[:, 1] - d, b[:, 2] + d, b[:, 3] + d)
    step = max(1, PAIR_BATCH // n)  # at most PAIR_BATCH candidate pairs a batch
    candidates = 0
    for lo in range(0, n, step):
        i, j = edges.tree.query(boxes[lo : lo + step])  # boxes[i] meets edge j's envelope
        i = i + lo
        candidates += len(i)
        keep = (i < j) & (edges.poly[i] == edges.poly[j]) & (edges.chain[i] != edges.chain[j])
        i, j = i[keep], j[keep]
        near = shapely.dwithin(edges.lines[i], edges.lines[j], d)
        pairs += np.bincount(edges.poly[i[near]], minlength=len(nv))
        per = nv + (pairs * logv + 1) // 2
        work = int(per.sum()) + (candidates + 7) // 8
        if work > left and lo + step < n:
            return BufferWork(work, False, per, pairs, candidates)
    return BufferWork(work, True, per, pairs, candidates)


def polygon_work(polys: np.ndarray, grow: float) -> BufferWork:
    """The work of buffering ``polys`` by ``grow`` [m], all of it (:func:`buffer_work`)."""
    polys = np.asarray(polys, dtype=object)
    nv = _vertex_counts(polys) if len(polys) else np.zeros(0, dtype=np.int64)
    return buffer_work(nv, _chain_edges(polys, reflex_counts(polys) > 0), grow)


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
        self.exact_nv = nv
        self.fast_nv = _vertex_counts(self.fast_polys) if len(obstacles) else nv
        self.reflex = reflex_counts(obstacles)
        self.counter = counter
        self._edges: dict[bool, _ChainEdges | None] = {}
        self._fast: dict[int, tuple[float, list[BaseGeometry]]] = {}
        self._exact: dict[float, list[BaseGeometry]] = {}

    def _charge(self, fast: bool, grow: float, robot: int, what: str) -> None:
        """Count the work of buffering the fast or the exact polygons by ``grow``, or raise
        ScenarioError once it passes the limit (nothing buffered)."""
        reflex = self.reflex * ~(fast & (self.exact_nv > HULL_VERTICES))  # a hull is convex
        if fast not in self._edges:
            self._edges[fast] = _chain_edges(self.exact_polys, reflex > 0)
        nv = self.fast_nv if fast else self.exact_nv
        counted = buffer_work(nv, self._edges[fast], grow, self.counter.limit - self.counter.spent)
        k = int(np.argmax(counted.per_polygon)) if len(nv) else -1
        detail = ""
        if k >= 0 and reflex[k]:
            work = counted.per_polygon[k]
            more = "" if counted.complete else "at least "
            detail = f"; obstacles[{k}] alone, {nv[k]} vertices ({reflex[k]} reflex): {more}{work}"
        self.counter.charge(counted.work, robot, what, at_least=not counted.complete, detail=detail)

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
            grow = radius / math.cos(math.pi / (4 * FAST_QUAD_SEGS))  # circumscribed: contains
            self._charge(True, grow, robot, f"radius class {radius:g} m")
            self.counter.fast += 1
            parts = self._components(self.fast_polys, radius, grow, FAST_QUAD_SEGS)
            self._fast[k] = (radius, parts)
        return self._fast[k]

    def exact(self, radius: float, robot: int) -> list[BaseGeometry]:
        """The free space at exactly ``radius`` on the real obstacles (computed once)."""
        if radius not in self._exact:
            self._charge(False, radius, robot, f"exact radius {radius:g} m")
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


__all__ = [
    "HULL_VERTICES",
    "BufferWork",
    "FreeSpaces",
    "WorkCounter",
    "buffer_work",
    "polygon_work",
    "radius_class",
    "reflex_counts",
    "unreachable_goal",
]
