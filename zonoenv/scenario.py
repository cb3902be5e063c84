"""Scenarios: the workspace, its obstacles and the robots' reach-avoid tasks.

A :class:`Scenario` is a frozen dataclass, loaded from TOML by name or path
(:func:`load`), written back by :func:`dump`, and ``load(dump(s)) == s``. Every
scenario is validated when it is built, from a file or in code: a bad one raises
:class:`~zonoenv.errors.ScenarioError` naming the field path and the value.

The file schema (keys exactly these)::

    name = "paper"
    description = "free text"            # optional
    tau = 0.3                            # [s] control period; one env step
    max_time = 120.0                     # [s] episode limit
    sensing_radius = 1.0                 # [m] R

    [workspace]
    bounds = [[0.0, 16.0], [0.0, 10.0]]  # [[xmin, xmax], [ymin, ymax]]

    [[obstacles]]                        # zero or more
    box = [4.0, 6.0, 0.0, 4.0]           # xmin, xmax, ymin, ymax
    [[obstacles]]
    polygon = [[7.0, 1.0], [9.0, 1.0], [8.0, 3.0]]   # simple polygon, concave allowed

    [robot_defaults]                     # optional; every key optional
    radius = 0.1                         # [m]          (default 0.1)
    v_range = [0.0, 1.0]                 # [m/s]        (default [0.0, 1.0])
    omega_range = [-1.5, 1.5]            # [rad/s]      (default [-1.5, 1.5])

    [[robots]]                           # one or more
    start = [1.0, 2.0, 0.0]              # x [m], y [m], theta [rad]
    goal = { box = [14.0, 15.0, 8.0, 9.0] }   # or { polygon = [...] }
    start_time = 0.0                     # [s], optional (0)
    # radius, v_range, omega_range: optional; a robot's own value wins over
    # [robot_defaults], which wins over the defaults above (those of RobotSpec)

    [abstraction]                        # optional: controller parameters
    eps = 0.2
    state_eta = [0.05, 0.05, 0.05]
    input_eta = [0.1, 0.1]
    horizon = 3                          # N
    zonotopes = 64                       # M

A robot has *reached* its goal when its centre lies in the goal region.

Validation, in the cases where a rule had to be chosen:

- every number must be finite, and a bool is not a number;
- sizes and ranges are bounded (:mod:`zonoenv.limits`, overridable): at most
  10,000 robots and 100,000 vertices of obstacles (a box counts 4) and polygon
  goals; files of at most 16 MiB (regular files only, UTF-8); ``1e-6 <= tau <=
  3600`` s; ``max_time / tau <= 1e7`` steps; workspace coordinates within
  ``+-1e4`` m; ``sensing_radius <= 3e4`` m; speeds ``|v|``, ``|omega| <= 1e3``;
  at most ``1e13`` abstraction grid cells;
- a robot may *touch* an obstacle, a wall or another robot's start disk, not overlap it;
- a goal may not overlap an obstacle at all (touching its boundary is fine), and it
  must be reachable: the start and some point of the goal lie in one component of
  the free space at the robot's radius;
- an ``[abstraction]`` table, when present, needs all five keys (they are the
  parameters the scenario was designed with, so none is silently defaulted).

A scenario built in code is validated the same way, with the same messages, and
its numbers and sequences are normalised (ints, numpy values and lists become
floats and tuples) so that it equals, hashes and dumps like the file it writes.
"""

from __future__ import annotations

import hashlib
import math
import numbers
import os
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path
from typing import Any, Literal, NoReturn

import numpy as np
import shapely
from shapely.geometry import Point, Polygon
from shapely.geometry.base import BaseGeometry

from zonoenv import limits
from zonoenv.errors import ScenarioError
from zonoenv.files import read_text
from zonoenv.geometry import box_polygon, free_space, polygon_problem

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

SCENARIO_DIR = Path(__file__).parent / "scenarios"

# --------------------------------------------------------------------------- normalisation
# The dataclasses convert what they are given into one canonical form (floats,
# tuples) so that a scenario built in code with ints, lists or numpy arrays
# equals, hashes and dumps like the same scenario loaded from its file. They never
# raise: anything that does not convert is left as it is, and the validation of
# :class:`Scenario` rejects it with the field's path.


def _num(v: Any) -> Any:
    """A real number (not a bool) as a plain float; anything else unchanged."""
    if isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_)):
        return float(v)
    return v


def _vec(v: Any) -> Any:
    """A sequence of numbers as a tuple of floats; anything else unchanged."""
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, (list, tuple)):
        return tuple(_num(x) for x in v)
    return v


def _mat(v: Any) -> Any:
    """A sequence of sequences of numbers as a tuple of tuples of floats."""
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, (list, tuple)):
        return tuple(_vec(x) for x in v)
    return v


def _int(v: Any) -> Any:
    """A numpy integer as a plain int; anything else unchanged."""
    return int(v) if isinstance(v, np.integer) else v


def _set(obj: object, **values: Any) -> None:
    for k, v in values.items():
        object.__setattr__(obj, k, v)


# --------------------------------------------------------------------------- dataclasses


@dataclass(frozen=True)
class Region:
    """A box or a simple polygon in the plane.

    Attributes:
        kind: ``"box"`` or ``"polygon"``.
        coords: for a box ``(xmin, xmax, ymin, ymax)``; for a polygon a tuple of
            ``(x, y)`` vertices [m].
    """

    kind: Literal["box", "polygon"]
    coords: tuple

    def __post_init__(self) -> None:
        _set(self, coords=_mat(self.coords) if self.kind == "polygon" else _vec(self.coords))

    @staticmethod
    def box(xmin: float, xmax: float, ymin: float, ymax: float) -> Region:
        """A box region ``[xmin, xmax] x [ymin, ymax]``."""
        return Region("box", (float(xmin), float(xmax), float(ymin), float(ymax)))

    @staticmethod
    def from_polygon(vertices: Sequence[Sequence[float]]) -> Region:
        """A polygon region from its vertices ``[(x, y), ...]``."""
        return Region("polygon", tuple((float(x), float(y)) for x, y in vertices))

    @cached_property
    def polygon(self) -> Polygon:
        """The region as a shapely polygon."""
        if self.kind == "box":
            return box_polygon(self.coords)
        return Polygon(self.coords)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """Bounding box ``(xmin, xmax, ymin, ymax)``."""
        x0, y0, x1, y1 = self.polygon.bounds
        return (x0, x1, y0, y1)

    def contains(self, x: float, y: float) -> bool:
        """Whether the point ``(x, y)`` lies in the closed region."""
        if self.kind == "box":
            x0, x1, y0, y1 = self.coords
            return x0 <= x <= x1 and y0 <= y <= y1
        return bool(self.polygon.covers(Point(x, y)))

    def to_toml_value(self) -> dict[str, Any]:
        """The inline-table form used in scenario files."""
        if self.kind == "box":
            return {"box": list(self.coords)}
        return {"polygon": [list(p) for p in self.coords]}


@dataclass(frozen=True)
class RobotDefaults:
    """The ``[robot_defaults]`` table; ``None`` where the file leaves a key out."""

    radius: float | None = None  # [m]
    v_range: tuple[float, float] | None = None  # [m/s]
    omega_range: tuple[float, float] | None = None  # [rad/s]

    def __post_init__(self) -> None:
        _set(
            self,
            radius=_num(self.radius),
            v_range=_vec(self.v_range),
            omega_range=_vec(self.omega_range),
        )


@dataclass(frozen=True)
class RobotSpec:
    """One robot and its reach-avoid task (defaults already resolved).

    Attributes:
        start: ``(x [m], y [m], theta [rad])``.
        goal: the goal region.
        start_time: ``[s]`` when the robot starts to move.
        radius: ``[m]`` of the robot's disk.
        v_range: ``(v_min, v_max)`` [m/s].
        omega_range: ``(omega_min, omega_max)`` [rad/s].
    """

    start: tuple[float, float, float]
    goal: Region
    start_time: float = 0.0
    radius: float = 0.1
    v_range: tuple[float, float] = (0.0, 1.0)
    omega_range: tuple[float, float] = (-1.5, 1.5)

    def __post_init__(self) -> None:
        _set(
            self,
            start=_vec(self.start),
            start_time=_num(self.start_time),
            radius=_num(self.radius),
            v_range=_vec(self.v_range),
            omega_range=_vec(self.omega_range),
        )


@dataclass(frozen=True)
class AbstractionParams:
    """Controller parameters the scenario was designed with (the paper's names in brackets).

    Attributes:
        eps: precision ``[m]`` (epsilon): cell half-width for collision checks and
            obstacle growth.
        state_eta: grid steps ``(x [m], y [m], theta [rad])`` (lambda).
        input_eta: input steps ``(v [m/s], omega [rad/s])`` (theta).
        horizon: prediction horizon in steps (N).
        zonotopes: number of covering zonotopes to start from (M).
    """

    eps: float = 0.2
    state_eta: tuple[float, float, float] = (0.05, 0.05, 0.05)
    input_eta: tuple[float, float] = (0.1, 0.1)
    horizon: int = 3
    zonotopes: int = 64

    def __post_init__(self) -> None:
        _set(
            self,
            eps=_num(self.eps),
            state_eta=_vec(self.state_eta),
            input_eta=_vec(self.input_eta),
            horizon=_int(self.horizon),
            zonotopes=_int(self.zonotopes),
        )


@dataclass(frozen=True)
class Scenario:
    """A multi-robot reach-avoid scenario. Validated on construction.

    Attributes:
        name: short identifier.
        description: free text.
        tau: control period ``[s]``; one env step.
        max_time: episode limit ``[s]``.
        sensing_radius: ``[m]`` R: robots within this distance sense each other.
        bounds: ``((xmin, xmax), (ymin, ymax))`` of the rectangular workspace [m].
        obstacles: obstacle regions.
        robots: the robots.
        robot_defaults: the file's defaults table (kept so that dump round-trips).
        abstraction: optional controller parameters.
    """

    name: str
    tau: float
    max_time: float
    sensing_radius: float
    bounds: tuple[tuple[float, float], tuple[float, float]]
    robots: tuple[RobotSpec, ...]
    obstacles: tuple[Region, ...] = ()
    description: str = ""
    robot_defaults: RobotDefaults | None = None
    abstraction: AbstractionParams | None = None

    def __post_init__(self) -> None:
        seq = (list, tuple)
        _set(
            self,
            tau=_num(self.tau),
            max_time=_num(self.max_time),
            sensing_radius=_num(self.sensing_radius),
            bounds=_mat(self.bounds),
            robots=tuple(self.robots) if isinstance(self.robots, seq) else self.robots,
            obstacles=tuple(self.obstacles) if isinstance(self.obstacles, seq) else self.obstacles,
        )
        _validate(self)

    # -- derived geometry -------------------------------------------------------------

    @property
    def n_robots(self) -> int:
        """Number of robots."""
        return len(self.robots)

    @cached_property
    def workspace(self) -> Polygon:
        """The workspace rectangle."""
        (x0, x1), (y0, y1) = self.bounds
        return shapely.box(x0, y0, x1, y1)

    @cached_property
    def obstacle_union(self) -> BaseGeometry:
        """The union of all obstacles (may be empty)."""
        if not self.obstacles:
            return shapely.GeometryCollection()
        return shapely.union_all([o.polygon for o in self.obstacles])

    def free_space(self, margin: float) -> BaseGeometry:
        """Disk centres of radius ``margin`` [m] clear of the obstacles and the boundary."""
        return free_space(self.workspace, self.obstacle_union, margin)

    def fingerprint(self) -> str:
        """A SHA-256 of the canonical file form, for caches keyed by scenario."""
        return hashlib.sha256(dumps(self).encode()).hexdigest()

    def replace(self, **changes: Any) -> Scenario:
        """A validated copy with some fields changed (``dataclasses.replace``)."""
        return replace(self, **changes)


# --------------------------------------------------------------------------- validation
# The messages of type and shape errors are the parser's own, word for word, so
# that a bad value gives the same error from a file and from code.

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


def _check_region(field_: str, region: object, workspace: Polygon) -> None:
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
    if not workspace.buffer(1e-9, join_style="mitre").covers(region.polygon):
        _fail(key, coords, "lies (partly) outside the workspace")


def _validate(s: Scenario) -> None:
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
    workspace = s.workspace
    if not isinstance(s.obstacles, tuple):
        _fail("obstacles", s.obstacles, "must be a list of Regions")
    for i, obs in enumerate(s.obstacles):
        _check_region(f"obstacles[{i}]", obs, workspace)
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
    obstacles = s.obstacle_union
    tree = shapely.STRtree([o.polygon for o in s.obstacles])
    for i, r in enumerate(s.robots):
        _validate_robot(i, r, s, workspace, obstacles, tree, lim)
    _validate_start_overlaps(s)
    _validate_connectivity(s)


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
    """Vertices of the obstacles (a box counts 4) and of the polygon goals."""
    obstacles = list(s.obstacles) if isinstance(s.obstacles, tuple) else []
    goals = [getattr(r, "goal", None) for r in s.robots]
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
    cells = math.ceil((x1 - x0) / ex) * math.ceil((y1 - y0) / ey) * math.ceil(2 * math.pi / et)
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
    workspace: Polygon,
    obstacles: BaseGeometry,
    tree: shapely.STRtree,
    lim: limits.Limits,
) -> None:
    p = f"robots[{i}]"
    if not isinstance(r, RobotSpec):
        _fail(p, r, "must be a RobotSpec")
    x, y, _ = _check_vector(f"{p}.start", r.start, 3)
    _check_number(f"{p}.start_time", r.start_time)
    if r.start_time < 0:
        _fail(f"{p}.start_time", r.start_time, "must be >= 0")
    _check_positive(f"{p}.radius", r.radius)
    _check_range(f"{p}.v_range", r.v_range, lim.max_speed)
    _check_range(f"{p}.omega_range", r.omega_range, lim.max_speed)
    _check_region(f"{p}.goal", r.goal, workspace)
    rad = r.radius
    (x0, x1), (y0, y1) = s.bounds
    if not (x0 + rad <= x <= x1 - rad and y0 + rad <= y <= y1 - rad):
        _fail(f"{p}.start", r.start, f"puts the robot (radius {rad}) outside the workspace")
    # Exact distance (a buffered disk is a polygon inside the circle): touching is allowed,
    # as it is for the walls and between robots; overlapping is not.
    if not obstacles.is_empty and obstacles.distance(Point(x, y)) < rad:
        _fail(f"{p}.start", r.start, f"puts the robot (radius {rad}) inside an obstacle")
    goal = r.goal.polygon
    for k in sorted(tree.query(goal, predicate="intersects").tolist()):
        if goal.intersection(s.obstacles[k].polygon).area > 1e-12:
            _fail(f"{p}.goal", r.goal.to_toml_value(), f"overlaps obstacles[{k}]")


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


def _validate_connectivity(s: Scenario) -> None:
    components: dict[float, list[BaseGeometry]] = {}
    for i, r in enumerate(s.robots):
        parts = components.get(r.radius)
        if parts is None:
            parts = components[r.radius] = list(shapely.get_parts(s.free_space(r.radius)))
        start = Point(r.start[0], r.start[1])
        comp = next((g for g in parts if g.distance(start) <= 1e-9), None)
        if comp is None or not comp.intersects(r.goal.polygon):
            _fail(
                f"robots[{i}].goal",
                r.goal.to_toml_value(),
                f"is not connected to the start {r.start[:2]} by free space at the "
                f"robot's radius {r.radius}",
            )


# --------------------------------------------------------------------------- parsing

_TOP_KEYS = {
    "name",
    "description",
    "tau",
    "max_time",
    "sensing_radius",
    "workspace",
    "obstacles",
    "robot_defaults",
    "robots",
    "abstraction",
}
_REQUIRED_TOP = ("name", "tau", "max_time", "sensing_radius", "workspace", "robots")
_ROBOT_KEYS = {"start", "goal", "start_time", "radius", "v_range", "omega_range"}
_DEFAULT_KEYS = {"radius", "v_range", "omega_range"}
_ABSTRACTION_KEYS = {"eps", "state_eta", "input_eta", "horizon", "zonotopes"}


class _Parser:
    """Turns the nested dict of a TOML file into dataclasses, naming each bad field."""

    def __init__(self, source: str | None):
        self.source = source

    def fail(self, field_: str, value: object, reason: str) -> None:
        raise ScenarioError(field_, value, reason, source=self.source)

    def table(self, path: str, value: object, allowed: set[str], required: Sequence[str]) -> dict:
        if not isinstance(value, Mapping):
            self.fail(path or "<top>", value, "must be a table")
        unknown = sorted(set(value) - allowed)
        if unknown:
            key = f"{path}.{unknown[0]}" if path else unknown[0]
            self.fail(key, value[unknown[0]], f"unknown key (allowed: {sorted(allowed)})")
        for key in required:
            if key not in value:
                self.fail(f"{path}.{key}" if path else key, None, "missing required key")
        return dict(value)

    def counts(self, n_robots: int, n_vertices: int) -> None:
        try:
            check_counts(n_robots, n_vertices)
        except ScenarioError as err:
            raise ScenarioError(err.field, err.value, err.reason, source=self.source) from None

    def number(self, path: str, value: object) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(path, value, "must be a number")
        out = float(value)  # type: ignore[arg-type]
        if not math.isfinite(out):
            self.fail(path, value, "must be finite (no NaN or inf)")
        return out

    def integer(self, path: str, value: object) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(path, value, "must be an integer")
        return int(value)  # type: ignore[arg-type]

    def vector(self, path: str, value: object, n: int) -> tuple[float, ...]:
        if not isinstance(value, (list, tuple)) or len(value) != n:
            self.fail(path, value, f"must be a list of {n} numbers")
        return tuple(self.number(f"{path}[{k}]", v) for k, v in enumerate(value))  # type: ignore[arg-type]

    def region(self, path: str, value: object) -> Region:
        data = self.table(path, value, {"box", "polygon"}, ())
        if len(data) != 1:
            self.fail(path, value, "must have exactly one of 'box' or 'polygon'")
        if "box" in data:
            return Region("box", self.vector(f"{path}.box", data["box"], 4))
        verts = data["polygon"]
        if not isinstance(verts, (list, tuple)) or len(verts) < 3:
            self.fail(f"{path}.polygon", verts, "must be a list of at least 3 [x, y] vertices")
        pts = tuple(self.vector(f"{path}.polygon[{k}]", v, 2) for k, v in enumerate(verts))
        return Region("polygon", pts)

    def scenario(self, data: object) -> Scenario:
        top = self.table("", data, _TOP_KEYS, _REQUIRED_TOP)
        name = top["name"]
        if not isinstance(name, str) or not name:
            self.fail("name", name, "must be a non-empty string")
        description = top.get("description", "")
        if not isinstance(description, str):
            self.fail("description", description, "must be a string")
        ws = self.table("workspace", top["workspace"], {"bounds"}, ("bounds",))
        b = ws["bounds"]
        if not isinstance(b, (list, tuple)) or len(b) != 2:
            self.fail("workspace.bounds", b, "must be [[xmin, xmax], [ymin, ymax]]")
        bounds = (
            self.vector("workspace.bounds[0]", b[0], 2),
            self.vector("workspace.bounds[1]", b[1], 2),
        )
        obstacles_raw = top.get("obstacles", [])
        if not isinstance(obstacles_raw, list):
            self.fail("obstacles", obstacles_raw, "must be an array of tables")
        self.counts(0, _raw_vertices(obstacles_raw, []))  # before any polygon is built
        obstacles = tuple(self.region(f"obstacles[{i}]", o) for i, o in enumerate(obstacles_raw))
        defaults = None
        if "robot_defaults" in top:
            d = self.table("robot_defaults", top["robot_defaults"], _DEFAULT_KEYS, ())
            defaults = RobotDefaults(
                radius=self.number("robot_defaults.radius", d["radius"]) if "radius" in d else None,
                v_range=self.vector("robot_defaults.v_range", d["v_range"], 2)  # type: ignore[arg-type]
                if "v_range" in d
                else None,
                omega_range=self.vector("robot_defaults.omega_range", d["omega_range"], 2)  # type: ignore[arg-type]
                if "omega_range" in d
                else None,
            )
        robots_raw = top["robots"]
        if not isinstance(robots_raw, list) or not robots_raw:
            self.fail("robots", robots_raw, "must be a non-empty array of tables")
        self.counts(len(robots_raw), _raw_vertices(obstacles_raw, robots_raw))
        robots = tuple(self.robot(i, r, defaults) for i, r in enumerate(robots_raw))
        abstraction = None
        if "abstraction" in top:
            a = self.table("abstraction", top["abstraction"], _ABSTRACTION_KEYS, _ABSTRACTION_KEYS)
            abstraction = AbstractionParams(
                eps=self.number("abstraction.eps", a["eps"]),
                state_eta=self.vector("abstraction.state_eta", a["state_eta"], 3),  # type: ignore[arg-type]
                input_eta=self.vector("abstraction.input_eta", a["input_eta"], 2),  # type: ignore[arg-type]
                horizon=self.integer("abstraction.horizon", a["horizon"]),
                zonotopes=self.integer("abstraction.zonotopes", a["zonotopes"]),
            )
        try:
            return Scenario(
                name=name,
                description=description,
                tau=self.number("tau", top["tau"]),
                max_time=self.number("max_time", top["max_time"]),
                sensing_radius=self.number("sensing_radius", top["sensing_radius"]),
                bounds=bounds,  # type: ignore[arg-type]
                obstacles=obstacles,
                robot_defaults=defaults,
                robots=robots,
                abstraction=abstraction,
            )
        except ScenarioError as err:
            raise ScenarioError(err.field, err.value, err.reason, source=self.source) from None

    def robot(self, i: int, value: object, defaults: RobotDefaults | None) -> RobotSpec:
        p = f"robots[{i}]"
        r = self.table(p, value, _ROBOT_KEYS, ("start", "goal"))
        kwargs: dict[str, Any] = {
            "start": self.vector(f"{p}.start", r["start"], 3),
            "goal": self.region(f"{p}.goal", r["goal"]),
            "start_time": self.number(f"{p}.start_time", r.get("start_time", 0.0)),
        }
        for key in ("radius", "v_range", "omega_range"):
            if key in r:
                raw = r[key]
                kwargs[key] = (
                    self.number(f"{p}.{key}", raw)
                    if key == "radius"
                    else self.vector(f"{p}.{key}", raw, 2)
                )
            elif defaults is not None and getattr(defaults, key) is not None:
                kwargs[key] = getattr(defaults, key)
            # else: RobotSpec's documented default (radius 0.1 m, v [0, 1], omega [-1.5, 1.5])
        return RobotSpec(**kwargs)


def _raw_vertices(obstacles: list, robots: list) -> int:
    """Vertices of a file's obstacles (a box counts 4) and polygon goals, before parsing."""
    goals = [r.get("goal") if isinstance(r, Mapping) else None for r in robots]
    total = 4 * sum(1 for g in obstacles if isinstance(g, Mapping) and "box" in g)
    for g in list(obstacles) + goals:
        if isinstance(g, Mapping) and isinstance(g.get("polygon"), list):
            total += len(g["polygon"])
    return total


_ROBOT_TABLE = re.compile(r"^[ \t]*\[\[[ \t]*robots[ \t]*\]\]", re.MULTILINE)


def from_dict(data: Mapping[str, Any], source: str | None = None) -> Scenario:
    """Build a scenario from the nested dict of a TOML file (see the module docstring)."""
    return _Parser(source).scenario(data)


def loads(text: str, source: str | None = None) -> Scenario:
    """Parse a scenario from TOML text (at most ``max_file_bytes`` of :mod:`zonoenv.limits`)."""
    lim = limits.current()
    if not isinstance(text, str):
        raise ScenarioError("<file>", source, f"must be text (str), got {type(text).__name__}")
    if len(text) > lim.max_file_bytes:
        raise ScenarioError(
            "<file>",
            source,
            f"has {len(text)} characters, more than the limit of {lim.max_file_bytes} "
            "(zonoenv.limits max_file_bytes)",
            source,
        )
    # A cheap count first, so that a file of 10^5 [[robots]] fails before the TOML parse.
    n_tables = sum(1 for _ in _ROBOT_TABLE.finditer(text))
    if n_tables > lim.max_robots:
        raise ScenarioError(
            "robots",
            f"<{n_tables} robots>",
            f"has more than the limit of {lim.max_robots} robots (zonoenv.limits max_robots)",
            source,
        )
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError("<file>", source, f"is not valid TOML ({err})", source) from None
    except RecursionError:
        raise ScenarioError(
            "<file>", source, "is nested too deeply (arrays or tables within each other)", source
        ) from None
    return from_dict(data, source=source)


# --------------------------------------------------------------------------- writing


def to_dict(s: Scenario) -> dict[str, Any]:
    """The nested dict of the scenario's file form (what :func:`dump` writes)."""
    out: dict[str, Any] = {
        "name": s.name,
        "description": s.description,
        "tau": s.tau,
        "max_time": s.max_time,
        "sensing_radius": s.sensing_radius,
        "workspace": {"bounds": [list(b) for b in s.bounds]},
    }
    if s.obstacles:
        out["obstacles"] = [o.to_toml_value() for o in s.obstacles]
    d = s.robot_defaults
    if d is not None:
        out["robot_defaults"] = {
            k: (list(v) if isinstance(v, tuple) else v)
            for k in ("radius", "v_range", "omega_range")
            if (v := getattr(d, k)) is not None
        }
    robots = []
    for r in s.robots:
        entry: dict[str, Any] = {
            "start": list(r.start),
            "goal": r.goal.to_toml_value(),
            "start_time": r.start_time,
        }
        for key in ("radius", "v_range", "omega_range"):
            value = getattr(r, key)
            if d is None or getattr(d, key) != value:
                entry[key] = list(value) if isinstance(value, tuple) else value
        robots.append(entry)
    out["robots"] = robots
    if s.abstraction is not None:
        a = s.abstraction
        out["abstraction"] = {
            "eps": a.eps,
            "state_eta": list(a.state_eta),
            "input_eta": list(a.input_eta),
            "horizon": a.horizon,
            "zonotopes": a.zonotopes,
        }
    return out


_TOML_ESCAPES = {"\\": "\\\\", '"': '\\"', "\n": "\\n", "\t": "\\t", "\r": "\\r"}


def _toml_char(ch: str) -> str:
    """A character of a TOML basic string: control characters (but tab) as ``\\uXXXX``."""
    code = ord(ch)
    return f"\\u{code:04X}" if code < 0x20 or code == 0x7F else ch


def _toml_scalar(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return '"' + "".join(_TOML_ESCAPES.get(ch) or _toml_char(ch) for ch in v) + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_scalar(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_scalar(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dumps(s: Scenario) -> str:
    """The scenario as TOML text; ``loads(dumps(s)) == s``."""
    d = to_dict(s)
    lines = [f"{k} = {_toml_scalar(d[k])}" for k in ("name", "description")]
    lines += [f"{k} = {_toml_scalar(d[k])}" for k in ("tau", "max_time", "sensing_radius")]
    lines += ["", "[workspace]", f"bounds = {_toml_scalar(d['workspace']['bounds'])}"]
    for o in d.get("obstacles", []):
        lines += ["", "[[obstacles]]"] + [f"{k} = {_toml_scalar(v)}" for k, v in o.items()]
    if "robot_defaults" in d:
        lines += ["", "[robot_defaults]"]
        lines += [f"{k} = {_toml_scalar(v)}" for k, v in d["robot_defaults"].items()]
    for r in d["robots"]:
        lines += ["", "[[robots]]"] + [f"{k} = {_toml_scalar(v)}" for k, v in r.items()]
    if "abstraction" in d:
        lines += ["", "[abstraction]"]
        lines += [f"{k} = {_toml_scalar(v)}" for k, v in d["abstraction"].items()]
    return "\n".join(lines) + "\n"


def dump(s: Scenario, path: str | os.PathLike[str]) -> Path:
    """Write the scenario to a TOML file, atomically. Returns the path."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(dumps(s), encoding="utf-8")
    os.replace(tmp, path)
    return path


# --------------------------------------------------------------------------- registry

_GENERATORS: dict[str, Callable[..., Scenario]] = {}


def register_generator(name: str, fn: Callable[..., Scenario]) -> None:
    """Make a scenario generator loadable by name (``load("name", **params)``)."""
    _GENERATORS[name] = fn


def available() -> list[str]:
    """Names that :func:`load` accepts without a path."""
    _ensure_generators()
    files = sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))
    return sorted(set(files) | set(_GENERATORS))


def _ensure_generators() -> None:
    import zonoenv.scenarios  # noqa: F401  (registers the shipped generators once)


def _parse_params(text: str) -> dict[str, Any]:
    params: dict[str, Any] = {}
    for item in filter(None, text.split(",")):
        if "=" not in item:
            raise ScenarioError("<name>", text, f"parameter {item!r} must be key=value")
        k, v = item.split("=", 1)
        try:
            params[k.strip()] = int(v)
        except ValueError:
            try:
                params[k.strip()] = float(v)
            except ValueError:
                params[k.strip()] = v.strip()
    return params


def load(name_or_path: str | os.PathLike[str] | Scenario, **params: Any) -> Scenario:
    """Load a scenario by name, by path, or pass a :class:`Scenario` through.

    Names are the shipped files (``"paper"``, ``"scots_vehicle"``, ...) and the
    generators (``"circle_swap"``, ``"random"``), which take keyword parameters,
    also written inline: ``load("circle_swap:n=4")``.

    Raises:
        ScenarioError: unknown name, unreadable file, or invalid content.
    """
    if isinstance(name_or_path, Scenario):
        if params:
            raise ScenarioError("<params>", params, "cannot apply parameters to a Scenario object")
        return name_or_path
    text = os.fspath(name_or_path)
    path = Path(text)
    if path.suffix == ".toml" or os.sep in text or path.is_file():
        if params:
            raise ScenarioError("<params>", params, "scenario files take no parameters")
        content = read_text(text, limits.current().max_file_bytes)
        return loads(content, source=text)
    name, _, inline = text.partition(":")
    params = {**_parse_params(inline), **params}
    _ensure_generators()
    if name in _GENERATORS:
        try:
            return _GENERATORS[name](**params)
        except ScenarioError:
            raise
        except (TypeError, ValueError) as err:
            raise ScenarioError(
                "<params>", params, f"bad parameters for {name!r} ({err})"
            ) from None
    file = SCENARIO_DIR / f"{name}.toml"
    if file.is_file():
        if params:
            raise ScenarioError("<params>", params, f"scenario {name!r} takes no parameters")
        return loads(read_text(file, limits.current().max_file_bytes), source=str(file))
    raise ScenarioError("<name>", text, f"unknown scenario (available: {available()})")


__all__ = [
    "AbstractionParams",
    "Region",
    "RobotDefaults",
    "RobotSpec",
    "Scenario",
    "available",
    "dump",
    "dumps",
    "from_dict",
    "load",
    "loads",
    "register_generator",
    "to_dict",
]
