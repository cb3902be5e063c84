"""Scenario generators: parametric families and random layouts.

Both return ordinary validated :class:`~zonoenv.scenario.Scenario` objects and
are loadable by name: ``load("circle_swap", n=4)``, ``load("random:n_robots=10,seed=3")``.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from zonoenv import limits
from zonoenv.scenario.model import Scenario
from zonoenv.scenario.parts import AbstractionParams, Region, RobotDefaults, RobotSpec
from zonoenv.scenario.validate import reachable_by_construction
from zonoenv.scenarios.random_layout import place

_RADIUS = 0.1  # [m] every generated robot's radius
_DEFAULTS = RobotDefaults(radius=_RADIUS, v_range=(0.0, 1.0), omega_range=(-1.5, 1.5))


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
    from each other and from every start, every goal joined to its start by a
    path at ``clearance`` (which the scenario's reachability check at the robot's
    radius then confirms). The component is found on a grid of cells of at most
    0.125 m that keep the clearance with all their points, and covers at least
    half the workspace (otherwise the obstacles are drawn again); see
    :mod:`zonoenv.scenarios.random_layout`. Layouts changed after 0.1.0 (issue 21): the
    generator before drew the same obstacles but other starts and goals.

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
    for _ in range(50):
        obstacles, rings = _random_obstacles(rng, n_obstacles, size)
        placed = place(rng, rings, n_robots, size, clearance, goal_size)
        if placed is not None:
            break
    else:
        raise ValueError(
            f"random_scenario: could not place {n_robots} robots among {n_obstacles} obstacles "
            f"in a {size} m workspace (seed {seed}); use a larger size or fewer robots"
        )
    h = goal_size / 2
    thetas = rng.uniform(-math.pi, math.pi, size=n_robots)
    robots = [
        RobotSpec(
            start=(_r(sx), _r(sy), _r(th)),
            goal=Region.box(_r(gx - h), _r(gx + h), _r(gy - h), _r(gy + h)),
            **_robot_kw(),
        )
        for (sx, sy), (gx, gy), th in zip(*(a.tolist() for a in placed), thetas, strict=True)
    ]
    with reachable_by_construction():  # the grid component joins each start and goal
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
    return s


def _r(x: float) -> float:
    return float(round(x, 4))


_KINDS = ("box", "box", "box", "triangle", "ell")


def _random_obstacles(
    rng: np.random.Generator, n: int, size: float
) -> tuple[list[Region], list[np.ndarray]]:
    """``n`` obstacles, and each one's vertices ``(k, 2)`` [m] as written (rounded).

    Each is a box (3 chances in 5), a triangle or an L of a ``w x h`` bounding box with
    sides uniform in ``[0.4, max(0.6, 0.15 size)]`` m placed uniformly in the workspace:
    a triangle's apex uniform along its top side, an L's arms ``min(w, h)`` times
    ``[0.3, 0.5]`` thick. All draws are made at once, in arrays.
    """
    smax = max(0.6, 0.15 * size)
    kinds = rng.integers(0, len(_KINDS), size=n).tolist()
    u = rng.random((n, 5))
    w = 0.4 + (smax - 0.4) * u[:, 0]
    h = 0.4 + (smax - 0.4) * u[:, 1]
    x0 = (size - w) * u[:, 2]
    y0 = (size - h) * u[:, 3]
    x1, y1 = x0 + w, y0 + h
    apex = x0 + w * u[:, 4]
    t = np.minimum(w, h) * (0.3 + 0.2 * u[:, 4])
    out: list[Region] = []
    rings: list[np.ndarray] = []
    cols = (x0, x1, y0, y1, apex, t)
    for kind, a, b, c, d, e, f in zip(kinds, *(col.tolist() for col in cols), strict=True):
        a, b, c, d = round(a, 4), round(b, 4), round(c, 4), round(d, 4)
        if _KINDS[kind] == "box":
            out.append(Region("box", (a, b, c, d)))
            rings.append(np.array([[a, c], [b, c], [b, d], [a, d]]))
            continue
        if _KINDS[kind] == "triangle":
            pts = ((a, c), (b, c), (round(e, 4), d))
        else:
            xt, yt = round(a + f, 4), round(c + f, 4)
            pts = ((a, c), (b, c), (b, yt), (xt, yt), (xt, d), (a, d))
        out.append(Region("polygon", pts))
        rings.append(np.array(pts))
    return out, rings
