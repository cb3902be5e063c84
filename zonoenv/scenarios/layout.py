"""What every scenario family shares: slots, the validity check, and the scenario it returns.

A family (:mod:`zonoenv.scenarios.families`) draws a :class:`Layout` (obstacles,
start poses, goal centres, start times) from its seeded generator; :func:`generate`
checks it with :func:`layout_problem` and redraws until it passes, then
:func:`to_scenario` turns it into an ordinary validated
:class:`~zonoenv.scenario.Scenario` with the abstraction controller's parameters.

The check is stricter than the scenario validator's, because a family promises
maps that the abstraction controller can drive, not only maps the env accepts:

* start disks (radius 0.1 m) inside the workspace, pairwise disjoint, clear of
  every obstacle;
* goal boxes inside the workspace, pairwise disjoint, meeting no obstacle and no
  start disk;
* every goal reachable from its start through the free space at the controller's
  margin (radius + eps = 0.3 m), even with every other robot parked anywhere in
  its goal: the start and part of the goal lie in one component of the workspace
  minus the obstacles and the other goal boxes grown by the radius, eroded by
  that margin (so a robot that arrived never walls another one in).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from zonoenv import limits
from zonoenv.geometry import free_space
from zonoenv.scenario.model import AbstractionParams, Region, RobotSpec, Scenario
from zonoenv.scenarios.generators import _DEFAULTS, _RADIUS, _check_int, _check_real, _robot_kw

EPS = 0.2  # [m] the abstraction's precision in every family (as in paper.toml)
MARGIN = _RADIUS + EPS  # [m] the controller's obstacle growth: reachability is checked at it
CLEARANCE = 0.45  # [m] starts and goal centres keep this from walls and obstacles (as random)
ROOM_PITCH = 1.5  # [m] between start / goal slots (a parked goal leaves room to pass)
SENSING_RADIUS = 1.5  # [m] R, as random, circle_swap and corridor_swap
TAU = 0.3  # [s]
ATTEMPTS = 30  # redraws before a family gives up with a ValueError


@dataclass
class Layout:
    """One draw of a family, before it becomes a scenario.

    Attributes:
        size: ``(width, height)`` of the workspace ``[0, width] x [0, height]`` [m].
        obstacles: obstacle regions.
        starts: ``(n, 3)`` start poses ``(x [m], y [m], theta [rad])``.
        goals: ``(n, 2)`` goal-box centres [m].
        start_times: ``(n,)`` [s]; zeros when left empty.
    """

    size: tuple[float, float]
    obstacles: list[Region]
    starts: np.ndarray
    goals: np.ndarray
    start_times: np.ndarray = field(default_factory=lambda: np.zeros(0))


def rnd(x: float) -> float:
    """A coordinate as written to the scenario (4 decimals, as random_scenario)."""
    return float(round(float(x), 4))


def box(x0: float, x1: float, y0: float, y1: float) -> Region:
    """A box region with rounded coordinates."""
    return Region.box(rnd(x0), rnd(x1), rnd(y0), rnd(y1))


def lattice(area: BaseGeometry, pitch: float = ROOM_PITCH) -> np.ndarray:
    """Points of a square lattice of step ``pitch`` [m] that lie in ``area``, centred on it.

    Returns:
        ``(k, 2)`` points, row by row (y outer, x inner).
    """
    if area.is_empty:
        return np.zeros((0, 2))
    x0, y0, x1, y1 = area.bounds
    nx, ny = int((x1 - x0) / pitch + 1e-9) + 1, int((y1 - y0) / pitch + 1e-9) + 1
    ox = x0 + 0.5 * ((x1 - x0) - (nx - 1) * pitch)
    oy = y0 + 0.5 * ((y1 - y0) - (ny - 1) * pitch)
    gx, gy = np.meshgrid(ox + pitch * np.arange(nx), oy + pitch * np.arange(ny))
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    return pts[shapely.covers(area, shapely.points(pts))]


def slot_area(workspace: BaseGeometry, obstacles: list[Region], clearance: float) -> BaseGeometry:
    """Where a start or a goal centre may go: the free space at ``clearance`` [m].

    The goal box (half-side at most 0.3 m) then keeps ``clearance - 0.3 * sqrt(2)``
    from everything with all its points (>= 0.0257 m at the default clearance).
    """
    union = shapely.union_all([o.polygon for o in obstacles]) if obstacles else None
    return free_space(workspace, union if union is not None else shapely.Polygon(), clearance)


def layout_problem(layout: Layout, goal_size: float) -> str | None:
    """Why a layout breaks a family's promise (see the module docstring), or None."""
    w, h = layout.size
    ws = shapely.box(0.0, 0.0, w, h)
    r = _RADIUS
    starts = np.asarray(layout.starts, dtype=float)
    pts = shapely.points(starts[:, :2])
    disks = shapely.buffer(pts, r)
    union = shapely.union_all([o.polygon for o in layout.obstacles]) if layout.obstacles else None
    if (starts[:, 0] < r).any() or (starts[:, 0] > w - r).any():
        return "a start disk leaves the workspace"
    if (starts[:, 1] < r).any() or (starts[:, 1] > h - r).any():
        return "a start disk leaves the workspace"
    if len(starts) > 1:
        d = np.linalg.norm(starts[:, None, :2] - starts[None, :, :2], axis=2)
        if d[np.triu_indices(len(starts), 1)].min() < 2 * r:
            return "two start disks overlap"
    if union is not None and shapely.distance(union, pts).min() < r:
        return "a start disk meets an obstacle"
    half = goal_size / 2
    goals = shapely.box(*(layout.goals - half).T, *(layout.goals + half).T)
    if not shapely.covers(ws, goals).all():
        return "a goal leaves the workspace"
    tree = shapely.STRtree(goals)
    a, b = tree.query(goals, predicate="intersects")
    if (a != b).any():
        return "two goals meet"
    if len(tree.query(disks, predicate="intersects")[0]):
        return "a goal meets a start disk"
    if union is not None and shapely.intersects(union, goals).any():
        return "a goal meets an obstacle"
    parked = shapely.buffer(goals, r, join_style="mitre")  # a parked robot's disk, anywhere
    for i, (p, g) in enumerate(zip(pts, goals, strict=True)):
        walls = [union] if union is not None else []
        blocked = shapely.union_all([*walls, *np.delete(parked, i)])
        comp = [c for c in shapely.get_parts(free_space(ws, blocked, MARGIN)) if c.covers(p)]
        if not comp or comp[0].intersection(g).area <= 0.0:
            return (
                f"robot {i}'s goal is not reachable at the controller's margin {MARGIN} m "
                "with the other robots parked in their goals"
            )
    return None


def generate(
    family: str,
    seed: int,
    draw: Callable[[np.random.Generator], Layout | None],
    goal_size: float,
    hint: str,
) -> Layout:
    """Draw layouts from ``draw`` (seeded by ``seed``) until one passes :func:`layout_problem`.

    ``draw`` may return None for a draw that does not fit. Raises ValueError
    (naming the family, the seed and the last problem, and ``hint``) after
    :data:`ATTEMPTS` draws.
    """
    rng = np.random.default_rng(seed)
    problem = "the robots do not fit"
    for _ in range(ATTEMPTS):
        layout = draw(rng)
        if layout is None:
            continue
        layout.starts = np.round(np.asarray(layout.starts, dtype=float), 4)
        layout.goals = np.round(np.asarray(layout.goals, dtype=float), 4)
        problem = layout_problem(layout, goal_size) or ""
        if not problem:
            return layout
    raise ValueError(f"{family}: could not place the robots (seed {seed}: {problem}); {hint}")


def to_scenario(
    layout: Layout,
    *,
    name: str,
    description: str,
    goal_size: float,
    sensing_radius: float,
    max_time: float,
    zonotopes: int | None = None,
) -> Scenario:
    """The validated scenario of a layout, with the controller's ``[abstraction]`` table.

    The abstraction is the shipped one (eps 0.2, eta 0.05 m / 0.05 rad, inputs 0.1,
    horizon 3); ``zonotopes`` defaults to random_scenario's rule (about 2.5 m^2 a cell).
    """
    w, h = layout.size
    half = goal_size / 2
    n = len(layout.starts)
    times = layout.start_times if len(layout.start_times) else np.zeros(n)
    robots = tuple(
        RobotSpec(
            start=(rnd(x), rnd(y), rnd(math.remainder(th, 2 * math.pi))),
            goal=box(gx - half, gx + half, gy - half, gy + half),
            start_time=float(round(float(t), 3)),
            **_robot_kw(),
        )
        for (x, y, th), (gx, gy), t in zip(layout.starts, layout.goals, times, strict=True)
    )
    if zonotopes is None:
        zonotopes = max(9, round(w * h / 2.5))
    return Scenario(
        name=name,
        description=description,
        tau=TAU,
        max_time=float(round(max_time, 1)),
        sensing_radius=float(sensing_radius),
        bounds=((0.0, float(w)), (0.0, float(h))),
        obstacles=tuple(layout.obstacles),
        robots=robots,
        robot_defaults=_DEFAULTS,
        abstraction=AbstractionParams(eps=EPS, zonotopes=int(zonotopes)),
    )


def spanning_passages(rng: np.random.Generator, k: int, extra: float) -> set[tuple[int, int]]:
    """Open passages of a random perfect maze on a ``k x k`` grid, plus extra loops.

    A randomised depth-first search opens a spanning tree (every cell reachable);
    then each wall still closed opens with probability ``extra``. Cells are
    numbered ``j * k + i``; a passage is a pair ``(a, b)`` with ``a < b``.
    """
    seen = np.zeros(k * k, dtype=bool)
    stack = [int(rng.integers(k * k))]
    seen[stack[0]] = True
    opened: set[tuple[int, int]] = set()
    while stack:
        c = stack[-1]
        i, j = c % k, c // k
        nbrs = [
            (i + di) + (j + dj) * k
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1))
            if 0 <= i + di < k and 0 <= j + dj < k and not seen[(i + di) + (j + dj) * k]
        ]
        if not nbrs:
            stack.pop()
            continue
        nxt = nbrs[int(rng.integers(len(nbrs)))]
        seen[nxt] = True
        opened.add((min(c, nxt), max(c, nxt)))
        stack.append(nxt)
    for c in range(k * k):
        i, j = c % k, c // k
        for d in ((c + 1) if i + 1 < k else None, (c + k) if j + 1 < k else None):
            if d is not None and (c, d) not in opened and rng.random() < extra:
                opened.add((c, d))
    return opened


def grid_distances(k: int, passages: set[tuple[int, int]], source: int) -> np.ndarray:
    """Breadth-first distances (in cells) from ``source`` over the passages of a ``k x k`` grid."""
    adj: dict[int, list[int]] = {c: [] for c in range(k * k)}
    for a, b in passages:
        adj[a].append(b)
        adj[b].append(a)
    dist = np.full(k * k, -1)
    dist[source] = 0
    frontier = [source]
    while frontier:
        nxt = []
        for c in frontier:
            for d in adj[c]:
                if dist[d] < 0:
                    dist[d] = dist[c] + 1
                    nxt.append(d)
        frontier = nxt
    return dist


def common_args(fn: str, n_robots: object, size: object, seed: object, least_size: float) -> tuple:
    """``(n_robots, size, seed)`` checked; the size rounded down to the 0.1 mm of the file."""
    n = _check_int(fn, "n_robots", n_robots, 1)
    limits.check_generated(fn, "n_robots", n, "max_generated_robots")
    size = _check_real(fn, "size", size, least_size, strict=False)
    limits.check_generated(fn, "size", size, "max_generated_size")
    return n, max(least_size, math.floor(size * 1e4) / 1e4), _check_int(fn, "seed", seed, 0)


def goal_size_arg(fn: str, goal_size: object) -> float:
    g = _check_real(fn, "goal_size", goal_size, 0.0)
    if g > 0.6:  # the slots and the clearance are laid out for goals up to 0.6 m
        raise ValueError(f"{fn}: goal_size must be <= 0.6 m, got {goal_size!r}")
    return g


def grid_walls(k: int, pitch: float, wall: float, size: float, closed: set) -> list:
    """Boxes of the closed walls between the cells of a ``k x k`` grid (runs merged)."""
    out = []
    h = wall / 2
    for vertical in (True, False):
        for line in range(1, k):
            run = None
            for t in range(k + 1):
                if t < k:
                    a, b = (
                        (line - 1 + t * k, line + t * k)
                        if vertical
                        else (t + (line - 1) * k, t + line * k)
                    )
                shut = t < k and (a, b) in closed
                if shut and run is None:
                    run = t
                if not shut and run is not None:
                    lo, hi = max(0.0, run * pitch - h), min(size, t * pitch + h)
                    c = line * pitch
                    out.append(box(c - h, c + h, lo, hi) if vertical else box(lo, hi, c - h, c + h))
                    run = None
    return out


def all_walls(k: int) -> set[tuple[int, int]]:
    walls = set()
    for c in range(k * k):
        if c % k + 1 < k:
            walls.add((c, c + 1))
        if c // k + 1 < k:
            walls.add((c, c + k))
    return walls


def room_slots(x0: float, x1: float, y0: float, y1: float) -> np.ndarray:
    """Slots of a room ``[x0, x1] x [y0, y1]`` with walls all round, at the clearance."""
    c = CLEARANCE + 0.1
    return lattice(shapely.box(x0 + c, y0 + c, x1 - c, y1 - c), ROOM_PITCH)


def assign_rooms(
    rng: np.random.Generator,
    rooms: list[np.ndarray],
    n: int,
    start_rooms: list[int] | None = None,
    mouths: list[tuple[float, float]] | None = None,
) -> tuple[list, list] | None:
    """Start and goal slots, each robot from one room to a different one; None if full.

    With ``mouths`` (one point [m] per room: where its passage opens), the goals
    take the room's slots farthest from the mouth (ties in random order) and the
    starts random slots of those left: a robot parked in its goal then stands deep
    in the room, out of the way of the robots still to pass through the mouth.
    Without, slots are drawn at random.
    """
    order = [rng.permutation(len(s)) for s in rooms]
    used = [0] * len(rooms)
    pairs = []
    for i in range(n):
        a = start_rooms[i] if start_rooms is not None else int(rng.integers(len(rooms)))
        others = [r for r in range(len(rooms)) if r != a and used[r] < len(rooms[r])]
        if used[a] >= len(rooms[a]) or not others:
            return None
        b = others[int(rng.integers(len(others)))]
        pairs.append((a, b))
        used[a] += 1
        used[b] += 1
    if mouths is None:
        taken = [0] * len(rooms)
        starts, goals = [], []
        for a, b in pairs:
            for r, out in ((a, starts), (b, goals)):
                out.append(rooms[r][order[r][taken[r]]])
                taken[r] += 1
        return starts, goals
    goal_slots, start_slots = [], []
    for r, (s, m) in enumerate(zip(rooms, mouths, strict=True)):
        d = np.hypot(s[order[r], 0] - m[0], s[order[r], 1] - m[1])
        deep = order[r][np.argsort(-np.round(d, 6), kind="stable")]  # farthest first
        k = sum(b == r for _, b in pairs)
        goal_slots.append(list(deep[:k]))
        start_slots.append(list(rng.permutation(deep[k:])))
    starts = [rooms[a][start_slots[a].pop()] for a, _ in pairs]
    goals = [rooms[b][goal_slots[b].pop(0)] for _, b in pairs]
    return starts, goals


def xxyy(bounds: tuple) -> tuple[float, float, float, float]:
    x0, y0, x1, y1 = bounds
    return (x0, x1, y0, y1)


def polygon_region(p: shapely.Polygon) -> Region:
    if len(p.interiors):  # pragma: no cover - the free space always reaches the boundary
        raise ValueError("junction: an obstacle with a hole")
    coords = shapely.simplify(p, 0.0).exterior.coords[:-1]
    return Region.from_polygon([(rnd(x), rnd(y)) for x, y in coords])
