"""Scenario generators: parametric families and random layouts.

Both return ordinary validated :class:`~zonoenv.scenario.Scenario` objects and
are loadable by name: ``load("circle_swap", n=4)``, ``load("random:n_robots=10,seed=3")``.
"""

from __future__ import annotations

import math
import numbers

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from zonoenv import limits
from zonoenv.scenario.model import Scenario
from zonoenv.scenario.parts import AbstractionParams, Region, RobotDefaults, RobotSpec
from zonoenv.scenarios.placement import place_robots

_RADIUS = 0.1  # [m] every generated robot's radius
_DEFAULTS = RobotDefaults(radius=_RADIUS, v_range=(0.0, 1.0), omega_range=(-1.5, 1.5))
_QUAD_SEGS = 16
# A buffer is a polygon whose vertices lie on the circle, so it falls short of the
# true distance between its vertices; growing the radius by this factor makes the
# polygon enclose the circle, and "outside the buffer" then means "at least that far".
_CIRCUMSCRIBE = 1.0 / math.cos(math.pi / (4 * _QUAD_SEGS))


def _check_int(fn: str, name: str, value: object, least: int) -> int:
    if (
        isinstance(value, (bool, np.bool_))
        or not isinstance(value, (int, np.integer))
        or value < least
    ):
        raise ValueError(f"{fn}: {name} must be an integer >= {least}, got {value!r}")
    return int(value)


def _check_real(fn: str, name: str, value: object, least: float, strict: bool = True) -> float:
    ok = isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))
    if ok:
        v = float(value)  # type: ignore[arg-type]
        ok = math.isfinite(v) and (v > least if strict else v >= least)
    if not ok:
        bound = f"> {least:g}" if strict else f">= {least:g}"
        raise ValueError(f"{fn}: {name} must be a finite number {bound}, got {value!r}")
    return float(value)  # type: ignore[arg-type]


def circle_swap(
    n: int = 8,
    radius: float = 4.0,
    goal_size: float = 0.6,
    sensing_radius: float = 1.5,
    max_time: float = 90.0,
) -> Scenario:
    """``n`` robots evenly spaced on a circle, each to the antipode, no obstacles.

    Every route passes the centre, so this is the densest conflict there is.

    Args:
        n: number of robots (``>= 2``, and few enough that neighbouring robots
            do not overlap: at most 125 at the default radius).
        radius: circle radius [m]; the workspace is a square with 1.5 m of margin.
        goal_size: side of each square goal region [m] (``<= 3``).
        sensing_radius: R [m].
        max_time: episode limit [s].

    Raises:
        ValueError: for a bad argument; the message names it.
    """
    n = _check_int("circle_swap", "n", n, 2)
    limits.check_generated("circle_swap", "n", n, "max_generated_robots")
    radius = _check_real("circle_swap", "radius", radius, 0.0)
    limits.check_generated("circle_swap", "radius", 2 * radius + 3.0, "max_generated_size")
    goal_size = _check_real("circle_swap", "goal_size", goal_size, 0.0)
    sensing_radius = _check_real("circle_swap", "sensing_radius", sensing_radius, 0.0)
    max_time = _check_real("circle_swap", "max_time", max_time, 0.0)
    if goal_size > 3.0:  # the goal must fit in the 1.5 m margin around the circle
        raise ValueError(f"circle_swap: goal_size must be <= 3 m, got {goal_size!r}")
    need = 2.0 * _RADIUS + 1e-5  # [m] between neighbouring starts (6-decimal rounding)
    if 2.0 * radius < need:
        raise ValueError(f"circle_swap: radius must be >= {need / 2:g} m, got {radius!r}")
    n_max = math.floor(math.pi / math.asin(need / (2.0 * radius)))
    if n > n_max:
        raise ValueError(
            f"circle_swap: n must be at most {n_max} on a circle of radius {radius:g} m "
            f"(neighbouring robots would overlap), got {n!r}"
        )
    half = radius + 1.5
    c = half
    angles = 2.0 * math.pi * np.arange(n) / n
    robots = []
    for a in angles:
        sx, sy = c + radius * math.cos(a), c + radius * math.sin(a)
        gx, gy = c - radius * math.cos(a), c - radius * math.sin(a)
        h = goal_size / 2
        robots.append(
            RobotSpec(
                start=(round(sx, 6), round(sy, 6), round(math.atan2(c - sy, c - sx), 6)),
                goal=Region.box(
                    round(gx - h, 6), round(gx + h, 6), round(gy - h, 6), round(gy + h, 6)
                ),
                **_robot_kw(),
            )
        )
    return Scenario(
        name=f"circle_swap_{n}",
        description=f"{n} robots on a circle of radius {radius} m swap to the antipodes.",
        tau=0.3,
        max_time=float(max_time),
        sensing_radius=float(sensing_radius),
        bounds=((0.0, 2 * half), (0.0, 2 * half)),
        robots=tuple(robots),
        robot_defaults=_DEFAULTS,
        abstraction=AbstractionParams(zonotopes=max(9, round((2 * half) ** 2 / 2.5))),
    )


def _robot_kw() -> dict:
    return {
        "radius": _DEFAULTS.radius,
        "v_range": _DEFAULTS.v_range,
        "omega_range": _DEFAULTS.omega_range,
    }


def random_scenario(
    n_robots: int = 10,
    n_obstacles: int = 8,
    size: float | None = None,
    seed: int = 0,
    clearance: float = 0.45,
    goal_size: float = 0.8,
) -> Scenario:
    """A random, always valid layout: boxes, triangles and L-shaped (concave) obstacles.

    Starts and goals are drawn in one connected component of the free space
    at ``clearance`` from obstacles and walls (enough for the abstraction
    controller's grown obstacles), starts at least 1 m apart, goals disjoint
    from each other and from every start.

    Args:
        n_robots: number of robots (``>= 1``).
        n_obstacles: number of obstacles (``>= 0``).
        size: side of the square workspace [m]; default ``max(10, 4 sqrt(n_robots))``.
        seed: random seed (``>= 0``); the same arguments always give the same scenario.
        clearance: [m] distance kept between starts/goals and obstacles or walls
            (``>= 0.1``, the robots' radius). A goal region keeps it with all its points.
        goal_size: side of the square goal regions [m].

    Raises:
        ValueError: for bad arguments, or if the robots cannot be placed
            (too many for the size); the message says which.
    """
    fn = "random_scenario"
    n_robots = _check_int(fn, "n_robots", n_robots, 1)
    limits.check_generated(fn, "n_robots", n_robots, "max_generated_robots")
    n_obstacles = _check_int(fn, "n_obstacles", n_obstacles, 0)
    limits.check_generated(fn, "n_obstacles", n_obstacles, "max_generated_obstacles")
    if size is None:
        size = round(max(10.0, 4.0 * math.sqrt(n_robots)), 1)
    size = _check_real(fn, "size", size, 4.0, strict=False)
    limits.check_generated(fn, "size", size, "max_generated_size")
    seed = _check_int(fn, "seed", seed, 0)
    clearance = _check_real(fn, "clearance", clearance, _RADIUS, strict=False)
    goal_size = _check_real(fn, "goal_size", goal_size, 0.0)
    rng = np.random.default_rng(seed)
    workspace = shapely.box(0.0, 0.0, size, size)
    for _ in range(50):
        obstacles = _random_obstacles(rng, n_obstacles, size)
        union = shapely.union_all([o.polygon for o in obstacles]) if obstacles else None
        free = workspace.buffer(-clearance, join_style="mitre")
        if union is not None:
            free = free.difference(union.buffer(clearance * _CIRCUMSCRIBE, quad_segs=_QUAD_SEGS))
        parts = sorted(shapely.get_parts(free), key=lambda g: -g.area)
        if parts and parts[0].area >= 0.5 * size * size:
            comp = parts[0]
            goal_area = comp.intersection(_goal_centres(obstacles, size, clearance, goal_size / 2))
            robots = place_robots(rng, comp, goal_area, n_robots, size, goal_size, _robot_kw())
            if robots is not None:
                break
    else:
        raise ValueError(
            f"random_scenario: could not place {n_robots} robots among {n_obstacles} obstacles "
            f"in a {size} m workspace (seed {seed}); use a larger size or fewer robots"
        )
    s = Scenario(
        name=f"random_{n_robots}r_{n_obstacles}o_{size:g}m_s{seed}",
        description=f"random_scenario(n_robots={n_robots}, n_obstacles={n_obstacles}, "
        f"size={size:g}, seed={seed})",
        tau=0.3,
        max_time=float(round(max(60.0, 6.0 * size), 1)),
        sensing_radius=1.5,
        bounds=((0.0, size), (0.0, size)),
        obstacles=tuple(obstacles),
        robots=tuple(robots),
        robot_defaults=_DEFAULTS,
        abstraction=AbstractionParams(zonotopes=max(9, round(size * size / 2.5))),
    )
    if union is not None:  # Scenario.obstacle_union is this very call on the same polygons
        s.__dict__["obstacle_union"] = union  # (its cached_property's slot: not made twice)
    return s


def _r(x: float) -> float:
    return float(round(x, 4))


_KINDS = ("box", "box", "box", "triangle", "ell")


def _random_obstacles(rng: np.random.Generator, n: int, size: float) -> list[Region]:
    out: list[Region] = []
    smax = max(0.6, 0.15 * size)
    while len(out) < n:
        kind = _KINDS[int(rng.integers(0, len(_KINDS)))]  # rng.choice(_KINDS)'s very draw
        w, h = rng.uniform(0.4, smax, size=2)
        x0 = rng.uniform(0.0, size - w)
        y0 = rng.uniform(0.0, size - h)
        if kind == "box":
            out.append(Region.box(_r(x0), _r(x0 + w), _r(y0), _r(y0 + h)))
        elif kind == "triangle":
            pts = [(x0, y0), (x0 + w, y0), (x0 + rng.uniform(0, w), y0 + h)]
            out.append(Region.from_polygon([(_r(a), _r(b)) for a, b in pts]))
        else:
            t = min(w, h) * rng.uniform(0.3, 0.5)
            pts = [
                (x0, y0),
                (x0 + w, y0),
                (x0 + w, y0 + t),
                (x0 + t, y0 + t),
                (x0 + t, y0 + h),
                (x0, y0 + h),
            ]
            out.append(Region.from_polygon([(_r(a), _r(b)) for a, b in pts]))
    return out


def _goal_centres(obstacles: list[Region], size: float, clearance: float, h: float) -> BaseGeometry:
    """Centres of the squares of half-side ``h`` at ``clearance`` from every obstacle and wall.

    That is the workspace shrunk by ``clearance + h`` minus each obstacle grown by
    the square (the convex hull of each convex piece moved to the square's
    corners: an exact Minkowski sum) and then by the clearance disk.
    """
    lo, hi = clearance + h, size - clearance - h
    if not lo < hi:
        return shapely.GeometryCollection()
    area = shapely.box(lo, lo, hi, hi)
    if not obstacles:
        return area
    corners = np.array([[-h, -h], [h, -h], [h, h], [-h, h]])
    pieces = [piece for o in obstacles for piece in o.convex_pieces]
    pts = np.concatenate([(p[:, None] + corners[None]).reshape(-1, 2) for p in pieces])
    which = np.repeat(np.arange(len(pieces)), [4 * len(p) for p in pieces])
    grown = shapely.convex_hull(shapely.multipoints(pts, indices=which))  # one per piece
    blocked = shapely.union_all(grown).buffer(clearance * _CIRCUMSCRIBE, quad_segs=_QUAD_SEGS)
    return area.difference(blocked)
