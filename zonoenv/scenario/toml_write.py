"""Writing a scenario as TOML: :func:`to_dict`, :func:`dumps`, :func:`dump` (atomic).

``loads(dumps(s)) == s`` (:mod:`zonoenv.scenario.toml_read`); the schema is in
:mod:`zonoenv.scenario`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from zonoenv.fileio import atomic_write
from zonoenv.scenario.parts import ScenarioFields as Scenario  # (the model imports this module)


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
    if s.regions:
        out["regions"] = [nr.to_toml_value() for nr in s.regions]
    d = s.robot_defaults
    if d is not None:
        out["robot_defaults"] = {
            k: (list(v) if isinstance(v, tuple) else v)
            for k in ("radius", "v_range", "omega_range")
            if (v := getattr(d, k)) is not None
        }
    robots = []
    for r in s.robots:
        entry: dict[str, Any] = {"start": list(r.start)}
        if r.goal is not None:
            entry["goal"] = r.goal.to_toml_value()
        else:
            entry["task"] = r.task
        entry["start_time"] = r.start_time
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
    for g in d.get("regions", []):
        lines += ["", "[[regions]]"] + [f"{k} = {_toml_scalar(v)}" for k, v in g.items()]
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
    """Write the scenario to a TOML file (:func:`zonoenv.fileio.atomic_write`); its path."""
    return atomic_write(path, dumps(s))


__all__ = ["dump", "dumps", "to_dict"]
