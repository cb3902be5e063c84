"""Scenario files: every invalid field named with its value; unreachable goals refused."""

from __future__ import annotations

import copy
from typing import Any

import pytest

from zonoenv.errors import ScenarioError
from zonoenv.scenario import (
    from_dict,
    loads,
)

from .scenario_cases import (
    FILE_CASES,
    assert_error,
    base_dict,
    base_scenario,
    toml_text,
)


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
