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

The pieces live in their own modules, all re-exported here: the dataclasses
in :mod:`zonoenv.scenario_model`, validation in :mod:`zonoenv.scenario_checks`,
reading and writing TOML in :mod:`zonoenv.scenario_toml`, size limits in
:mod:`zonoenv.limits`; this module keeps the registry of names and :func:`load`.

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

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from zonoenv import limits
from zonoenv.errors import ScenarioError
from zonoenv.files import read_text
from zonoenv.scenario_checks import check_counts
from zonoenv.scenario_model import AbstractionParams, Region, RobotDefaults, RobotSpec, Scenario
from zonoenv.scenario_toml import dump, dumps, from_dict, loads, to_dict

SCENARIO_DIR = Path(__file__).parent / "scenarios"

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


def find_generator(name: str) -> Callable[..., Scenario] | None:
    """The generator registered under ``name``, or None."""
    _ensure_generators()
    return _GENERATORS.get(name)


def _ensure_generators() -> None:
    import zonoenv.scenarios  # noqa: F401  (registers the shipped generators once)


def parse_params(text: str) -> dict[str, Any]:
    """The inline parameters of a spec, ``"n=4,seed=1"`` -> ``{"n": 4, "seed": 1}``."""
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
    params = {**parse_params(inline), **params}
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
    "SCENARIO_DIR",
    "AbstractionParams",
    "Region",
    "RobotDefaults",
    "RobotSpec",
    "Scenario",
    "available",
    "check_counts",
    "dump",
    "dumps",
    "find_generator",
    "from_dict",
    "load",
    "loads",
    "parse_params",
    "register_generator",
    "to_dict",
]
