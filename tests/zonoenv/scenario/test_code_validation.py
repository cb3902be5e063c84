"""Scenarios built in code fail like files, are normalised to the file form, frozen."""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from zonoenv.errors import ScenarioError
from zonoenv.scenario import (
    AbstractionParams,
    Region,
    RobotDefaults,
    RobotSpec,
    Scenario,
    dumps,
    from_dict,
)

from .scenario_cases import (
    BOWTIE,
    FILE_CASES,
    INF,
    NAN,
    assert_error,
    base_dict,
    base_scenario,
)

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
