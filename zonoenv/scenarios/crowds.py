"""Scenario families in open space: packed starts and staggered head-on starts.

Like :mod:`zonoenv.scenarios.families` (same arguments, same promises, checked by
:mod:`zonoenv.scenarios.layout`), but without walls: what makes them hard is
how the robots start, not the map.
"""

from __future__ import annotations

import math

import numpy as np
import shapely

from zonoenv.scenario.model import Scenario
from zonoenv.scenarios.generators import _RADIUS, _check_real
from zonoenv.scenarios.layout import (
    CLEARANCE,
    ROOM_PITCH,
    SENSING_RADIUS,
    Layout,
    common_args,
    generate,
    goal_size_arg,
    lattice,
    to_scenario,
)


def packed(
    n_robots: int = 6,
    size: float | None = None,
    seed: int = 0,
    spacing: float = 0.21,
    goal_size: float = 0.6,
    sensing_radius: float = SENSING_RADIUS,
) -> Scenario:
    """Robots packed on a square lattice ``spacing`` apart in open space, goals spread out.

    At the default 0.21 m (radius 0.1 m) the robots are far closer together than
    the abstraction's resolution (eps-boxes of 0.4 m): they have to move apart
    before any cell test can tell them apart. The cluster sits at a random place;
    the goals are random slots of a 1.5 m lattice at least 1.5 m from the cluster.

    Args:
        n_robots: number of robots.
        size: side of the square workspace [m] (``>= 4``); default
            ``max(10, 1.5 ceil(sqrt(2 n_robots)) + 2)``.
        seed: random seed (``>= 0``).
        spacing: distance between neighbouring robot centres [m] (``>= 0.201``).
        goal_size: side of the square goals [m] (``<= 0.6``).
        sensing_radius: R [m].
    """
    fn = "packed"
    if size is None and isinstance(n_robots, int) and n_robots >= 1:
        size = max(10.0, ROOM_PITCH * math.ceil(math.sqrt(2 * n_robots)) + 2.0)
    n_robots, size, seed = common_args(fn, n_robots, size, seed, 4.0)
    spacing = _check_real(fn, "spacing", spacing, 2 * _RADIUS + 0.001, strict=False)
    goal_size = goal_size_arg(fn, goal_size)
    sensing_radius = _check_real(fn, "sensing_radius", sensing_radius, 0.0)
    cols = math.ceil(math.sqrt(n_robots))
    rows = math.ceil(n_robots / cols)
    w, h = (cols - 1) * spacing, (rows - 1) * spacing
    lo = CLEARANCE + 0.1
    if max(w, h) > size - 2 * lo:
        raise ValueError(f"{fn}: the cluster does not fit in size {size!r} m; use a larger size")
    offsets = np.array([(i % cols * spacing, i // cols * spacing) for i in range(n_robots)])
    slots = lattice(shapely.box(lo, lo, size - lo, size - lo), ROOM_PITCH)

    def draw(rng: np.random.Generator) -> Layout | None:
        corner = rng.uniform([lo, lo], [size - lo - w, size - lo - h])
        starts = corner + offsets
        cluster = shapely.box(corner[0], corner[1], corner[0] + w, corner[1] + h)
        far = shapely.distance(cluster, shapely.points(slots)) >= 1.5
        pool = slots[far]
        if len(pool) < n_robots:
            return None
        goals = pool[rng.permutation(len(pool))[:n_robots]]
        theta = rng.uniform(-math.pi, math.pi, n_robots)
        return Layout((size, size), [], np.column_stack([starts, theta]), goals)

    layout = generate(fn, seed, draw, goal_size, "use a larger size or fewer robots")
    return to_scenario(
        layout,
        name=f"packed_{n_robots}r_{size:g}m_s{seed}",
        description=f"{n_robots} robots packed {spacing:g} m apart in open space spread out to "
        f"their goals (packed(n_robots={n_robots}, size={size:g}, seed={seed})).",
        goal_size=goal_size,
        sensing_radius=sensing_radius,
        max_time=max(60.0, 3.0 * size + 2.0 * n_robots),
    )


def staggered(
    n_robots: int = 6,
    size: float | None = None,
    seed: int = 0,
    stagger: float = 0.6,
    goal_size: float = 0.6,
    sensing_radius: float = SENSING_RADIUS,
) -> Scenario:
    """Head-on pairs in parallel lanes that start one after another.

    Lane ``j`` holds two robots facing each other (a lone one for an odd count),
    each going to a goal just behind the other's start; the lanes run along x or
    along y (by the seed). Start times are ``0, stagger, 2 stagger, ...`` in a
    random order, so pairs meet at different places and moments.

    Args:
        n_robots: number of robots (``>= 2``).
        size: side of the square workspace [m] (``>= 6``); default
            ``max(10, 1.5 ceil(n_robots / 2) + 2)``.
        seed: random seed (``>= 0``).
        stagger: [s] between consecutive start times (``>= 0``).
        goal_size: side of the square goals [m] (``<= 0.6``).
        sensing_radius: R [m].
    """
    fn = "staggered"
    lanes = math.ceil(n_robots / 2) if isinstance(n_robots, int) and n_robots >= 1 else 1
    if size is None:
        size = max(10.0, ROOM_PITCH * lanes + 2.0)
    n_robots, size, seed = common_args(fn, n_robots, size, seed, 6.0)
    if n_robots < 2:
        raise ValueError(f"{fn}: n_robots must be an integer >= 2, got {n_robots!r}")
    stagger = _check_real(fn, "stagger", stagger, 0.0, strict=False)
    goal_size = goal_size_arg(fn, goal_size)
    sensing_radius = _check_real(fn, "sensing_radius", sensing_radius, 0.0)
    pitch = (size - 2.0) / lanes
    if pitch < 0.9:
        raise ValueError(
            f"{fn}: {lanes} lanes do not fit in size {size!r} m (need {0.9 * lanes + 2:g} m)"
        )

    def draw(rng: np.random.Generator) -> Layout:
        lane = np.arange(n_robots) // 2
        east = np.arange(n_robots) % 2 == 0
        y = 1.0 + (lane + 0.5) * pitch
        x = np.where(
            east, 1.6 + rng.uniform(0, 0.4, n_robots), size - 1.6 - rng.uniform(0, 0.4, n_robots)
        )
        theta = np.where(east, 0.0, math.pi) + rng.uniform(-0.05, 0.05, n_robots)
        starts = np.column_stack([x, y + rng.uniform(-0.05, 0.05, n_robots), theta])
        goals = np.column_stack([np.where(east, size - 0.75, 0.75), y])
        if rng.random() < 0.5:  # lanes along y instead
            starts = np.column_stack([starts[:, 1], starts[:, 0], math.pi / 2 - starts[:, 2]])
            goals = goals[:, ::-1]
        times = rng.permutation(n_robots) * stagger
        return Layout((size, size), [], starts, goals, times)

    layout = generate(fn, seed, draw, goal_size, "use a larger size or fewer robots")
    return to_scenario(
        layout,
        name=f"staggered_{n_robots}r_{size:g}m_s{seed}",
        description=f"{n_robots} robots in head-on pairs in parallel lanes, starting "
        f"{stagger:g} s apart (staggered(n_robots={n_robots}, size={size:g}, seed={seed})).",
        goal_size=goal_size,
        sensing_radius=sensing_radius,
        max_time=max(60.0, 4.0 * size + 2.0 * n_robots * stagger),
    )
