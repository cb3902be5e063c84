"""Where :func:`~zonoenv.scenarios.generators.random_scenario` puts the starts and goals.

No GEOS work: the free space at the clearance is a grid of *free cells*, squares of
side ``CELL`` [m] or a little less whose centre lies at least ``clearance + half
diagonal`` from every obstacle and wall (so every point of a free cell keeps the
clearance, by the triangle inequality), and the free space's component is the
largest 4-connected set of free cells. Two free cells that share a side make a
rectangle all of whose points keep the clearance, so any two points of cells of
one component are joined by a path at the clearance: **a start and a goal centre
drawn in cells of the component are joined by free space at the clearance by
construction** (tests/zonoenv/scenarios/test_random_layout.py checks it with an
independent shapely oracle, and checks that the scenario validator's own
reachability check, which random_scenario skips for this reason, passes). The
component must cover half the workspace, as before; its area is estimated by the
cells whose centre keeps the clearance, connected to it.

Candidates are drawn one by one, uniformly in the component's cells (a cell, then a
point in it), by one compiled pass that takes the generator's own random stream: per
robot up to 20 attempts of up to 256 start and 512 goal-centre candidates, the first
that passes every test kept (as the generator before it did in batches); a goal
centre also needs its whole square at the clearance from every obstacle (an exact
polygon-to-square distance) and wall. The distance tests to robots placed before are
those of the generator before it (starts 1 m apart, a start or goal centre farther
than ``goal_size / 2 + 0.3`` from every goal centre in the max-norm, goal centres
``goal_size + 0.1`` apart, each goal ``min(size / 3, 4)`` m from its start).
Coordinates are then rounded to 4 decimals; the tests keep ``ROUND`` more than the
promised distances so that the rounded layout still keeps them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

CELL = 0.125  # [m] the largest side of a free-space cell
ROUND = 1e-4  # [m] kept beyond every promised distance (coordinates have 4 decimals)
N_START, N_GOAL = 256, 512  # candidates per attempt, at most
ATTEMPTS = 20  # attempts per robot


@njit(cache=True)
def _seg_dist2(px, py, ax, ay, bx, by):  # pragma: no cover - compiled
    """Squared distance from ``(px, py)`` to the segment ``a b``."""
    dx, dy = bx - ax, by - ay
    L = dx * dx + dy * dy
    t = 0.0
    if L > 0.0:
        t = ((px - ax) * dx + (py - ay) * dy) / L
        t = min(1.0, max(0.0, t))
    ex, ey = ax + t * dx - px, ay + t * dy - py
    return ex * ex + ey * ey


@njit(cache=True)
def _inside(px, py, verts, lo, hi):  # pragma: no cover - compiled
    """Whether ``(px, py)`` lies inside the ring ``verts[lo:hi]`` (crossing number)."""
    c = False
    j = hi - 1
    for i in range(lo, hi):
        xi, yi, xj, yj = verts[i, 0], verts[i, 1], verts[j, 0], verts[j, 1]
        if (yi > py) != (yj > py) and px < xi + (py - yi) * (xj - xi) / (yj - yi):
            c = not c
        j = i
    return c


@njit(cache=True)
def _point_dist(px, py, verts, offs, boxes, d):  # pragma: no cover - compiled
    """The distance from ``(px, py)`` to the nearest obstacle polygon (0 inside one), or
    ``d`` if that is farther (obstacles whose box lies farther than ``d`` are skipped)."""
    best = d * d
    for k in range(offs.shape[0] - 1):
        if (
            px < boxes[k, 0] - d
            or px > boxes[k, 2] + d
            or py < boxes[k, 1] - d
            or py > boxes[k, 3] + d
        ):
            continue
        lo, hi = offs[k], offs[k + 1]
        if _inside(px, py, verts, lo, hi):
            return 0.0
        j = hi - 1
        for i in range(lo, hi):
            best = min(best, _seg_dist2(px, py, verts[j, 0], verts[j, 1], verts[i, 0], verts[i, 1]))
            j = i
    return math.sqrt(best)


@njit(cache=True)
def free_cells(verts, offs, boxes, size, n, clearance):  # pragma: no cover - compiled
    """``(n, n)`` int8, ``[j, i]`` for cell ``(i, j)`` of side ``size / n``: 2 where the
    whole cell keeps ``clearance`` from every obstacle (``verts`` rings split by
    ``offs``, bounding boxes ``boxes``) and wall, 1 where only its centre does, 0 else."""
    c = size / n
    reach = clearance + 0.5 * math.sqrt(2.0) * c
    out = np.zeros((n, n), dtype=np.int8)
    for j in range(n):
        y = (j + 0.5) * c
        if y < clearance or y > size - clearance:
            continue
        for i in range(n):
            x = (i + 0.5) * c
            if x < clearance or x > size - clearance:
                continue
            dist = _point_dist(x, y, verts, offs, boxes, reach)
            if dist >= reach and reach <= min(x, y, size - x, size - y):
                out[j, i] = 2
            elif dist >= clearance:
                out[j, i] = 1
    return out


@njit(cache=True)
def _fill(free, least, n, s, label, lab, stack):  # pragma: no cover - compiled
    """Give label ``lab`` to the 4-connected cells ``free >= least`` (flat, ``n x n``)
    around cell ``s``; return how many there are."""
    label[s] = lab
    top, size = 1, 0
    stack[0] = s
    while top:
        top -= 1
        c = stack[top]
        size += 1
        i, j = c % n, c // n
        for d in range(4):
            if d == 0 and i + 1 < n:
                e = c + 1
            elif d == 1 and i > 0:
                e = c - 1
            elif d == 2 and j + 1 < n:
                e = c + n
            elif d == 3 and j > 0:
                e = c - n
            else:
                continue
            if free[e] >= least and label[e] < 0:
                label[e] = lab
                stack[top] = e
                top += 1
    return size


@njit(cache=True)
def largest_component(free):  # pragma: no cover - compiled
    """The flat indices (ascending) of the largest 4-connected component of the cells
    ``free == 2`` of ``free`` ``(n, n)`` (the first found among equals), and the number
    of cells of the component of cells ``free >= 1`` holding it (an estimate of the
    area of the free space's component, in cells)."""
    n = free.shape[0]
    flat = free.ravel()
    label = np.full(n * n, -1, dtype=np.int64)
    stack = np.empty(n * n, dtype=np.int64)
    best_start, best_size, best_label = -1, 0, -1
    lab = 0
    for s in range(n * n):
        if flat[s] == 2 and label[s] < 0:
            size = _fill(flat, 2, n, s, label, lab, stack)
            if size > best_size:
                best_start, best_size, best_label = s, size, lab
            lab += 1
    out = np.empty(best_size, dtype=np.int64)
    if best_size == 0:
        return out, 0
    k = 0
    for s in range(best_start, n * n):
        if label[s] == best_label:
            out[k] = s
            k += 1
    label[:] = -1
    return out, _fill(flat, 1, n, best_start, label, 0, stack)


@njit(cache=True)
def _square_far(gx, gy, h, verts, offs, boxes, d):  # pragma: no cover - compiled
    """Whether the square of centre ``(gx, gy)`` and half-side ``h`` lies at least ``d``
    from every obstacle polygon, exactly: two polygons are that far apart iff no edge of
    one crosses or touches an edge of the other, neither holds a vertex of the other,
    and every vertex is at least ``d`` from every edge of the other."""
    d2 = d * d
    sq = np.empty((4, 2))
    sq[0, 0], sq[0, 1] = gx - h, gy - h
    sq[1, 0], sq[1, 1] = gx + h, gy - h
    sq[2, 0], sq[2, 1] = gx + h, gy + h
    sq[3, 0], sq[3, 1] = gx - h, gy + h
    for k in range(offs.shape[0] - 1):
        if (
            gx + h < boxes[k, 0] - d
            or gx - h > boxes[k, 2] + d
            or gy + h < boxes[k, 1] - d
            or gy - h > boxes[k, 3] + d
        ):
            continue
        lo, hi = offs[k], offs[k + 1]
        if _inside(gx - h, gy - h, verts, lo, hi):
            return False
        j = hi - 1
        for i in range(lo, hi):
            vx, vy = verts[i, 0], verts[i, 1]
            if abs(vx - gx) <= h and abs(vy - gy) <= h:
                return False
            for a in range(4):
                b = (a + 1) % 4
                if _seg_dist2(vx, vy, sq[a, 0], sq[a, 1], sq[b, 0], sq[b, 1]) < d2:
                    return False
                if _seg_dist2(sq[a, 0], sq[a, 1], verts[j, 0], verts[j, 1], vx, vy) < d2:
                    return False
                if _cross(sq[a, 0], sq[a, 1], sq[b, 0], sq[b, 1], verts[j], verts[i]):
                    return False
            j = i
    return True


@njit(cache=True)
def _cross(ax, ay, bx, by, p, q):  # pragma: no cover - compiled
    """Whether segment ``a b`` and segment ``p q`` meet (touching counts)."""
    d1 = (bx - ax) * (p[1] - ay) - (by - ay) * (p[0] - ax)
    d2 = (bx - ax) * (q[1] - ay) - (by - ay) * (q[0] - ax)
    d3 = (q[0] - p[0]) * (ay - p[1]) - (q[1] - p[1]) * (ax - p[0])
    d4 = (q[0] - p[0]) * (by - p[1]) - (q[1] - p[1]) * (bx - p[0])
    return (d1 * d2 <= 0.0) and (d3 * d4 <= 0.0)


@njit(cache=True)
def _start_ok(x, y, starts, goals, k, t_start):  # pragma: no cover - compiled
    """Whether ``(x, y)`` lies at least ``1 m + ROUND`` from the ``k`` starts placed and
    farther than ``t_start`` from their goal centres in the max-norm."""
    for b in range(k):
        dx, dy = x - starts[b, 0], y - starts[b, 1]
        if dx * dx + dy * dy < (1.0 + ROUND) ** 2:
            return False
        if abs(x - goals[b, 0]) <= t_start and abs(y - goals[b, 1]) <= t_start:
            return False
    return True


@njit(cache=True)
def _goal_ok(x, y, sx, sy, starts, goals, k, min_travel, t_start, t_goal):  # pragma: no cover
    """Whether goal centre ``(x, y)`` lies at least ``min_travel`` from its start
    ``(sx, sy)``, farther than ``t_start`` from it and the ``k`` starts placed and than
    ``t_goal`` from their goal centres, in the max-norm."""
    dx, dy = x - sx, y - sy
    if dx * dx + dy * dy < min_travel * min_travel:
        return False
    if abs(dx) <= t_start and abs(dy) <= t_start:
        return False
    for b in range(k):
        if abs(x - starts[b, 0]) <= t_start and abs(y - starts[b, 1]) <= t_start:
            return False
        if abs(x - goals[b, 0]) <= t_goal and abs(y - goals[b, 1]) <= t_goal:
            return False
    return True


@njit(cache=True)
def _place(
    rng, comp, m, c, n, verts, offs, boxes, d, h, lo, hi, min_travel, t_start, t_goal
):  # pragma: no cover - compiled
    """Starts and goal centres ``(n, 2)`` drawn in the cells ``comp`` (flat indices of an
    ``m x m`` grid of side ``c``), and whether every robot fit."""
    starts = np.zeros((n, 2))
    goals = np.zeros((n, 2))
    nc = comp.shape[0]
    for k in range(n):
        placed = False
        for _attempt in range(ATTEMPTS):
            found = False
            sx, sy = 0.0, 0.0
            for _ in range(N_START):
                e = comp[rng.integers(0, nc)]
                sx = (e % m + rng.random()) * c
                sy = (e // m + rng.random()) * c
                if _start_ok(sx, sy, starts, goals, k, t_start):
                    found = True
                    break
            if not found:
                continue
            for _ in range(N_GOAL):
                e = comp[rng.integers(0, nc)]
                gx = (e % m + rng.random()) * c
                gy = (e // m + rng.random()) * c
                if gx < lo or gx > hi or gy < lo or gy > hi:
                    continue
                if not _goal_ok(gx, gy, sx, sy, starts, goals, k, min_travel, t_start, t_goal):
                    continue
                if _square_far(gx, gy, h, verts, offs, boxes, d):
                    starts[k, 0], starts[k, 1] = sx, sy
                    goals[k, 0], goals[k, 1] = gx, gy
                    placed = True
                    break
            if placed:
                break
        if not placed:
            return starts, goals, False
    return starts, goals, True


def obstacle_arrays(rings: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(verts (V, 2), offs (m + 1,), boxes (m, 4))`` of the obstacles' vertex rings [m]."""
    if not rings:
        return np.zeros((0, 2)), np.zeros(1, dtype=np.int64), np.zeros((0, 4))
    verts = np.ascontiguousarray(np.concatenate(rings), dtype=np.float64)
    offs = np.concatenate([[0], np.cumsum([len(r) for r in rings])]).astype(np.int64)
    boxes = np.array([[*r.min(axis=0), *r.max(axis=0)] for r in rings], dtype=np.float64)
    return verts, offs, boxes


def place(
    rng: np.random.Generator,
    rings: list[np.ndarray],
    n: int,
    size: float,
    clearance: float,
    goal_size: float,
) -> tuple[np.ndarray, np.ndarray] | None:
    """``(starts (n, 2), goal centres (n, 2))`` [m], unrounded, or None when the free
    space's component covers less than half the workspace or a robot does not fit in
    :data:`ATTEMPTS` attempts (the caller then draws new obstacles).

    Args:
        rng: the generator's random stream (advanced by the draws made).
        rings: each obstacle's vertices ``(k, 2)`` [m], in order.
        n: robots; size: workspace side [m]; clearance [m]; goal_size: goal side [m].
    """
    verts, offs, boxes = obstacle_arrays(rings)
    d = clearance + ROUND
    m = max(1, math.ceil(size / CELL))
    c = size / m
    comp, area = largest_component(free_cells(verts, offs, boxes, size, m, d))
    if area * c * c < 0.5 * size * size:
        return None
    h = goal_size / 2
    lo, hi = d + h, size - d - h
    if not lo < hi:
        return None
    min_travel = min(size / 3.0, 4.0) + ROUND
    t_start = h + 0.3 + ROUND
    t_goal = goal_size + 0.1 + ROUND
    args = (verts, offs, boxes, d, h, lo, hi, min_travel, t_start, t_goal)
    starts, goals, ok = _place(rng, comp, m, c, n, *args)
    return (starts, goals) if ok else None


__all__ = ["CELL", "ROUND", "free_cells", "largest_component", "obstacle_arrays", "place"]
