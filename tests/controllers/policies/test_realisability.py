"""Refuse or solve at reset: every accepted robot arrives, every refused map is named.

On generated maps of the three failure classes (docking goals close to a wall, a
narrow door between rooms, robots that cannot stop), each on both sides of its
boundary: a realisable map drives every robot into its goal with no contact by the
independent oracle; an unrealisable one is refused at ``reset`` with a
``ControllerError`` naming the robot, the reason, the place (coordinates and cell)
and the least parameter that works, before any step. The boundaries are those
derived in ``docs/realisability.md`` for the shipped abstraction and the default
fine layer (radius 0.1, eps_f 0.03, fine step 1/60 m): a goal must reach
``m + w = 0.13 + 0.05 = 0.18`` m from the wall, a door must be ``2 m + w = 0.31`` m.

The refusals and the no-stop robots run in the default suite (no fine synthesis);
the episodes that need fine syntheses (seconds each) are ``slow``.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import zonoenv
from controllers import AbstractionController, run_episode
from controllers.abstraction.store import ControllerCache
from controllers.errors import ControllerError
from zonoenv.scenario import RobotSpec

from ..coordination.oracle import find_contacts
from .realise_maps import docking, door, open_room

ENV_OPTIONS = {"start_noise": (0.02, 0.02, 0.02), "start_time_jitter": 0.5}
PLACE = re.compile(r"at \((-?\d+\.\d{3}), (-?\d+\.\d{3})\) m \(covering cell (\d+)\)")


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return ControllerCache(tmp_path_factory.mktemp("realise"))


def refusal(scenario, cache, **options) -> str:
    """The message of the refusal at reset; asserts nothing was stepped."""
    env = zonoenv.parallel_env(scenario, **ENV_OPTIONS)
    env.reset(seed=0)
    start = env.poses.copy()
    policy = AbstractionController(cache=cache, progress=False, **options)
    with pytest.raises(ControllerError) as info:
        policy.reset(env, seed=0)
    assert env.time == 0.0 and np.array_equal(env.poses, start)
    return str(info.value)


def arrive(scenario, cache, seed: int = 0) -> dict:
    """One episode; asserts every robot arrives with no contact by the oracle."""
    env = zonoenv.parallel_env(scenario, **ENV_OPTIONS)
    policy = AbstractionController(cache=cache, progress=False)
    rec = run_episode(env, policy, seed=seed)
    report = find_contacts(scenario, rec["poses"], rec["actions"], env.start_times)
    assert report.contacts == [], report.contacts[:5]
    assert report.mismatches == []
    assert rec["collisions"] == []
    assert all(info.get("reached") for info in rec["final"].values()), {
        a: (i.get("pose"), policy.outcomes(rec["final"])[a]) for a, i in rec["final"].items()
    }
    return rec


def places(message: str, scenario) -> list[tuple[float, float, int]]:
    """The places a refusal names; each must lie in the workspace."""
    found = [(float(x), float(y), int(c)) for x, y, c in PLACE.findall(message)]
    (x0, x1), (y0, y1) = scenario.bounds
    assert found and all(x0 <= x <= x1 and y0 <= y <= y1 for x, y, _ in found), message
    return found


# -- robots that cannot stop ---------------------------------------------------------------


@pytest.mark.parametrize(
    "v_range, omega_range, field",
    [
        ((0.2, 1.0), (-1.5, 1.5), "v_range"),
        ((-1.0, -0.1), (-1.5, 1.5), "v_range"),
        ((0.0, 1.0), (0.5, 1.5), "omega_range"),
    ],
)
@pytest.mark.parametrize("strict", [True, False])
def test_robots_that_cannot_stop_are_refused_at_reset(v_range, omega_range, field, strict, cache):
    scenario = open_room(v_range, omega_range)
    message = refusal(scenario, cache, strict=strict)
    assert f"robot 0: {field}" in message and f"robot 1: {field}" in message
    assert "cannot stop" in message and "Least that works" in message
    assert f"{field} = [" in message


def test_robots_that_can_stop_cross_the_same_room(cache):
    arrive(open_room((0.0, 1.0)), cache)


# -- docking goals -------------------------------------------------------------------------


@pytest.mark.parametrize("reach, near", [(0.175, 0.12), (0.18, 0.12), (0.16, 0.12)])
def test_docking_goal_below_the_least_reach_is_refused(reach, near, cache):
    scenario = docking(reach, near=near, n_robots=2)
    message = refusal(scenario, cache)
    for robot in (0, 1):
        if reach - near >= 0.05:  # deep enough for the square, too close to the wall
            assert f"robot {robot}: the goal region holds a 0.05 m square only up to " in message
        else:
            assert f"robot {robot}: the goal region holds no 0.05 m square" in message
    assert "docking goal" in message and "least that works" in message
    assert "beyond 0.1800 m" in message  # m + w: the reach that works
    for _x, y, _cell in places(message, scenario):
        assert 1.7 < y < 2.0  # the goal, under the wall


def test_start_too_close_to_a_wall_is_refused(cache):
    scenario = open_room((0.0, 1.0))
    first = RobotSpec(start=(0.12, 1.5, 0.0), goal=scenario.robots[0].goal)
    scenario = scenario.replace(robots=(first, scenario.robots[1]))
    message = refusal(scenario, cache)
    assert "robot 0: the start lies only 0.120 m clear of obstacles and the boundary" in message
    assert "a start more than 0.130 m clear" in message and "radius below 0.0900 m" in message
    assert places(message, scenario)[0][:2] == (0.12, 1.5)
    assert "robot 1" not in message  # the other robot is realisable


def test_unrealisable_robots_stand_logged_with_strict_false(cache):
    scenario = docking(0.16, near=0.12, n_robots=2)
    env = zonoenv.parallel_env(scenario, max_cycles=5)
    policy = AbstractionController(cache=cache, progress=False, strict=False)
    rec = run_episode(env, policy, seed=0)
    assert np.allclose(rec["poses"][-1], rec["poses"][0])  # both stood the whole time
    events = [e for e in policy.log.events if e["kind"] == "unrealisable"]
    assert sorted(e["robot"] for e in events) == ["robot_0", "robot_1"]
    assert all("docking goal" in e["detail"] for e in events)
    assert set(policy.outcomes(rec["final"]).values()) == {"unrealisable"}


@pytest.mark.slow
@pytest.mark.parametrize("near, reach", [(0.12, 0.28), (0.12, 0.185)])
def test_docking_goals_at_or_above_the_least_reach_are_reached(near, reach, cache):
    arrive(docking(reach, near=near, n_robots=3), cache)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [2])
def test_docking_on_other_layouts(seed, cache):
    arrive(docking(0.24, near=0.12, n_robots=3, seed=seed), cache, seed=seed)


# -- narrow doors --------------------------------------------------------------------------


@pytest.mark.parametrize("width", [0.28, 0.31])
def test_door_below_the_least_width_is_refused(width, cache):
    scenario = door(width)
    message = refusal(scenario, cache)
    assert "robot 0: every way from the start to the goal narrows to" in message
    assert "wider than 0.310 m" in message  # 2 m + w: the width that works
    for x, y, _cell in places(message, scenario):
        assert abs(x - 3.1) < 0.2 and abs(y - 1.5) < 0.2  # at the door


@pytest.mark.slow
@pytest.mark.parametrize("width, n_robots", [(0.7, 2), (0.4, 2), (0.32, 1)])
def test_doors_at_or_above_the_least_width_are_passed(width, n_robots, cache):
    arrive(door(width, n_robots=n_robots), cache)
