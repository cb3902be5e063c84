"""The one validator of a :class:`~zonoenv.scenario.model.Scenario` (the rules are
listed in :mod:`zonoenv.scenario`): every failure is a
:class:`~zonoenv.errors.ScenarioError` naming the field path and the value, raised
before anything large is built (sizes first, against :mod:`zonoenv.limits`).

A scenario from a file and one built in code both arrive here (the file reader,
:mod:`zonoenv.scenario.toml_read`, checks only the file's tables and keys), so a
bad value gets the same message either way. The scenario is read through its
attributes; this module needs only the classes of its parts.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from typing import NoReturn

import numpy as np
import shapely

from zonoenv import limits
from zonoenv.errors import ScenarioError
from zonoenv.geometry import polygon_problem
from zonoenv.scenario.connectivity import WorkCounter, unreachable_goal
from zonoenv.scenario.obstacle_hits import obstacle_hits, robot_hits
from zonoenv.scenario.parts import (
    AbstractionParams,
    NamedRegion,
    Region,
    RobotDefaults,
    RobotSpec,
)
from zonoenv.scenario.parts import ScenarioFields as Scenario  # (the model calls validate)

_NUMBER = "must be a number"
_FINITE = "must be finite (no NaN or inf)"


def _fail(field_: str, value: object, reason: str) -> NoReturn:
    raise ScenarioError(field_, value, reason)


def _check_number(field_: str, value: object) -> float:
    if not isinstance(value, float):  # the dataclasses turned every real number into a float
        _fail(field_, value, _NUMBER)
    if not math.isfinite(value):
        _fail(field_, value, _FINITE)
    return value


def _check_positive(field_: str, value: object) -> None:
    if not _check_number(field_, value) > 0:
        _fail(field_, value, "must be positive")


def _check_vector(field_: str, value: object, n: int) -> tuple[float, ...]:
    if not isinstance(value, tuple) or len(value) != n:
        _fail(field_, value, f"must be a list of {n} numbers")
    for k, v in enumerate(value):
        _check_number(f"{field_}[{k}]", v)
    return value


def _check_range(field_: str, rng: object, bound: float) -> None:
    lo, hi = _check_vector(field_, rng, 2)
    if not lo < hi:
        _fail(field_, rng, "is empty or inverted (need min < max)")
    if not max(abs(lo), abs(hi)) <= bound:
        _fail(field_, rng, f"must lie within [-{bound:g}, {bound:g}] (zonoenv.limits max_speed)")


def _check_region(field_: str, region: object, bounds: tuple) -> None:
    if not isinstance(region, Region):
        _fail(field_, region, "must be a Region (a box or a polygon)")
    key = f"{field_}.{region.kind}"
    coords = region.coords
    if region.kind == "box":
        x0, x1, y0, y1 = _check_vector(key, coords, 4)
        if not (x0 < x1 and y0 < y1):
            _fail(key, coords, "has crossed or empty bounds (need xmin < xmax, ymin < ymax)")
    elif region.kind == "polygon":
        if not isinstance(coords, tuple) or len(coords) < 3:
            _fail(key, coords, "must be a list of at least 3 [x, y] vertices")
        for k, v in enumerate(coords):
            _check_vector(f"{key}[{k}]", v, 2)
        problem = polygon_problem(coords)
        if problem:
            _fail(key, coords, problem)
    else:
        _fail(field_, region.kind, "must be a box or a polygon")
    (x0, x1), (y0, y1) = bounds  # a box: the region is inside iff its vertices are
    rx0, ry0, rx1, ry1 = region.polygon.bounds
    if not (x0 - 1e-9 <= rx0 and rx1 <= x1 + 1e-9 and y0 - 1e-9 <= ry0 and ry1 <= y1 + 1e-9):
        _fail(key, coords, "lies (partly) outside the workspace")


def validate(s: Scenario) -> None:
    """Raise ScenarioError naming the first field of ``s`` that breaks a rule."""
    if not isinstance(s.name, str) or not s.name:
        _fail("name", s.name, "must be a non-empty string")
    if not isinstance(s.description, str):
        _fail("description", s.description, "must be a string")
    for key in ("name", "description"):
        try:
            getattr(s, key).encode("utf-8")
        except UnicodeEncodeError:
            _fail(key, getattr(s, key), "must be valid Unicode (no lone surrogates)")
    for key in ("tau", "max_time", "sensing_radius"):
        _check_positive(key, getattr(s, key))
    lim = limits.current()
    _validate_time(s.tau, s.max_time, lim)
    b = s.bounds
    if not isinstance(b, tuple) or len(b) != 2:
        _fail("workspace.bounds", b, "must be [[xmin, xmax], [ymin, ymax]]")
    for k, axis in enumerate("xy"):
        lo, hi = _check_vector(f"workspace.bounds[{k}]", b[k], 2)
        if not lo < hi:
            _fail("workspace.bounds", b, f"has crossed {axis} bounds (need {axis}min < {axis}max)")
        if not max(abs(lo), abs(hi)) <= lim.max_extent:
            _fail(
                f"workspace.bounds[{k}]",
                b[k],
                f"must lie within [-{lim.max_extent:g}, {lim.max_extent:g}] m "
                "(zonoenv.limits max_extent)",
            )
    if not s.sensing_radius <= 3 * lim.max_extent:
        _fail(
            "sensing_radius",
            s.sensing_radius,
            f"must be <= {3 * lim.max_extent:g} m (3 x zonoenv.limits max_extent)",
        )
    _validate_sizes(s, lim)
    if not isinstance(s.obstacles, tuple):
        _fail("obstacles", s.obstacles, "must be a list of Regions")
    for i, obs in enumerate(s.obstacles):
        _check_region(f"obstacles[{i}]", obs, s.bounds)
    if s.robot_defaults is not None:
        d = s.robot_defaults
        if not isinstance(d, RobotDefaults):
            _fail("robot_defaults", d, "must be a RobotDefaults or None")
        if d.radius is not None:
            _check_positive("robot_defaults.radius", d.radius)
        for key in ("v_range", "omega_range"):
            if getattr(d, key) is not None:
                _check_range(f"robot_defaults.{key}", getattr(d, key), lim.max_speed)
    if s.abstraction is not None:
        _validate_abstraction(s.abstraction, s.bounds, lim)
    polys = np.array([o.polygon for o in s.obstacles], dtype=object)
    tree = shapely.STRtree(polys)
    if not isinstance(s.regions, tuple):
        _fail("regions", s.regions, "must be a list of NamedRegions")
    for k, nr in enumerate(s.regions):
        if not isinstance(nr, NamedRegion):
            _fail(f"regions[{k}]", nr, "must be a NamedRegion (a name and a box or polygon)")
        _check_region(f"regions[{k}]", nr.region, s.bounds)
    hits = obstacle_hits(s.robots, polys, tree)
    for i, r in enumerate(s.robots):
        _validate_robot(i, r, s, polys, tree, lim, hits)
    _validate_start_overlaps(s)
    if not _REACHABLE_BY_CONSTRUCTION.get():
        _validate_connectivity(s, polys, lim)
    if s.regions or any(r.task is not None for r in s.robots):
        from zonoenv.tasks.check import validate_tasks  # (imports shapely-heavy task code)

        validate_tasks(s)


def _validate_time(tau: float, max_time: float, lim: limits.Limits) -> None:
    """``tau`` and ``max_time`` within :mod:`zonoenv.limits` (no overflow of the step count)."""
    if not tau >= lim.min_tau:
        _fail("tau", tau, f"must be >= {lim.min_tau:g} s (zonoenv.limits min_tau)")
    if not tau <= lim.max_tau:
        _fail("tau", tau, f"must be <= {lim.max_tau:g} s (zonoenv.limits max_tau)")
    steps = max_time / tau
    if not steps <= lim.max_steps:
        _fail(
            "max_time",
            max_time,
            f"gives {steps:.3g} steps of tau = {tau:g} s, more than the limit of "
            f"{lim.max_steps} steps (max_time / tau; zonoenv.limits max_steps)",
        )


def _validate_sizes(s: Scenario, lim: limits.Limits) -> None:
    """Counts of robots and polygon vertices within :mod:`zonoenv.limits`, before any geometry."""
    if not isinstance(s.robots, tuple) or not s.robots:
        _fail("robots", s.robots, "must be a non-empty array of tables")
    check_counts(len(s.robots), _count_vertices(s), lim)


def check_counts(n_robots: int, n_vertices: int, lim: limits.Limits | None = None) -> None:
    """Raise ScenarioError if ``n_robots`` or ``n_vertices`` exceed the limits."""
    lim = lim or limits.current()
    if n_robots > lim.max_robots:
        _fail(
            "robots",
            f"<{n_robots} robots>",
            f"has more than the limit of {lim.max_robots} robots (zonoenv.limits max_robots)",
        )
    if n_vertices > lim.max_vertices:
        _fail(
            "obstacles",
            f"<{n_vertices} vertices>",
            f"obstacles and goals have more than the limit of {lim.max_vertices} vertices "
            "(a box counts 4; zonoenv.limits max_vertices)",
        )


def _count_vertices(s: Scenario) -> int:
    """Vertices of the obstacles (a box counts 4) and of the polygon goals and regions."""
    obstacles = list(s.obstacles) if isinstance(s.obstacles, tuple) else []
    goals = [getattr(r, "goal", None) for r in s.robots]
    regions = s.regions if isinstance(s.regions, tuple) else ()
    goals += [getattr(nr, "region", None) for nr in regions]
    total = 4 * sum(1 for g in obstacles if isinstance(g, Region) and g.kind == "box")
    return total + sum(
        len(g.coords)
        for g in obstacles + goals
        if isinstance(g, Region) and g.kind == "polygon" and isinstance(g.coords, tuple)
    )


def _validate_abstraction(a: object, bounds: tuple, lim: limits.Limits) -> None:
    p = "abstraction"
    if not isinstance(a, AbstractionParams):
        _fail(p, a, "must be an AbstractionParams or None")
    _check_positive(f"{p}.eps", a.eps)
    for key, n in (("state_eta", 3), ("input_eta", 2)):
        value = getattr(a, key)
        _check_vector(f"{p}.{key}", value, n)
        for k, v in enumerate(value):
            if not v > 0:
                _fail(f"{p}.{key}[{k}]", v, "must be positive")
    for key, least in (("horizon", 1), ("zonotopes", 3)):
        value = getattr(a, key)
        if isinstance(value, bool) or not isinstance(value, int):
            _fail(f"{p}.{key}", value, "must be an integer")
        if value < least:
            why = "N >= 1" if key == "horizon" else "M > n = 2"
            _fail(f"{p}.{key}", value, f"must be an integer >= {least} ({why})")
    (x0, x1), (y0, y1) = bounds
    ex, ey, et = a.state_eta
    with np.errstate(over="ignore"):  # a tiny step gives inf cells, refused below
        spans = np.array([x1 - x0, y1 - y0, 2 * math.pi]) / np.array([ex, ey, et])
        cells = float(np.prod(np.ceil(spans)))
    if not cells <= lim.max_grid_cells:
        _fail(
            f"{p}.state_eta",
            a.state_eta,
            f"gives {cells:.3g} grid cells over the workspace, more than the limit of "
            f"{lim.max_grid_cells:.3g} (zonoenv.limits max_grid_cells)",
        )


def _validate_robot(
    i: int,
    r: object,
    s: Scenario,
    polys: np.ndarray,
    tree: shapely.STRtree,
    lim: limits.Limits,
    hits: tuple[np.ndarray, np.ndarray] | None = None,
) -> None:
    p = f"robots[{i}]"
    if not isinstance(r, RobotSpec):
        _fail(p, r, "must be a RobotSpec")
    x, y, _ = _check_vector(f"{p}.start", r.start, 3)
    _check_number(f"{p}.start_time", r.start_time)
    if r.start_time < 0:
        _fail(f"{p}.start_time", r.start_time, "must be >= 0")
    if not r.start_time < s.max_time:
        _fail(
            f"{p}.start_time",
            r.start_time,
            f"must be before max_time = {s.max_time:g} s (the robot would never start)",
        )
    _check_positive(f"{p}.radius", r.radius)
    _check_range(f"{p}.v_range", r.v_range, lim.max_speed)
    _check_range(f"{p}.omega_range", r.omega_range, lim.max_speed)
    if (r.goal is None) == (r.task is None):
        _fail(
            p, "<goal and task>" if r.goal else "<neither>", "must have exactly one of goal or task"
        )
    if r.goal is not None:
        _check_region(f"{p}.goal", r.goal, s.bounds)
        _check_goal_size(p, r)
    rad = r.radius
    (x0, x1), (y0, y1) = s.bounds
    if not (x0 + rad <= x <= x1 - rad and y0 + rad <= y <= y1 - rad):
        _fail(f"{p}.start", r.start, f"puts the robot (radius {rad}) outside the workspace")
    # Exact distance (a buffered disk is a polygon inside the circle): touching is allowed,
    # as it is for the walls and between robots; overlapping is not.
    if hits is not None:
        inside, overlap = bool(hits[0][i]), int(hits[1][i])
    else:
        inside, overlap = robot_hits(r, polys, tree)
    if inside:
        _fail(f"{p}.start", r.start, f"puts the robot (radius {rad}) inside an obstacle")
    if r.goal is None:
        return  # a task: zonoenv.tasks.check validates it
    if overlap >= 0:
        _fail(f"{p}.goal", r.goal.to_toml_value(), f"overlaps obstacles[{overlap}]")


GOAL_FRACTION = 0.01
"""A goal must contain a disk of radius ``GOAL_FRACTION * radius`` (the robot's radius)."""


def _check_goal_size(p: str, r: RobotSpec) -> None:
    """The goal holds a disk of :data:`GOAL_FRACTION` of the robot's radius (1 mm for the
    default 0.1 m): a smaller one asks for the robot's centre to within less than 1 % of
    its size, which no controller of a sampled system can be held to."""
    least = GOAL_FRACTION * r.radius
    if r.goal.kind == "box":
        x0, x1, y0, y1 = r.goal.coords
        inner = min(x1 - x0, y1 - y0) / 2
    else:
        circle = shapely.maximum_inscribed_circle(r.goal.polygon, least / 10)
        inner = float(shapely.length(circle))
    if not inner >= least:
        _fail(
            f"{p}.goal",
            r.goal.to_toml_value(),
            f"is too small: it holds no disk of radius {least:g} m ({GOAL_FRACTION:g} of the "
            f"robot's radius {r.radius:g} m; its largest has radius {inner:.3g} m)",
        )


_PAIR_BUDGET = 1 << 21  # candidate pairs per chunk of the start-overlap query


def _validate_start_overlaps(s: Scenario) -> None:
    """No two start disks overlap; reports the pair ``(i, j)``, ``j < i``, of least ``i``, ``j``.

    An STRtree of the start points answers "which starts lie within ``r_i +
    r_max``" in chunks of robots, so memory stays bounded by the candidate pairs
    of one chunk (never ``n^2``).
    """
    xy = np.array([r.start[:2] for r in s.robots])  # (n, 2) [m]
    rad = np.array([r.radius for r in s.robots])  # (n,) [m]
    n = len(xy)
    points = shapely.points(xy)
    tree = shapely.STRtree(points)
    reach = rad + rad.max()  # (n,) [m] a clash partner of i lies within this
    chunk = max(1, _PAIR_BUDGET // n)
    for lo in range(0, n, chunk):
        hi = min(n, lo + chunk)
        q, j = tree.query(points[lo:hi], predicate="dwithin", distance=reach[lo:hi])
        i = q + lo
        keep = j < i
        i, j = i[keep], j[keep]
        d = np.hypot(xy[i, 0] - xy[j, 0], xy[i, 1] - xy[j, 1])
        clash = d < rad[i] + rad[j]
        if clash.any():
            order = np.lexsort((j[clash], i[clash]))[0]
            a_idx, b_idx = int(i[clash][order]), int(j[clash][order])
            a, b = s.robots[a_idx], s.robots[b_idx]
            _fail(
                f"robots[{a_idx}].start",
                a.start,
                f"overlaps robots[{b_idx}].start {b.start} (distance {d[clash][order]:.3g} m "
                f"< radii {a.radius + b.radius:.3g} m)",
            )


def _validate_connectivity(s: Scenario, polys: np.ndarray, lim: limits.Limits) -> None:
    """Every goal reachable in the free space at its robot's radius, within the work budget
    (:mod:`zonoenv.scenario.connectivity`)."""
    global _LAST_WORK
    counter = WorkCounter(lim.max_validation_work)
    ids = [i for i, r in enumerate(s.robots) if r.goal is not None]  # (tasks: tasks.check)
    robots = [s.robots[i] for i in ids]
    starts = np.array([r.start[:2] for r in robots], dtype=np.float64).reshape(-1, 2)  # [m]
    radii = np.array([r.radius for r in robots], dtype=np.float64)  # (n,) [m]
    goals = [r.goal.polygon for r in robots]
    try:
        j = unreachable_goal(s.workspace, polys, starts, radii, goals, counter) if ids else None
    finally:
        _LAST_WORK = counter.spent
    if j is not None:
        i = ids[j]
        r = s.robots[i]
        _fail(
            f"robots[{i}].goal",
            r.goal.to_toml_value(),
            f"is not connected to the start {r.start[:2]} by free space at the "
            f"robot's radius {r.radius}",
        )


_LAST_WORK: int | None = None

_REACHABLE_BY_CONSTRUCTION: ContextVar[bool] = ContextVar("reachable", default=False)


@contextmanager
def reachable_by_construction() -> Iterator[None]:
    """Scenarios validated inside this block skip the goal-reachability check (only it).

    For a generator whose every goal is joined to its start by a path that keeps at
    least the robot's radius from obstacles and walls *by construction*, and whose tests
    prove it (random_scenario: its grid component, checked by
    ``tests/zonoenv/scenarios/test_random_layout.py`` with shapely and with this very
    check). Every other check runs; a copy made later (``Scenario.replace``) or read back
    from a file is validated in full.
    """
    token = _REACHABLE_BY_CONSTRUCTION.set(True)
    try:
        yield
    finally:
        _REACHABLE_BY_CONSTRUCTION.reset(token)


def last_work() -> int | None:
    """Vertices of work the last goal-reachability check of this process counted
    (for ``benchmarks/validation_cost.py``; None before any)."""
    return _LAST_WORK


__all__ = ["check_counts", "last_work", "reachable_by_construction", "validate"]
