"""Reading a scenario file: TOML text into a :class:`~zonoenv.scenario.model.Scenario`
(:func:`loads`, :func:`from_dict`); the schema is in :mod:`zonoenv.scenario`.

This module checks only the file's *structure*: tables and arrays of tables where
the schema has them, no unknown key, the required keys present, one of ``box`` or
``polygon`` per region. Every *value* (numbers, vectors, ranges, geometry) goes
as it is into the dataclasses, whose one validator
(:func:`zonoenv.scenario.validate.validate`) gives every message, with the same
field path whether the scenario came from a file or from code.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from typing import Any

from zonoenv import limits
from zonoenv.errors import ScenarioError
from zonoenv.scenario.model import Scenario
from zonoenv.scenario.parts import (
    AbstractionParams,
    NamedRegion,
    Region,
    RobotDefaults,
    RobotSpec,
)
from zonoenv.scenario.validate import check_counts

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib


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
    "regions",
    "abstraction",
}
_REQUIRED_TOP = ("name", "tau", "max_time", "sensing_radius", "workspace", "robots")
_ROBOT_KEYS = {"start", "goal", "task", "start_time", "radius", "v_range", "omega_range"}
_DEFAULT_KEYS = {"radius", "v_range", "omega_range"}
_ABSTRACTION_KEYS = {"eps", "state_eta", "input_eta", "horizon", "zonotopes"}


class _Parser:
    """Turns the nested dict of a TOML file into dataclasses, naming each bad table."""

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

    def array(self, path: str, value: object, non_empty: bool = False) -> list:
        if not isinstance(value, list) or (non_empty and not value):
            what = "a non-empty array of tables" if non_empty else "an array of tables"
            self.fail(path, value, f"must be {what}")
        return value

    def counts(self, n_robots: int, n_vertices: int) -> None:
        try:
            check_counts(n_robots, n_vertices)
        except ScenarioError as err:
            raise ScenarioError(err.field, err.value, err.reason, source=self.source) from None

    def region(self, path: str, value: object) -> Region:
        data = self.table(path, value, {"box", "polygon"}, ())
        if len(data) != 1:
            self.fail(path, value, "must have exactly one of 'box' or 'polygon'")
        kind = "box" if "box" in data else "polygon"
        return Region(kind, data[kind])

    def named_region(self, path: str, value: object) -> NamedRegion:
        data = self.table(path, value, {"name", "box", "polygon"}, ("name",))
        shape = {k: v for k, v in data.items() if k != "name"}
        return NamedRegion(data["name"], self.region(path, shape))

    def scenario(self, data: object) -> Scenario:
        top = self.table("", data, _TOP_KEYS, _REQUIRED_TOP)
        ws = self.table("workspace", top["workspace"], {"bounds"}, ("bounds",))
        obstacles_raw = self.array("obstacles", top.get("obstacles", []))
        regions_raw = self.array("regions", top.get("regions", []))
        self.counts(0, _raw_vertices(obstacles_raw + regions_raw, []))  # before any polygon
        obstacles = tuple(self.region(f"obstacles[{i}]", o) for i, o in enumerate(obstacles_raw))
        regions = tuple(self.named_region(f"regions[{k}]", g) for k, g in enumerate(regions_raw))
        defaults = None
        if "robot_defaults" in top:
            d = self.table("robot_defaults", top["robot_defaults"], _DEFAULT_KEYS, ())
            defaults = RobotDefaults(**d)
        robots_raw = self.array("robots", top["robots"], non_empty=True)
        self.counts(len(robots_raw), _raw_vertices(obstacles_raw + regions_raw, robots_raw))
        robots = tuple(self.robot(i, r, defaults) for i, r in enumerate(robots_raw))
        abstraction = None
        if "abstraction" in top:
            a = self.table("abstraction", top["abstraction"], _ABSTRACTION_KEYS, _ABSTRACTION_KEYS)
            abstraction = AbstractionParams(**a)
        try:
            return Scenario(
                name=top["name"],
                description=top.get("description", ""),
                tau=top["tau"],
                max_time=top["max_time"],
                sensing_radius=top["sensing_radius"],
                bounds=ws["bounds"],
                obstacles=obstacles,
                regions=regions,
                robot_defaults=defaults,
                robots=robots,
                abstraction=abstraction,
            )
        except ScenarioError as err:
            raise ScenarioError(err.field, err.value, err.reason, source=self.source) from None

    def robot(self, i: int, value: object, defaults: RobotDefaults | None) -> RobotSpec:
        p = f"robots[{i}]"
        r = self.table(p, value, _ROBOT_KEYS, ("start",))
        if "goal" not in r and "task" not in r:
            self.fail(f"{p}.goal", None, "missing required key (or a 'task' formula instead)")
        if "goal" in r and "task" in r:
            self.fail(p, value, "must have exactly one of 'goal' (a region) or 'task' (a formula)")
        kwargs: dict[str, Any] = {
            "start": r["start"],
            "goal": self.region(f"{p}.goal", r["goal"]) if "goal" in r else None,
            "task": r.get("task"),
            "start_time": r.get("start_time", 0.0),
        }
        for key in ("radius", "v_range", "omega_range"):
            if key in r:
                kwargs[key] = r[key]
            elif defaults is not None and getattr(defaults, key) is not None:
                kwargs[key] = getattr(defaults, key)
            # else: RobotSpec's documented default (radius 0.1 m, v [0, 1], omega [-1.5, 1.5])
        return RobotSpec(**kwargs)


def _raw_vertices(obstacles: list, robots: list) -> int:
    """Vertices of a file's obstacles and regions (a box counts 4) and polygon goals, before
    parsing."""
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


__all__ = ["from_dict", "loads"]
