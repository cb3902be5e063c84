"""Shared input of the scenario tests: a TOML writer, a valid base, the invalid-file cases."""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

from zonoenv.errors import ScenarioError
from zonoenv.scenario import (
    Scenario,
    from_dict,
)

SHIPPED = ["paper", "scots_vehicle", "corridor_swap", "crossing"]

# --------------------------------------------------------------------------- helpers


def toml_text(data: dict[str, Any]) -> str:
    """A small TOML writer for test input (any float, including nan and inf literals)."""

    def value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            return repr(v)  # 'nan', 'inf', '-inf' are TOML literals too
        if isinstance(v, int):
            return str(v)
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        raise TypeError(v)

    lines: list[str] = []
    tables: list[str] = []
    for k, v in data.items():
        if isinstance(v, dict):
            tables += ["", f"[{k}]"] + [f"{kk} = {value(vv)}" for kk, vv in v.items()]
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for item in v:
                tables += ["", f"[[{k}]]"] + [f"{kk} = {value(vv)}" for kk, vv in item.items()]
        else:
            lines.append(f"{k} = {value(v)}")
    return "\n".join(lines + tables) + "\n"


def base_dict() -> dict[str, Any]:
    """A valid scenario in file form: boxes and a polygon, defaults and an override."""
    return {
        "name": "base",
        "description": "a valid scenario",
        "tau": 0.3,
        "max_time": 60.0,
        "sensing_radius": 1.0,
        "workspace": {"bounds": [[0.0, 10.0], [0.0, 10.0]]},
        "obstacles": [
            {"box": [4.0, 6.0, 0.0, 4.0]},
            {"polygon": [[7.0, 6.0], [9.0, 6.0], [8.0, 8.0]]},
        ],
        "robot_defaults": {"radius": 0.1, "v_range": [0.0, 1.0], "omega_range": [-1.5, 1.5]},
        "robots": [
            {"start": [1.0, 1.0, 0.0], "goal": {"box": [8.0, 9.0, 1.0, 2.0]}, "start_time": 0.0},
            {
                "start": [1.0, 8.0, 0.0],
                "goal": {"polygon": [[2.0, 5.0], [3.0, 5.0], [2.5, 6.0]]},
                "start_time": 1.5,
                "radius": 0.2,
            },
        ],
        "abstraction": {
            "eps": 0.2,
            "state_eta": [0.05, 0.05, 0.05],
            "input_eta": [0.1, 0.1],
            "horizon": 3,
            "zonotopes": 64,
        },
    }


def base_scenario() -> Scenario:
    return from_dict(base_dict())


def message_re(field: str) -> re.Pattern[str]:
    """The documented form: '[<source>: ]<field path>: <reason>, got <value>'."""
    return re.compile(rf"^(.+: )?{re.escape(field)}: .+, got .+$", re.DOTALL)


def assert_error(err: ScenarioError, field: str, value_text: str | None) -> None:
    assert err.field == field, str(err)
    assert message_re(field).match(str(err)), str(err)
    assert f"got {err.value!r}" in str(err)
    if value_text is not None:
        assert value_text in str(err), str(err)


# --------------------------------------------------------------------------- validation (file)

Mutation = Callable[[dict[str, Any]], None]


def _set(path: str, value: Any) -> Mutation:
    """A mutation that sets ``d[path]`` (dotted keys, integer list indices)."""
    keys = [int(k) if k.isdigit() else k for k in path.split(".")]

    def mutate(d: dict[str, Any]) -> None:
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value

    return mutate


def _del(path: str) -> Mutation:
    keys = [int(k) if k.isdigit() else k for k in path.split(".")]

    def mutate(d: dict[str, Any]) -> None:
        for k in keys[:-1]:
            d = d[k]
        del d[keys[-1]]

    return mutate


def _all(*mutations: Mutation) -> Mutation:
    def mutate(d: dict[str, Any]) -> None:
        for m in mutations:
            m(d)

    return mutate


NAN, INF = float("nan"), float("inf")
BOWTIE = [[7.0, 6.0], [9.0, 8.0], [9.0, 6.0], [7.0, 8.0]]

# (id, mutation, field path, text of the value in the message)
FILE_CASES: list[tuple[str, Mutation, str, str | None]] = [
    # unknown keys
    ("unknown-top", _set("colour", "red"), "colour", "'red'"),
    ("unknown-workspace", _set("workspace.origin", [0, 0]), "workspace.origin", "[0, 0]"),
    ("unknown-obstacle", _set("obstacles.1.height", 2.0), "obstacles[1].height", "2.0"),
    ("unknown-defaults", _set("robot_defaults.mass", 3.0), "robot_defaults.mass", "3.0"),
    ("unknown-robot", _set("robots.1.speed", 0.5), "robots[1].speed", "0.5"),
    ("unknown-goal", _set("robots.0.goal.circle", 1.0), "robots[0].goal.circle", "1.0"),
    ("unknown-abstraction", _set("abstraction.eta", 0.1), "abstraction.eta", "0.1"),
    # missing keys
    ("missing-name", _del("name"), "name", None),
    ("missing-tau", _del("tau"), "tau", None),
    ("missing-max-time", _del("max_time"), "max_time", None),
    ("missing-sensing-radius", _del("sensing_radius"), "sensing_radius", None),
    ("missing-workspace", _del("workspace"), "workspace", None),
    ("missing-bounds", _del("workspace.bounds"), "workspace.bounds", None),
    ("missing-robots", _del("robots"), "robots", None),
    ("missing-start", _del("robots.1.start"), "robots[1].start", None),
    ("missing-goal", _del("robots.0.goal"), "robots[0].goal", None),
    ("missing-abstraction-key", _del("abstraction.horizon"), "abstraction.horizon", None),
    # a missing radius now takes RobotSpec's documented default: test_scenario_hostile.py
    ("goal-empty", _set("robots.0.goal", {}), "robots[0].goal", "{}"),
    (
        "goal-box-and-polygon",
        _set("robots.0.goal.polygon", [[8.0, 1.0], [9.0, 1.0], [8.5, 2.0]]),
        "robots[0].goal",
        "'box'",
    ),
    ("obstacle-empty", _set("obstacles.0", {}), "obstacles[0]", "{}"),
    ("no-robots", _set("robots", []), "robots", "[]"),
    # NaN and inf
    ("nan-tau", _set("tau", NAN), "tau", "nan"),
    ("inf-max-time", _set("max_time", INF), "max_time", "inf"),
    ("nan-sensing-radius", _set("sensing_radius", NAN), "sensing_radius", "nan"),
    (
        "inf-bounds",
        _set("workspace.bounds", [[0.0, INF], [0.0, 10.0]]),
        "workspace.bounds[0][1]",
        "inf",
    ),
    ("nan-start", _set("robots.1.start", [1.0, NAN, 0.0]), "robots[1].start[1]", "nan"),
    ("inf-theta", _set("robots.0.start", [1.0, 1.0, -INF]), "robots[0].start[2]", "-inf"),
    ("nan-start-time", _set("robots.0.start_time", NAN), "robots[0].start_time", "nan"),
    ("nan-radius", _set("robots.1.radius", NAN), "robots[1].radius", "nan"),
    ("inf-v-range", _set("robots.0.v_range", [0.0, INF]), "robots[0].v_range[1]", "inf"),
    ("nan-default-radius", _set("robot_defaults.radius", NAN), "robot_defaults.radius", "nan"),
    ("nan-box", _set("obstacles.0.box", [4.0, 6.0, NAN, 4.0]), "obstacles[0].box[2]", "nan"),
    (
        "inf-polygon",
        _set("obstacles.1.polygon", [[7.0, 6.0], [INF, 6.0], [8.0, 8.0]]),
        "obstacles[1].polygon[1][0]",
        "inf",
    ),
    ("nan-goal", _set("robots.0.goal.box", [8.0, 9.0, 1.0, NAN]), "robots[0].goal.box[3]", "nan"),
    ("nan-eps", _set("abstraction.eps", NAN), "abstraction.eps", "nan"),
    (
        "inf-eta",
        _set("abstraction.state_eta", [0.05, INF, 0.05]),
        "abstraction.state_eta[1]",
        "inf",
    ),
    # wrong types
    ("str-tau", _set("tau", "0.3"), "tau", "'0.3'"),
    ("bool-tau", _set("tau", True), "tau", "True"),
    ("bool-radius", _set("robots.1.radius", False), "robots[1].radius", "False"),
    ("str-radius", _set("robot_defaults.radius", "big"), "robot_defaults.radius", "'big'"),
    ("str-start", _set("robots.0.start", "home"), "robots[0].start", "'home'"),
    ("short-start", _set("robots.0.start", [1.0, 1.0]), "robots[0].start", "(1.0, 1.0)"),
    ("str-coordinate", _set("robots.0.start", [1.0, "1", 0.0]), "robots[0].start[1]", "'1'"),
    (
        "bool-bound",
        _set("workspace.bounds", [[0.0, 10.0], [False, 10.0]]),
        "workspace.bounds[1][0]",
        "False",
    ),
    ("int-name", _set("name", 3), "name", "3"),
    ("empty-name", _set("name", ""), "name", "''"),
    ("int-description", _set("description", 1), "description", "1"),
    ("float-horizon", _set("abstraction.horizon", 3.0), "abstraction.horizon", "3.0"),
    ("bool-horizon", _set("abstraction.horizon", True), "abstraction.horizon", "True"),
    ("str-zonotopes", _set("abstraction.zonotopes", "64"), "abstraction.zonotopes", "'64'"),
    (
        "bounds-not-pairs",
        _set("workspace.bounds", [0.0, 10.0, 0.0, 10.0]),
        "workspace.bounds",
        "(0.0, 10.0, 0.0, 10.0)",
    ),
    ("obstacles-a-table", _set("obstacles", {"box": [4.0, 6.0, 0.0, 4.0]}), "obstacles", "'box'"),
    ("robots-a-table", _set("robots", {"start": [1.0, 1.0, 0.0]}), "robots", "'start'"),
    ("robot-not-a-table", _set("robots", [1]), "robots[0]", "1"),
    ("workspace-not-a-table", _set("workspace", 3), "workspace", "3"),
    (
        "goal-not-a-table",
        _set("robots.0.goal", [8.0, 9.0, 1.0, 2.0]),
        "robots[0].goal",
        "[8.0, 9.0",
    ),
    ("box-of-3", _set("obstacles.0.box", [4.0, 6.0, 0.0]), "obstacles[0].box", "(4.0, 6.0, 0.0)"),
    (
        "vertex-of-3",
        _set("obstacles.1.polygon", [[7.0, 6.0, 0.0], [9.0, 6.0], [8.0, 8.0]]),
        "obstacles[1].polygon[0]",
        "(7.0, 6.0, 0.0)",
    ),
    # degenerate and self-intersecting polygons
    (
        "collinear",
        _set("obstacles.1.polygon", [[7.0, 6.0], [8.0, 6.5], [9.0, 7.0]]),
        "obstacles[1].polygon",
        "(7.0, 6.0)",
    ),
    (
        "two-vertices",
        _set("obstacles.1.polygon", [[7.0, 6.0], [9.0, 6.0]]),
        "obstacles[1].polygon",
        "((7.0, 6.0), (9.0, 6.0))",
    ),
    (
        "repeated-vertex",
        _set("obstacles.1.polygon", [[7.0, 6.0], [7.0, 6.0], [9.0, 6.0]]),
        "obstacles[1].polygon",
        "(9.0, 6.0)",
    ),
    ("bow-tie", _set("obstacles.1.polygon", BOWTIE), "obstacles[1].polygon", "(9.0, 8.0)"),
    (
        "bow-tie-goal",
        _set("robots.1.goal", {"polygon": [[2.0, 5.0], [3.0, 6.0], [3.0, 5.0], [2.0, 6.0]]}),
        "robots[1].goal.polygon",
        "(3.0, 6.0)",
    ),
    # crossed bounds
    (
        "crossed-x",
        _set("workspace.bounds", [[10.0, 0.0], [0.0, 10.0]]),
        "workspace.bounds",
        "(10.0, 0.0)",
    ),
    (
        "crossed-y",
        _set("workspace.bounds", [[0.0, 10.0], [10.0, 0.0]]),
        "workspace.bounds",
        "(10.0, 0.0)",
    ),
    (
        "empty-x",
        _set("workspace.bounds", [[3.0, 3.0], [0.0, 10.0]]),
        "workspace.bounds",
        "(3.0, 3.0)",
    ),
    (
        "crossed-box",
        _set("obstacles.0.box", [6.0, 4.0, 0.0, 4.0]),
        "obstacles[0].box",
        "(6.0, 4.0, 0.0, 4.0)",
    ),
    (
        "flat-box",
        _set("obstacles.0.box", [4.0, 6.0, 2.0, 2.0]),
        "obstacles[0].box",
        "(4.0, 6.0, 2.0, 2.0)",
    ),
    (
        "crossed-goal",
        _set("robots.0.goal.box", [9.0, 8.0, 1.0, 2.0]),
        "robots[0].goal.box",
        "(9.0, 8.0, 1.0, 2.0)",
    ),
    # outside the workspace
    (
        "obstacle-outside",
        _set("obstacles.0.box", [9.0, 11.0, 4.5, 5.5]),
        "obstacles[0].box",
        "(9.0, 11.0, 4.5, 5.5)",
    ),
    (
        "polygon-outside",
        _set("obstacles.1.polygon", [[7.0, 6.0], [9.0, 6.0], [8.0, 10.5]]),
        "obstacles[1].polygon",
        "10.5",
    ),
    (
        "goal-outside",
        _set("robots.0.goal.box", [9.5, 10.5, 1.0, 2.0]),
        "robots[0].goal.box",
        "10.5",
    ),
    (
        "goal-far-outside",
        _set("robots.0.goal.box", [20.0, 21.0, 1.0, 2.0]),
        "robots[0].goal.box",
        "20.0",
    ),
    # starts
    (
        "start-in-obstacle",
        _set("robots.0.start", [5.0, 2.0, 0.0]),
        "robots[0].start",
        "(5.0, 2.0, 0.0)",
    ),
    (
        "start-disk-in-obstacle",
        _set("robots.0.start", [3.95, 2.0, 0.0]),
        "robots[0].start",
        "(3.95, 2.0, 0.0)",
    ),
    (
        "start-in-polygon",
        _set("robots.1.start", [8.0, 6.5, 0.0]),
        "robots[1].start",
        "(8.0, 6.5, 0.0)",
    ),
    (
        "start-outside",
        _set("robots.0.start", [-1.0, 1.0, 0.0]),
        "robots[0].start",
        "(-1.0, 1.0, 0.0)",
    ),
    (
        "start-disk-crosses-wall",
        _set("robots.1.start", [1.0, 9.85, 0.0]),
        "robots[1].start",
        "9.85",
    ),
    (
        "starts-overlap",
        _set("robots.1.start", [1.25, 1.1, 0.0]),
        "robots[1].start",
        "(1.25, 1.1, 0.0)",
    ),
    # goals
    ("goal-in-obstacle", _set("robots.0.goal.box", [4.5, 5.5, 1.0, 2.0]), "robots[0].goal", "4.5"),
    (
        "goal-overlaps-obstacle",
        _set("robots.0.goal.box", [5.5, 7.0, 1.0, 2.0]),
        "robots[0].goal",
        "5.5",
    ),
    (
        "goal-overlaps-polygon",
        _set("robots.1.goal", {"polygon": [[7.5, 5.5], [8.5, 5.5], [8.0, 6.5]]}),
        "robots[1].goal",
        "8.5",
    ),
    # non-positive numbers
    ("zero-radius", _set("robots.1.radius", 0.0), "robots[1].radius", "0.0"),
    ("negative-radius", _set("robots.1.radius", -0.1), "robots[1].radius", "-0.1"),
    ("zero-default-radius", _set("robot_defaults.radius", 0.0), "robot_defaults.radius", "0.0"),
    ("zero-tau", _set("tau", 0.0), "tau", "0.0"),
    ("negative-tau", _set("tau", -0.3), "tau", "-0.3"),
    ("zero-max-time", _set("max_time", 0.0), "max_time", "0.0"),
    ("negative-max-time", _set("max_time", -1.0), "max_time", "-1.0"),
    ("zero-sensing-radius", _set("sensing_radius", 0.0), "sensing_radius", "0.0"),
    ("negative-start-time", _set("robots.1.start_time", -1.0), "robots[1].start_time", "-1.0"),
    # input ranges
    ("empty-v-range", _set("robots.0.v_range", [1.0, 1.0]), "robots[0].v_range", "(1.0, 1.0)"),
    ("inverted-v-range", _set("robots.0.v_range", [1.0, 0.0]), "robots[0].v_range", "(1.0, 0.0)"),
    (
        "inverted-omega-range",
        _set("robots.1.omega_range", [1.5, -1.5]),
        "robots[1].omega_range",
        "(1.5, -1.5)",
    ),
    (
        "inverted-default-v",
        _set("robot_defaults.v_range", [1.0, 0.0]),
        "robot_defaults.v_range",
        "(1.0, 0.0)",
    ),
    (
        "empty-default-omega",
        _set("robot_defaults.omega_range", [0.0, 0.0]),
        "robot_defaults.omega_range",
        "(0.0, 0.0)",
    ),
    (
        "v-range-of-3",
        _set("robots.0.v_range", [0.0, 0.5, 1.0]),
        "robots[0].v_range",
        "(0.0, 0.5, 1.0)",
    ),
    # abstraction
    ("zero-eps", _set("abstraction.eps", 0.0), "abstraction.eps", "0.0"),
    (
        "short-state-eta",
        _set("abstraction.state_eta", [0.05, 0.05]),
        "abstraction.state_eta",
        "(0.05, 0.05)",
    ),
    (
        "zero-input-eta",
        _set("abstraction.input_eta", [0.0, 0.1]),
        "abstraction.input_eta[0]",
        "0.0",
    ),
    (
        "negative-state-eta",
        _set("abstraction.state_eta", [0.05, 0.05, -0.05]),
        "abstraction.state_eta[2]",
        "-0.05",
    ),
    ("zero-horizon", _set("abstraction.horizon", 0), "abstraction.horizon", "0"),
    ("two-zonotopes", _set("abstraction.zonotopes", 2), "abstraction.zonotopes", "2"),
    ("abstraction-not-a-table", _set("abstraction", 3), "abstraction", "3"),
]
