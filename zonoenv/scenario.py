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
    radius = 0.1                         # [m]
    v_range = [0.0, 1.0]                 # [m/s]
    omega_range = [-1.5, 1.5]            # [rad/s]

    [[robots]]                           # one or more
    start = [1.0, 2.0, 0.0]              # x [m], y [m], theta [rad]
    goal = { box = [14.0, 15.0, 8.0, 9.0] }   # or { polygon = [...] }
    start_time = 0.0                     # [s], optional (0)
    # radius, v_range, omega_range override the defaults

    [abstraction]                        # optional: controller parameters
    eps = 0.2
    state_eta = [0.05, 0.05, 0.05]
    input_eta = [0.1, 0.1]
    horizon = 3                          # N
    zonotopes = 64                       # M

A robot has *reached* its goal when its centre lies in the goal region.
"""

from __future__ import annotations

import hashlib
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path
from typing import Any, Literal

import shapely
from shapely.geometry import Point, Polygon
from shapely.geometry.base import BaseGeometry

from zonoenv.errors import ScenarioError
from zonoenv.geometry import box_polygon, free_space, polygon_problem

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

SCENARIO_DIR = Path(__file__).parent / "scenarios"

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


def _fail(field_: str, value: object, reason: str) -> None:
    raise ScenarioError(field_, value, reason)


def _check_finite(field_: str, value: object) -> None:
    flat = _flatten(value)
    if any(not math.isfinite(v) for v in flat):
        _fail(field_, value, "must be finite (no NaN or inf)")


def _flatten(value: object) -> list[float]:
    if isinstance(value, (tuple, list)):
        out: list[float] = []
        for v in value:
            out.extend(_flatten(v))
        return out
    if isinstance(value, Region):
        return _flatten(value.coords)
    return [float(value)]  # type: ignore[arg-type]


def _check_range(field_: str, rng: tuple[float, float], what: str) -> None:
    _check_finite(field_, rng)
    if len(rng) != 2:
        _fail(field_, rng, f"must be [{what}_min, {what}_max]")
    if not rng[0] < rng[1]:
        _fail(field_, rng, "is empty or inverted (need min < max)")


def _check_region(field_: str, region: Region, workspace: Polygon) -> None:
    _check_finite(field_, region)
    if region.kind == "box":
        if len(region.coords) != 4:
            _fail(f"{field_}.box", region.coords, "must be [xmin, xmax, ymin, ymax]")
        x0, x1, y0, y1 = region.coords
        if not (x0 < x1 and y0 < y1):
            _fail(f"{field_}.box", region.coords, "has crossed or empty bounds")
    elif region.kind == "polygon":
        problem = polygon_problem(region.coords)
        if problem:
            _fail(f"{field_}.polygon", region.coords, problem)
    else:
        _fail(field_, region.kind, "must be a box or a polygon")
    if not workspace.buffer(1e-9).covers(region.polygon):
        key = f"{field_}.{region.kind}"
        _fail(key, region.coords, "lies (partly) outside the workspace")


def _validate(s: Scenario) -> None:
    if not isinstance(s.name, str) or not s.name:
        _fail("name", s.name, "must be a non-empty string")
    if not isinstance(s.description, str):
        _fail("description", s.description, "must be a string")
    for key in ("tau", "max_time", "sensing_radius"):
        value = getattr(s, key)
        _check_finite(key, value)
        if not value > 0:
            _fail(key, value, "must be positive")
    if len(s.bounds) != 2 or any(len(b) != 2 for b in s.bounds):
        _fail("workspace.bounds", s.bounds, "must be [[xmin, xmax], [ymin, ymax]]")
    _check_finite("workspace.bounds", s.bounds)
    for axis, (lo, hi) in zip("xy", s.bounds, strict=True):
        if not lo < hi:
            _fail("workspace.bounds", s.bounds, f"has crossed {axis} bounds (need min < max)")
    workspace = s.workspace
    for i, obs in enumerate(s.obstacles):
        _check_region(f"obstacles[{i}]", obs, workspace)
    if s.robot_defaults is not None:
        d = s.robot_defaults
        if d.radius is not None:
            _check_finite("robot_defaults.radius", d.radius)
            if not d.radius > 0:
                _fail("robot_defaults.radius", d.radius, "must be positive")
        if d.v_range is not None:
            _check_range("robot_defaults.v_range", d.v_range, "v")
        if d.omega_range is not None:
            _check_range("robot_defaults.omega_range", d.omega_range, "omega")
    if s.abstraction is not None:
        _validate_abstraction(s.abstraction)
    if len(s.robots) == 0:
        _fail("robots", [], "needs at least one robot")
    obstacles = s.obstacle_union
    for i, r in enumerate(s.robots):
        _validate_robot(i, r, s, workspace, obstacles)
    _validate_start_overlaps(s)
    _validate_connectivity(s)


def _validate_abstraction(a: AbstractionParams) -> None:
    p = "abstraction"
    _check_finite(f"{p}.eps", a.eps)
    if not a.eps > 0:
        _fail(f"{p}.eps", a.eps, "must be positive")
    if len(a.state_eta) != 3:
        _fail(f"{p}.state_eta", a.state_eta, "must be [eta_x, eta_y, eta_theta]")
    if len(a.input_eta) != 2:
        _fail(f"{p}.input_eta", a.input_eta, "must be [eta_v, eta_omega]")
    for key in ("state_eta", "input_eta"):
        value = getattr(a, key)
        _check_finite(f"{p}.{key}", value)
        if not all(v > 0 for v in value):
            _fail(f"{p}.{key}", value, "must be positive")
    if isinstance(a.horizon, bool) or not isinstance(a.horizon, int) or a.horizon < 1:
        _fail(f"{p}.horizon", a.horizon, "must be an integer >= 1")
    if isinstance(a.zonotopes, bool) or not isinstance(a.zonotopes, int) or a.zonotopes < 3:
        _fail(f"{p}.zonotopes", a.zonotopes, "must be an integer > 2 (M > n1 = 2)")


def _validate_robot(
    i: int, r: RobotSpec, s: Scenario, workspace: Polygon, obstacles: BaseGeometry
) -> None:
    p = f"robots[{i}]"
    if len(r.start) != 3:
        _fail(f"{p}.start", r.start, "must be [x, y, theta]")
    _check_finite(f"{p}.start", r.start)
    _check_finite(f"{p}.start_time", r.start_time)
    if r.start_time < 0:
        _fail(f"{p}.start_time", r.start_time, "must be >= 0")
    _check_finite(f"{p}.radius", r.radius)
    if not r.radius > 0:
        _fail(f"{p}.radius", r.radius, "must be positive")
    _check_range(f"{p}.v_range", r.v_range, "v")
    _check_range(f"{p}.omega_range", r.omega_range, "omega")
    _check_region(f"{p}.goal", r.goal, workspace)
    x, y = r.start[0], r.start[1]
    (x0, x1), (y0, y1) = s.bounds
    if not (x0 + r.radius <= x <= x1 - r.radius and y0 + r.radius <= y <= y1 - r.radius):
        _fail(f"{p}.start", r.start, f"puts the robot (radius {r.radius}) outside the workspace")
    disk = Point(x, y).buffer(r.radius, quad_segs=16)
    if not obstacles.is_empty and disk.intersects(obstacles):
        _fail(f"{p}.start", r.start, f"puts the robot (radius {r.radius}) inside an obstacle")
    for k, obs in enumerate(s.obstacles):
        inter = r.goal.polygon.intersection(obs.polygon)
        if inter.area > 1e-12:
            _fail(f"{p}.goal", r.goal.to_toml_value(), f"overlaps obstacles[{k}]")


def _validate_start_overlaps(s: Scenario) -> None:
    for i, a in enumerate(s.robots):
        for j in range(i):
            b = s.robots[j]
            d = math.hypot(a.start[0] - b.start[0], a.start[1] - b.start[1])
            if d < a.radius + b.radius:
                _fail(
                    f"robots[{i}].start",
                    a.start,
                    f"overlaps robots[{j}].start {b.start} (distance {d:.3g} m "
                    f"< radii {a.radius + b.radius:.3g} m)",
                )


def _validate_connectivity(s: Scenario) -> None:
    cache: dict[float, BaseGeometry] = {}
    for i, r in enumerate(s.robots):
        free = cache.get(r.radius)
        if free is None:
            free = cache[r.radius] = s.free_space(r.radius)
        start = Point(r.start[0], r.start[1])
        parts = shapely.get_parts(free)
        comp = next((g for g in parts if g.buffer(1e-9).covers(start)), None)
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
            else:
                self.fail(f"{p}.{key}", None, "missing (and no [robot_defaults] value)")
        return RobotSpec(**kwargs)


def from_dict(data: Mapping[str, Any], source: str | None = None) -> Scenario:
    """Build a scenario from the nested dict of a TOML file (see the module docstring)."""
    return _Parser(source).scenario(data)


def loads(text: str, source: str | None = None) -> Scenario:
    """Parse a scenario from TOML text."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError("<file>", source, f"is not valid TOML ({err})", source) from None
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


def _toml_scalar(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        escaped = (
            v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\t", "\\t")
        )
        return f'"{escaped}"'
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
    tmp.write_text(dumps(s))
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
    if not _GENERATORS:
        import zonoenv.scenarios  # noqa: F401  (registers the generators)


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
        try:
            content = path.read_text()
        except OSError as err:
            raise ScenarioError("<file>", text, f"cannot be read ({err.strerror})") from None
        return loads(content, source=text)
    name, _, inline = text.partition(":")
    params = {**_parse_params(inline), **params}
    _ensure_generators()
    if name in _GENERATORS:
        try:
            return _GENERATORS[name](**params)
        except TypeError as err:
            raise ScenarioError(
                "<params>", params, f"bad parameters for {name!r} ({err})"
            ) from None
    file = SCENARIO_DIR / f"{name}.toml"
    if file.is_file():
        if params:
            raise ScenarioError("<params>", params, f"scenario {name!r} takes no parameters")
        return loads(file.read_text(), source=str(file))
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
