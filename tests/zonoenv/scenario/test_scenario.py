"""Scenario: round trips through TOML, validation with field paths, loading by name."""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import math
import re
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zonoenv import scenario as sc
from zonoenv.errors import ScenarioError
from zonoenv.scenario import (
    AbstractionParams,
    Region,
    RobotDefaults,
    RobotSpec,
    Scenario,
    available,
    dump,
    dumps,
    from_dict,
    load,
    loads,
    to_dict,
)
from zonoenv.scenarios import FAMILIES, GENERATORS, circle_swap, random_scenario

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


# --------------------------------------------------------------------------- round trip


def assert_round_trip(s: Scenario) -> None:
    text = dumps(s)
    again = loads(text)
    assert again == s
    assert hash(again) == hash(s)
    assert dumps(again) == text  # the written form is canonical
    assert again.fingerprint() == s.fingerprint()
    assert from_dict(to_dict(s)) == s
    with tempfile.TemporaryDirectory() as tmp:
        path = dump(s, Path(tmp) / "s.toml")
        assert load(path) == s
        assert load(str(path)) == s
        assert [p.name for p in Path(tmp).iterdir()] == ["s.toml"]  # no temporary left


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_scenarios_round_trip(name):
    assert_round_trip(load(name))


@pytest.mark.parametrize("n", [2, 3, 7, 16])
def test_circle_swap_round_trips(n):
    assert_round_trip(circle_swap(n))


@pytest.mark.parametrize("args", [(1, 0, None, 0), (8, 8, None, 1), (20, 15, 15.0, 2)])
def test_random_scenarios_round_trip(args):
    assert_round_trip(random_scenario(*args))


# Random valid scenarios built in code. Obstacles live in the upper half of the
# workspace and robots, goals in the lower half, which no obstacle touches: the
# lower half is one free corridor, so every goal connects to every start.

pos = st.floats(1e-3, 1e3, allow_nan=False)
text = st.text(st.characters(exclude_categories=("Cs",)), max_size=30)


def ranges(lo: float, hi: float) -> st.SearchStrategy[tuple[float, float]]:
    return (
        st.tuples(st.floats(lo, hi), st.floats(lo, hi))
        .filter(lambda r: r[0] != r[1])
        .map(lambda r: (min(r), max(r)))
    )


@st.composite
def star(draw: st.DrawFn, cx: float, cy: float, rho: float) -> Region:
    k = draw(st.integers(3, 9))
    jitter = draw(st.lists(st.floats(0, 0.8), min_size=k, max_size=k))
    radii = draw(st.lists(st.floats(0.3 * rho, rho), min_size=k, max_size=k))
    pts = [
        (
            cx + r * math.cos(2 * math.pi * (j + jitter[j]) / k),
            cy + r * math.sin(2 * math.pi * (j + jitter[j]) / k),
        )
        for j, r in enumerate(radii)
    ]
    return Region.from_polygon(pts)


@st.composite
def box_in(draw: st.DrawFn, x0: float, x1: float, y0: float, y1: float) -> Region:
    fx = draw(st.tuples(st.floats(0, 1), st.floats(0, 1)).filter(lambda f: abs(f[0] - f[1]) > 0.05))
    fy = draw(st.tuples(st.floats(0, 1), st.floats(0, 1)).filter(lambda f: abs(f[0] - f[1]) > 0.05))
    xs = sorted(x0 + (x1 - x0) * f for f in fx)
    ys = sorted(y0 + (y1 - y0) * f for f in fy)
    return Region.box(xs[0], xs[1], ys[0], ys[1])


@st.composite
def scenarios(draw: st.DrawFn) -> Scenario:
    x0, y0 = draw(st.floats(-100, 100)), draw(st.floats(-100, 100))
    w, h = draw(st.floats(6, 30)), draw(st.floats(4, 30))
    x1, y1 = x0 + w, y0 + h
    mid = y0 + h / 2  # obstacles above, robots below
    obstacles = []
    for _ in range(draw(st.integers(0, 5))):
        if draw(st.booleans()):
            obstacles.append(draw(box_in(x0, x1, mid, y1)))
        else:
            rho = min(h / 4, w / 2) * 0.9
            cx = draw(st.floats(x0 + rho, x1 - rho))
            cy = draw(st.floats(mid + rho, y1 - rho))
            obstacles.append(draw(star(cx, cy, rho)))
    has_defaults = draw(st.booleans())
    defaults = None
    if has_defaults:
        defaults = RobotDefaults(
            radius=draw(st.none() | st.floats(0.01, 0.3)),
            v_range=draw(st.none() | ranges(-1, 2)),
            omega_range=draw(st.none() | ranges(-3, 3)),
        )
    n = draw(st.integers(1, min(6, int((w - 1) / 0.7))))
    robots = []
    for k in range(n):
        kw: dict[str, Any] = {}
        for key, strat in (
            ("radius", st.floats(0.01, 0.3)),
            ("v_range", ranges(-1, 2)),
            ("omega_range", ranges(-3, 3)),
        ):
            default = getattr(defaults, key) if defaults is not None else None
            # Use the default where there is one (and sometimes where there is none:
            # then the file writes the value per robot), else override it.
            if default is not None and draw(st.booleans()):
                kw[key] = default
            else:
                kw[key] = draw(strat)
        if draw(st.booleans()):  # a box across y = y0 + 1, which is free
            gx = draw(box_in(x0 + 0.5, x1 - 0.5, y0, y0 + 1)).coords[:2]
            goal = Region.box(
                *gx, draw(st.floats(y0 + 0.8, y0 + 1)), draw(st.floats(y0 + 1.05, y0 + 1.9))
            )
        else:
            cx = draw(st.floats(x0 + 0.5, x1 - 0.5))
            goal = draw(star(cx, y0 + draw(st.floats(1.0, 1.4)), 0.4))
        robots.append(
            RobotSpec(
                start=(x0 + 0.5 + 0.7 * k, y0 + 0.5, draw(st.floats(-math.pi, math.pi))),
                goal=goal,
                start_time=draw(st.floats(0, 100)),
                **kw,
            )
        )
    abstraction = None
    if draw(st.booleans()):
        abstraction = AbstractionParams(
            eps=draw(pos),
            state_eta=tuple(draw(st.lists(pos, min_size=3, max_size=3))),
            input_eta=tuple(draw(st.lists(pos, min_size=2, max_size=2))),
            horizon=draw(st.integers(1, 50)),
            zonotopes=draw(st.integers(3, 10_000)),
        )
    return Scenario(
        name=draw(text.filter(bool)),
        description=draw(text),
        tau=draw(pos),
        max_time=draw(pos),
        sensing_radius=draw(pos),
        bounds=((x0, x1), (y0, y1)),
        obstacles=tuple(obstacles),
        robots=tuple(robots),
        robot_defaults=defaults,
        abstraction=abstraction,
    )


@given(scenarios())
def test_random_valid_scenarios_round_trip(s):
    assert_round_trip(s)


def test_strings_with_quotes_escapes_and_control_characters_round_trip():
    s = base_scenario().replace(
        name='a "quoted" \\ name', description="line\nbreak\ttab\rreturn\x00\x01\x1f\x7f é ∆ 🚗"
    )
    assert_round_trip(s)


ISSUE_EXAMPLE = """\
name = "paper"
description = "free text"
tau = 0.3               # [s] control period; one env step
max_time = 120.0        # [s] episode limit
sensing_radius = 1.0    # [m] R

[workspace]
bounds = [[0.0, 16.0], [0.0, 10.0]]   # [[xmin, xmax], [ymin, ymax]]

[[obstacles]]
box = [4.0, 6.0, 0.0, 4.0]            # xmin, xmax, ymin, ymax
[[obstacles]]
polygon = [[7.0, 1.0], [9.0, 1.0], [8.0, 3.0]]   # any simple polygon, concave allowed

[robot_defaults]
radius = 0.1                # [m] disk
v_range = [0.0, 1.0]        # [m/s]
omega_range = [-1.5, 1.5]   # [rad/s]

[[robots]]
start = [1.0, 2.0, 0.0]     # x [m], y [m], theta [rad]
goal = { box = [14.0, 15.0, 8.0, 9.0] }   # or { polygon = [...] }
start_time = 0.0            # [s]
# radius, v_range, omega_range may override the defaults per robot

[[robots]]
start = [15.0, 1.0, 3.14]
goal = { polygon = [[1.0, 8.0], [3.0, 8.0], [3.0, 9.0], [2.0, 8.5], [1.0, 9.0]] }
start_time = 2.1
radius = 0.15
v_range = [-0.5, 0.8]
omega_range = [-1.0, 1.0]

[[robots]]
start = [1.0, 8.0, 0.0]
goal = { box = [13.5, 14.5, 0.5, 1.5] }

[abstraction]               # optional: controller parameters the scenario was designed with
eps = 0.2
state_eta = [0.05, 0.05, 0.05]
input_eta = [0.1, 0.1]
horizon = 3                 # N
zonotopes = 64              # M
"""


def test_the_issues_example_file_loads():
    s = loads(ISSUE_EXAMPLE)
    assert (s.name, s.tau, s.max_time, s.sensing_radius) == ("paper", 0.3, 120.0, 1.0)
    assert s.bounds == ((0.0, 16.0), (0.0, 10.0))
    assert s.obstacles == (
        Region.box(4, 6, 0, 4),
        Region.from_polygon([(7, 1), (9, 1), (8, 3)]),
    )
    r0, r1, r2 = s.robots
    assert r0 == RobotSpec(
        start=(1.0, 2.0, 0.0),
        goal=Region.box(14, 15, 8, 9),
        start_time=0.0,
        radius=0.1,
        v_range=(0.0, 1.0),
        omega_range=(-1.5, 1.5),
    )
    assert (r1.radius, r1.v_range, r1.omega_range, r1.start_time) == (
        0.15,
        (-0.5, 0.8),
        (-1.0, 1.0),
        2.1,
    )
    assert r1.goal.kind == "polygon" and len(r1.goal.coords) == 5  # concave goal
    assert r2.start_time == 0.0 and r2.radius == 0.1  # start_time defaults to 0
    assert s.abstraction == AbstractionParams(0.2, (0.05, 0.05, 0.05), (0.1, 0.1), 3, 64)
    assert_round_trip(s)


def test_optional_tables_and_keys_may_be_left_out():
    d = base_dict()
    del d["abstraction"], d["description"], d["obstacles"]
    d["robot_defaults"] = {"radius": 0.1}
    for r in d["robots"]:
        r.pop("start_time")
        r["v_range"], r["omega_range"] = [0.0, 1.0], [-1.0, 1.0]
    s = from_dict(d)
    assert s.abstraction is None and s.obstacles == () and s.description == ""
    assert s.robot_defaults == RobotDefaults(radius=0.1)
    assert [r.start_time for r in s.robots] == [0.0, 0.0]
    assert_round_trip(s)
    del d["robot_defaults"]
    d["robots"][0]["radius"] = d["robots"][1]["radius"] = 0.1
    s = from_dict(d)
    assert s.robot_defaults is None
    assert_round_trip(s)


def test_integers_in_the_file_are_floats_in_the_scenario():
    d = base_dict()
    d["tau"], d["workspace"]["bounds"] = 1, [[0, 10], [0, 10]]
    s = from_dict(d)
    assert isinstance(s.tau, float) and all(isinstance(v, float) for v in s.bounds[0])
    assert dumps(s) == dumps(s.replace(tau=1.0))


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


@pytest.mark.parametrize(
    "mutate, field, value_text", [c[1:] for c in FILE_CASES], ids=[c[0] for c in FILE_CASES]
)
def test_invalid_files_name_the_field_and_the_value(mutate, field, value_text):
    d = copy.deepcopy(base_dict())
    mutate(d)
    with pytest.raises(ScenarioError) as info:
        loads(toml_text(d), source="case.toml")
    assert_error(info.value, field, value_text)
    assert str(info.value).startswith("case.toml: ")
    assert info.value.source == "case.toml"
    # The same dict straight into from_dict gives the same error (no TOML involved).
    with pytest.raises(ScenarioError) as direct:
        from_dict(d)
    assert (direct.value.field, direct.value.reason) == (info.value.field, info.value.reason)


def test_the_base_case_is_valid():
    """The cases above fail because of their mutation, not because the base is bad."""
    assert loads(toml_text(base_dict())) == base_scenario()


def test_a_start_touching_an_obstacle_a_wall_or_another_robot_is_allowed():
    """Touching is not overlapping (exact binary fractions, so the distances are exact)."""
    d = base_dict()
    d["robots"][0].update(start=[3.75, 2.0, 0.0], radius=0.25)  # 0.25 m from the box
    d["robots"][1].update(start=[1.0, 9.75, 0.0], radius=0.25)  # 0.25 m from the top wall
    assert from_dict(d).robots[0].start == (3.75, 2.0, 0.0)
    d["robots"][1]["start"] = [3.75, 2.5, 0.0]  # 0.5 m = 0.25 + 0.25 from robot 0
    assert from_dict(d).robots[1].start == (3.75, 2.5, 0.0)
    d["robots"][1]["start"] = [3.75, 2.4375, 0.0]
    with pytest.raises(ScenarioError) as info:
        from_dict(d)
    assert_error(info.value, "robots[1].start", "2.4375")


def test_invalid_toml_is_a_scenario_error():
    with pytest.raises(ScenarioError) as info:
        loads("name = \n", source="bad.toml")
    assert info.value.field == "<file>" and "not valid TOML" in str(info.value)
    with pytest.raises(ScenarioError) as info:
        from_dict([1, 2])  # type: ignore[arg-type]
    assert info.value.field == "<top>"


def test_nan_and_inf_literals_in_toml_text():
    text = toml_text(base_dict())
    for literal in ("nan", "+nan", "-nan", "inf", "+inf", "-inf"):
        with pytest.raises(ScenarioError) as info:
            loads(text.replace("tau = 0.3", f"tau = {literal}"))
        assert info.value.field == "tau" and "finite" in info.value.reason
    with pytest.raises(ScenarioError) as info:
        loads(text.replace("start = [1.0, 8.0, 0.0]", "start = [1.0, nan, 0.0]"))
    assert_error(info.value, "robots[1].start[1]", "nan")


# --------------------------------------------------------------------------- disconnected goals


def walled(gap: float, radii: list[float]) -> dict[str, Any]:
    """A 10 x 4 m room cut by a wall at x = 5 with one gap of ``gap`` m around y = 2."""
    return {
        "name": "wall",
        "tau": 0.3,
        "max_time": 60.0,
        "sensing_radius": 1.0,
        "workspace": {"bounds": [[0.0, 10.0], [0.0, 4.0]]},
        "obstacles": [
            {"box": [5.0, 5.2, 0.0, 2.0 - gap / 2]},
            {"box": [5.0, 5.2, 2.0 + gap / 2, 4.0]},
        ],
        "robot_defaults": {"v_range": [0.0, 1.0], "omega_range": [-1.5, 1.5]},
        "robots": [
            {
                "start": [1.0, 1.0 + k, 0.0],
                "goal": {"box": [8.0, 9.0, 0.5 + k, 1.5 + k]},
                "radius": r,
            }
            for k, r in enumerate(radii)
        ],
    }


def test_a_goal_behind_a_gap_narrower_than_the_robot_is_unreachable():
    from_dict(walled(0.3, [0.1]))  # a 0.3 m gap lets a 0.2 m robot through
    with pytest.raises(ScenarioError) as info:
        from_dict(walled(0.18, [0.1]))  # a 0.18 m gap does not
    assert_error(info.value, "robots[0].goal", "8.0")
    assert "not connected" in info.value.reason and "0.1" in info.value.reason


def test_connectivity_is_checked_at_each_robots_own_radius():
    from_dict(walled(0.18, [0.05, 0.08]))
    with pytest.raises(ScenarioError) as info:
        from_dict(walled(0.18, [0.05, 0.1]))
    assert_error(info.value, "robots[1].goal", None)


def test_a_goal_walled_in_is_unreachable():
    d = base_dict()
    d["obstacles"] += [  # a closed square ring around [7.5, 9.5] x [0.5, 2.5]
        {"box": [7.0, 10.0, 0.0, 0.5]},
        {"box": [7.0, 10.0, 2.5, 3.0]},
        {"box": [7.0, 7.5, 0.5, 2.5]},
        {"box": [9.5, 10.0, 0.5, 2.5]},
    ]
    with pytest.raises(ScenarioError) as info:
        from_dict(d)
    assert_error(info.value, "robots[0].goal", "8.0")


def test_a_goal_beyond_a_closed_wall_is_unreachable():
    d = walled(0.3, [0.1])
    d["obstacles"] = [{"box": [5.0, 5.2, 0.0, 4.0]}]
    with pytest.raises(ScenarioError) as info:
        from_dict(d)
    assert_error(info.value, "robots[0].goal", None)


# --------------------------------------------------------------------------- validation (code)

S = base_scenario()
R0, R1 = S.robots


def _robot(k: int, **changes: Any) -> Callable[[], Scenario]:
    """A builder of ``S`` with robot ``k`` changed."""

    def build() -> Scenario:
        robots = list(S.robots)
        robots[k] = dataclasses.replace(robots[k], **changes)
        return S.replace(robots=tuple(robots))

    return build


# (id, builder, the FILE_CASES id that gives the same error)
CODE_CASES: list[tuple[str, Callable[[], Scenario], str]] = [
    ("nan-tau", lambda: S.replace(tau=NAN), "nan-tau"),
    ("inf-max-time", lambda: S.replace(max_time=INF), "inf-max-time"),
    ("str-tau", lambda: S.replace(tau="0.3"), "str-tau"),
    ("bool-tau", lambda: S.replace(tau=True), "bool-tau"),
    ("zero-tau", lambda: S.replace(tau=0), "zero-tau"),
    ("zero-sensing-radius", lambda: S.replace(sensing_radius=0.0), "zero-sensing-radius"),
    ("int-name", lambda: S.replace(name=3), "int-name"),
    ("empty-name", lambda: S.replace(name=""), "empty-name"),
    ("inf-bounds", lambda: S.replace(bounds=((0, INF), (0, 10))), "inf-bounds"),
    ("crossed-x", lambda: S.replace(bounds=[[10, 0], [0, 10]]), "crossed-x"),
    (
        "crossed-box",
        lambda: S.replace(obstacles=(Region.box(6, 4, 0, 4), S.obstacles[1])),
        "crossed-box",
    ),
    ("nan-box", lambda: S.replace(obstacles=(Region.box(4, 6, NAN, 4), S.obstacles[1])), "nan-box"),
    (
        "bow-tie",
        lambda: S.replace(obstacles=(S.obstacles[0], Region.from_polygon(BOWTIE))),
        "bow-tie",
    ),
    (
        "collinear",
        lambda: S.replace(
            obstacles=(S.obstacles[0], Region.from_polygon([(7, 6), (8, 6.5), (9, 7)]))
        ),
        "collinear",
    ),
    (
        "obstacle-outside",
        lambda: S.replace(obstacles=(Region.box(9, 11, 4.5, 5.5), S.obstacles[1])),
        "obstacle-outside",
    ),
    ("nan-start", _robot(1, start=(1.0, NAN, 0.0)), "nan-start"),
    ("str-start", _robot(0, start="home"), "str-start"),
    ("short-start", _robot(0, start=[1.0, 1.0]), "short-start"),
    ("start-in-obstacle", _robot(0, start=np.array([5.0, 2.0, 0.0])), "start-in-obstacle"),
    ("start-outside", _robot(0, start=(-1, 1, 0)), "start-outside"),
    ("starts-overlap", _robot(1, start=(1.25, 1.1, 0.0)), "starts-overlap"),
    ("zero-radius", _robot(1, radius=0), "zero-radius"),
    ("bool-radius", _robot(1, radius=False), "bool-radius"),
    ("nan-radius", _robot(1, radius=NAN), "nan-radius"),
    ("negative-start-time", _robot(1, start_time=-1), "negative-start-time"),
    ("inverted-v-range", _robot(0, v_range=(1, 0)), "inverted-v-range"),
    ("inf-v-range", _robot(0, v_range=(0.0, INF)), "inf-v-range"),
    ("inverted-omega-range", _robot(1, omega_range=[1.5, -1.5]), "inverted-omega-range"),
    ("goal-in-obstacle", _robot(0, goal=Region.box(4.5, 5.5, 1, 2)), "goal-in-obstacle"),
    ("goal-outside", _robot(0, goal=Region.box(9.5, 10.5, 1, 2)), "goal-outside"),
    ("nan-goal", _robot(0, goal=Region.box(8, 9, 1, NAN)), "nan-goal"),
    (
        "zero-default-radius",
        lambda: S.replace(robot_defaults=RobotDefaults(radius=0.0)),
        "zero-default-radius",
    ),
    (
        "inverted-default-v",
        lambda: S.replace(robot_defaults=RobotDefaults(v_range=(1.0, 0.0))),
        "inverted-default-v",
    ),
    ("zero-eps", lambda: S.replace(abstraction=AbstractionParams(eps=0)), "zero-eps"),
    ("nan-eps", lambda: S.replace(abstraction=AbstractionParams(eps=NAN)), "nan-eps"),
    (
        "zero-input-eta",
        lambda: S.replace(abstraction=AbstractionParams(input_eta=(0, 0.1))),
        "zero-input-eta",
    ),
    (
        "float-horizon",
        lambda: S.replace(abstraction=AbstractionParams(horizon=3.0)),
        "float-horizon",
    ),
    (
        "bool-horizon",
        lambda: S.replace(abstraction=AbstractionParams(horizon=True)),
        "bool-horizon",
    ),
    ("zero-horizon", lambda: S.replace(abstraction=AbstractionParams(horizon=0)), "zero-horizon"),
    (
        "two-zonotopes",
        lambda: S.replace(abstraction=AbstractionParams(zonotopes=2)),
        "two-zonotopes",
    ),
    ("no-robots", lambda: S.replace(robots=()), "no-robots"),
]


def _file_error(case_id: str) -> ScenarioError:
    (mutate,) = [c[1] for c in FILE_CASES if c[0] == case_id]
    d = copy.deepcopy(base_dict())
    mutate(d)
    with pytest.raises(ScenarioError) as info:
        from_dict(d)
    return info.value


@pytest.mark.parametrize(
    "build, file_case", [c[1:] for c in CODE_CASES], ids=[c[0] for c in CODE_CASES]
)
def test_scenarios_built_in_code_fail_like_files(build, file_case):
    with pytest.raises(ScenarioError) as info:
        build()
    expected = _file_error(file_case)
    assert (info.value.field, info.value.reason) == (expected.field, expected.reason)
    assert_error(info.value, expected.field, None)


def test_the_constructor_validates():
    with pytest.raises(ScenarioError) as info:
        Scenario(
            name="x",
            tau=0.3,
            max_time=10.0,
            sensing_radius=1.0,
            bounds=((0.0, 5.0), (0.0, 5.0)),
            robots=(RobotSpec(start=(6.0, 1.0, 0.0), goal=Region.box(3, 4, 3, 4)),),
        )
    assert_error(info.value, "robots[0].start", "(6.0, 1.0, 0.0)")


@pytest.mark.parametrize(
    "build, field",
    [
        (lambda: S.replace(robots=(1,)), "robots[0]"),
        (lambda: S.replace(robots=None), "robots"),
        (lambda: S.replace(obstacles=(S.obstacles[0], "box")), "obstacles[1]"),
        (lambda: S.replace(obstacles=None), "obstacles"),
        (lambda: S.replace(bounds=5), "workspace.bounds"),
        (lambda: S.replace(bounds=((0, 10),)), "workspace.bounds"),
        (lambda: S.replace(obstacles=(Region("circle", (1, 2, 3)),)), "obstacles[0]"),
        (
            lambda: S.replace(obstacles=(Region("polygon", ((0, 0), (1,), (2, 2))),)),
            "obstacles[0].polygon[1]",
        ),
        (lambda: S.replace(obstacles=(Region("polygon", "abc"),)), "obstacles[0].polygon"),
        (lambda: S.replace(obstacles=(Region("box", None),)), "obstacles[0].box"),
        (_robot(0, goal=(8, 9, 1, 2)), "robots[0].goal"),
        (lambda: S.replace(robot_defaults={"radius": 0.1}), "robot_defaults"),
        (lambda: S.replace(abstraction={"eps": 0.1}), "abstraction"),
        (lambda: S.replace(description=None), "description"),
        (lambda: S.replace(name="bad \ud800 surrogate"), "name"),
    ],
)
def test_wrong_types_in_code_are_scenario_errors(build, field):
    """Not a TypeError or AttributeError from deep inside: a ScenarioError with the path."""
    with pytest.raises(ScenarioError) as info:
        build()
    assert_error(info.value, field, None)


def test_code_built_scenarios_are_normalised_to_the_file_form():
    """Lists, ints and numpy values become tuples and floats: == and hash match the file's."""
    r0 = RobotSpec(
        start=np.array([1, 1, 0]),
        goal=Region("box", [8, 9, 1, 2]),
        start_time=np.float32(0),
        radius=np.float64(0.1),
        v_range=[0, 1],
        omega_range=(-1.5, 1.5),
    )
    r1 = RobotSpec(
        start=[1, 8, 0],
        goal=Region("polygon", np.array([[2, 5], [3, 5], [2.5, 6]])),
        start_time=1.5,
        radius=0.2,
        v_range=[0, 1],
        omega_range=[-1.5, 1.5],
    )
    s = Scenario(
        name="base",
        description="a valid scenario",
        tau=0.3,
        max_time=np.int64(60),
        sensing_radius=1,
        bounds=[[0, 10], [0, 10]],
        obstacles=[Region("box", [4, 6, 0, 4]), Region("polygon", [[7, 6], [9, 6], [8, 8]])],
        robots=[r0, r1],
        robot_defaults=RobotDefaults(0.1, [0, 1], [-1.5, 1.5]),
        abstraction=AbstractionParams(0.2, [0.05] * 3, [0.1, 0.1], np.int64(3), 64),
    )
    assert s == S and hash(s) == hash(S)
    assert dumps(s) == dumps(S)
    assert type(s.abstraction.horizon) is int and type(s.max_time) is float
    assert isinstance(s.robots, tuple) and isinstance(s.obstacles, tuple)


def test_replace_validates_and_keeps_the_original():
    s = base_scenario()
    with pytest.raises(ScenarioError) as info:
        s.replace(max_time=-5.0)
    assert_error(info.value, "max_time", "-5.0")
    assert s.max_time == 60.0
    t = s.replace(max_time=90.0, name="longer")
    assert (t.max_time, t.name) == (90.0, "longer") and t != s
    assert t.robots == s.robots
    with pytest.raises(TypeError):
        s.replace(colour="red")  # not a field: a programming error


def test_scenarios_are_frozen_and_hashable():
    s = base_scenario()
    with pytest.raises(AttributeError):
        s.tau = 1.0  # type: ignore[misc]
    with pytest.raises(AttributeError):
        s.robots[0].radius = 1.0  # type: ignore[misc]
    assert len({s, base_scenario(), s.replace(name="other")}) == 2


def test_derived_geometry():
    s = base_scenario()
    assert s.n_robots == 2
    assert s.workspace.bounds == (0.0, 0.0, 10.0, 10.0)
    assert s.obstacle_union.area == pytest.approx(8.0 + 2.0)
    assert s.obstacles[0].bounds == (4.0, 6.0, 0.0, 4.0)
    assert s.robots[1].goal.contains(2.5, 5.5) and not s.robots[1].goal.contains(2.1, 5.9)
    assert s.robots[0].goal.contains(8.0, 2.0)  # closed region
    assert s.free_space(0.1).area < s.workspace.area - s.obstacle_union.area
    assert s.replace(obstacles=()).obstacle_union.is_empty


# --------------------------------------------------------------------------- loading by name


def test_available_lists_files_and_generators():
    names = available()
    assert set(SHIPPED) | {"circle_swap", "random"} <= set(names)
    assert names == sorted(names)
    generators = set(GENERATORS)
    assert {"circle_swap", "random", "tasks", *FAMILIES} <= generators
    assert generators <= set(names)
    for name in names:
        if name not in generators:  # a file: it loads under the name it is listed by
            assert load(name).name == name


def test_load_generators_by_name_with_parameters():
    assert load("circle_swap:n=4") == circle_swap(4) == load("circle_swap", n=4)
    assert load("circle_swap") == circle_swap()
    assert load("random:n_robots=5,seed=3") == random_scenario(n_robots=5, seed=3)
    assert load("random:n_robots=5, seed=3, size=12.5") == random_scenario(5, size=12.5, seed=3)
    assert load("random:seed=3", n_robots=5) == random_scenario(5, seed=3)
    assert load("circle_swap:n=4", n=6) == circle_swap(6)  # keywords win


def test_load_passes_a_scenario_through():
    s = base_scenario()
    assert load(s) is s
    with pytest.raises(ScenarioError, match="cannot apply parameters to a Scenario object"):
        load(s, n=3)


@pytest.mark.parametrize(
    "args, kwargs, field, words",
    [
        (("nope",), {}, "<name>", "unknown scenario"),
        (("circle_swap:n=1",), {}, "<params>", "n must be"),
        (("circle_swap",), {"n": 1}, "<params>", "n must be"),
        (("circle_swap",), {"n": 500}, "<params>", "n must be at most"),
        (("circle_swap:n=abc",), {}, "<params>", "n must be"),
        (("circle_swap",), {"m": 3}, "<params>", "'m'"),
        (("circle_swap:n",), {}, "<name>", "key=value"),
        (("random:n_robots=0",), {}, "<params>", "n_robots"),
        (("random",), {"seed": -1}, "<params>", "seed"),
        (("random",), {"size": "big"}, "<params>", "size"),
        (("paper",), {"n": 3}, "<params>", "takes no parameters"),
        (("no/such/file.toml",), {}, "<file>", "cannot be read"),
    ],
)
def test_load_rejects_unknown_names_and_bad_parameters(args, kwargs, field, words):
    with pytest.raises(ScenarioError) as info:
        load(*args, **kwargs)
    assert info.value.field == field
    assert words in str(info.value)


def test_unknown_names_list_what_is_available():
    with pytest.raises(ScenarioError) as info:
        load("papr")
    assert "'papr'" in str(info.value) and "paper" in str(info.value)


def test_load_a_file_by_path_and_its_errors_name_the_file(tmp_path):
    good = tmp_path / "mine.toml"
    good.write_text(toml_text(base_dict()), encoding="utf-8")
    assert load(good) == load(str(good)) == base_scenario()
    with pytest.raises(ScenarioError, match="scenario files take no parameters"):
        load(good, n=3)
    d = base_dict()
    d["robots"][0]["start"] = [5.0, 2.0, 0.0]
    bad = tmp_path / "bad.toml"
    bad.write_text(toml_text(d), encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        load(bad)
    assert str(info.value).startswith(f"{bad}: robots[0].start: ")


def test_files_are_utf8(tmp_path):
    s = base_scenario().replace(description="Größe ∆ 🚗")
    path = dump(s, tmp_path / "u.toml")
    assert path.read_bytes().decode("utf-8").count("Größe ∆ 🚗") == 1
    assert load(path) == s


def test_register_generator():
    sc.register_generator("test_tiny", lambda k=1: circle_swap(2 + k))
    assert "test_tiny" in available()
    assert sc.find_generator("test_tiny") is not None
    assert load("test_tiny:k=2") == circle_swap(4)


@settings(max_examples=20)
@given(st.text(max_size=20))
def test_load_never_fails_with_anything_but_a_scenario_error(name):
    with contextlib.suppress(ScenarioError):
        load(name)
