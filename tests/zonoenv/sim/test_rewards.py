"""The one reward formula: closed form, and the env's rewards against it (shapely distances)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st

import zonoenv
from zonoenv.scenario import Region, RobotSpec, Scenario
from zonoenv.sim.rewards import (
    contact_reward,
    contact_rewards,
    motion_reward,
    motion_rewards,
    step_params,
)

real = st.floats(-100, 100, allow_nan=False)


@given(real, real, real, real, real, st.booleans())
def test_motion_reward_is_progress_minus_time_plus_goal(w_p, w_t, w_g, d0, d1, reached):
    params = step_params(0.3, 1e-9, w_p, w_t, w_g)
    expected = w_p * (d0 - d1) - w_t + (w_g if reached else 0.0)
    assert motion_reward(params, d0, d1, reached) == pytest.approx(expected, abs=1e-9)


def test_motion_rewards_give_robots_not_started_nothing():
    params = step_params(0.3, 1e-9, 1.0, 0.01, 10.0)
    d0, d1 = np.array([2.0, 2.0, 0.5]), np.array([1.5, 1.5, 0.0])
    started = np.array([True, False, True])
    reward, reached = np.empty(3), np.empty(3, dtype=bool)
    assert motion_rewards(params, d0, d1, started, reward, reached)
    assert reward.tolist() == pytest.approx([0.49, 0.0, 10.49])
    assert reached.tolist() == [False, False, True]


@pytest.mark.parametrize(
    ("hit", "reached", "terminate", "expected"),
    [
        (False, True, True, (11.0, True)),
        (True, False, True, (-9.0, False)),
        (True, True, True, (-9.0, False)),  # no goal after a contact: 11 - 10 - 10
        (True, True, False, (1.0, True)),  # contacts do not terminate: the goal counts
    ],
)
def test_contact_reward(hit, reached, terminate, expected):
    assert contact_reward(1.0 + 10.0 * reached, reached, hit, terminate, 10.0, 10.0) == expected
    reward, got = np.array([1.0 + 10.0 * reached]), np.array([reached])
    contact_rewards(reward, got, np.array([hit]), terminate, 10.0, 10.0)
    assert (reward[0], got[0]) == expected


def _goal_scenario(goal: Region) -> Scenario:
    return Scenario(
        name="reward",
        tau=0.5,
        max_time=20.0,
        sensing_radius=1.0,
        bounds=((0.0, 10.0), (0.0, 10.0)),
        robots=(RobotSpec(start=(1.0, 1.0, math.pi / 4), goal=goal),),
    )


@pytest.mark.parametrize(
    "goal",
    [Region.box(6.0, 7.0, 6.0, 7.0), Region.from_polygon([(6, 6), (8, 6), (6, 8)])],
    ids=["box", "polygon"],
)
def test_env_rewards_follow_the_formula_with_shapely_distances(goal):
    """Drive at the goal: each step's reward is the drop of the shapely distance, minus time."""
    env = zonoenv.parallel_env(
        _goal_scenario(goal), progress_reward=2.0, time_penalty=0.05, goal_reward=7.0
    )
    _, infos = env.reset(seed=0)
    region = goal.polygon
    d = shapely.distance(region, shapely.Point(infos["robot_0"]["pose"][:2]))
    for _ in range(40):
        _, rewards, terms, _, infos = env.step({"robot_0": np.array([1.0, 0.0], np.float32)})
        d_new = shapely.distance(region, shapely.Point(infos["robot_0"]["pose"][:2]))
        goal_part = 7.0 if terms["robot_0"] else 0.0
        assert rewards["robot_0"] == pytest.approx(2.0 * (d - d_new) - 0.05 + goal_part, abs=1e-9)
        d = d_new
        if terms["robot_0"]:
            break
    assert terms["robot_0"] and infos["robot_0"]["reached"]
