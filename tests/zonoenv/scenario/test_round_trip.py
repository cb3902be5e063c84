"""Scenario: round trips through TOML (shipped, generated, random valid), the file form."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from zonoenv.scenario import (
    AbstractionParams,
    Region,
    RobotDefaults,
    RobotSpec,
    Scenario,
    dump,
    dumps,
    from_dict,
    load,
    loads,
    to_dict,
)
from zonoenv.scenarios import circle_swap, random_scenario

from .scenario_cases import (
    SHIPPED,
    base_dict,
    base_scenario,
)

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
    max_time = draw(pos)  # every start_time below it (a later one never starts: refused)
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
                start_time=draw(st.floats(0, max_time, exclude_max=True)),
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
        max_time=max_time,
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
