"""Writing a scenario as TOML: :func:`to_dict`, :func:`dumps`, :func:`dump` (atomic).

``loads(dumps(s)) == s`` (:mod:`zonoenv.scenario.toml_read`); the schema is in
:mod:`zonoenv.scenario`. The TOML text is ``tomli_w``'s (the writer of ``tomllib``'s
format, as ``tomllib`` is its reader); this module only builds the nested dict.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import tomli_w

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


def dumps(s: Scenario) -> str:
    """The scenario as TOML text; ``loads(dumps(s)) == s``.

    ``tomli_w`` writes it (strings escaped, floats in their shortest exact form, so
    every value reads back bit for bit); the text is canonical: equal scenarios give
    equal text.
    """
    return tomli_w.dumps(to_dict(s))


def dump(s: Scenario, path: str | os.PathLike[str]) -> Path:
    """Write the scenario to a TOML file (:func:`zonoenv.fileio.atomic_write`); its path."""
    return atomic_write(path, dumps(s))


__all__ = ["dump", "dumps", "to_dict"]
