"""Scenario files: parsing TOML into a :class:`~zonoenv.scenario_model.Scenario`
(:func:`loads`, :func:`from_dict`) and writing it back (:func:`dumps`, :func:`dump`);
``loads(dumps(s)) == s``. The schema is in :mod:`zonoenv.scenario`.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from zonoenv import limits
from zonoenv.errors import ScenarioError
from zonoenv.scenario_checks import check_counts
from zonoenv.scenario_model import AbstractionParams, Region, RobotDefaults, RobotSpec, Scenario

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


__all__ = ["dump", "dumps", "from_dict", "loads", "to_dict"]
