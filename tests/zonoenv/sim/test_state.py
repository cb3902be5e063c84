"""FleetLayout (the arrays a scenario fixes) and FleetState, shared by env and vector env."""

from __future__ import annotations

import math

import numpy as np
import pytest

import zonoenv
from zonoenv import limits
from zonoenv.errors import ScenarioError
from zonoenv.scenario import Region, RobotSpec, Scenario
from zonoenv.sim.collision import CollisionWorld
from zonoenv.sim.state import FleetLayout, FleetState, check_pair_memory


def _scenario() -> Scenario:
    return Scenario(
        name="layout",
        tau=0.3,
        max_time=10.0,
        sensing_radius=1.0,
        bounds=((0.0, 10.0), (0.0, 8.0)),
        obstacles=(Region.box(4.0, 5.0, 0.0, 3.0),),
        robots=(
            RobotSpec(start=(1.0, 1.0, 3.5), goal=Region.box(8, 9, 6, 7), v_range=(0.0, 0.7)),
            RobotSpec(
                start=(1.0, 6.0, 0.0),
                goal=Region.from_polygon([(7, 1), (9, 1), (8, 3)]),
                start_time=1.0,
            ),
        ),
    )


def test_layout_of_a_scenario():
    s = _scenario()
    lay = FleetLayout.build(s, CollisionWorld(s))
    assert lay.n == 2 and lay.max_steps == math.ceil(10.0 / 0.3)
    assert lay.nominal_starts[0, 2] == pytest.approx(3.5 - 2 * math.pi)  # wrapped to [-pi, pi)
    assert lay.nominal_start_times.tolist() == [0.0, 1.0]
    assert lay.bounds.tolist() == [0.0, 10.0, 0.0, 8.0]
    assert lay.goal_box[0].tolist() == [8.0, 9.0, 6.0, 7.0] and lay.has_polygon_goals
    assert lay.target[0].tolist() == [8.5, 6.5]
    # 4 obstacle edges then the 4 walls, in normal form (5 rows)
    assert lay.edges.shape == (5, 8) and lay.n_obstacle_edges == 4
    # the float32 roundings of a bound count as the bound
    assert lay.u_high[0, 0] == 0.7 and lay.u_check_high[0, 0] >= float(np.float32(0.7))


def test_env_and_its_layout_agree():
    env = zonoenv.parallel_env(_scenario())
    env.reset(seed=0)
    assert env.layout.n == len(env.possible_agents)
    for i, agent in enumerate(env.possible_agents):
        space = env.action_space(agent)
        assert space.high.tolist() == env.layout.u_high[i].astype(np.float32).tolist()
    assert np.array_equal(env.poses, env.layout.nominal_starts)


def test_unknown_state_and_touching_marks():
    state = FleetState.unknown(np.zeros((3, 3)))
    assert np.isinf(state.dist).all() and (state.goal_dist == 0).all()
    state.mark_touching(np.array([True, False, False]), np.array([False, False, True]))
    assert state.free_obstacle.tolist() == [-np.inf, np.inf, np.inf]
    assert state.free_wall.tolist() == [np.inf, np.inf, -np.inf]


def test_pair_memory_is_checked_before_anything_is_allocated():
    with limits.override(max_env_bytes=40 * 99 * 99):
        check_pair_memory(99)
        with pytest.raises(ScenarioError, match="max_env_bytes") as info:
            check_pair_memory(100)
    assert info.value.field == "robots" and info.value.value == "<100 robots>"
