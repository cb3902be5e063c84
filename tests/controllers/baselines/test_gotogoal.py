"""GoToGoal: pure pursuit on the zonotope route path, alone and in a fleet."""

from __future__ import annotations

import numpy as np
import pytest

import zonoenv
from controllers.base import run_episode
from controllers.baselines import GoToGoal
from controllers.baselines.gotogoal import PathSet, route_paths
from zonoenv.scenario import Region, RobotSpec, Scenario, load


def _flags(env) -> tuple[np.ndarray, np.ndarray]:
    """Per robot: reached its goal, collided (from the env's global state)."""
    state = env.state().reshape(-1, 8)
    return state[:, 6] > 0, state[:, 7] > 0


ALONE = [
    (name, i)
    for name in ("paper", "crossing", "corridor_swap", "scots_vehicle")
    for i in range(load(name).n_robots)
]


@pytest.mark.parametrize(("name", "robot"), ALONE)
def test_reaches_alone_without_contact(name: str, robot: int) -> None:
    scenario = load(name)
    alone = scenario.replace(robots=(scenario.robots[robot],))
    env = zonoenv.parallel_env(alone)
    run_episode(env, GoToGoal(), seed=0)
    reached, collided = _flags(env)
    assert reached[0], f"{name} robot {robot} did not reach in {env.step_count} steps"
    assert not collided[0]


def test_reaches_alone_with_start_noise() -> None:
    scenario = load("paper")
    for k, robot in enumerate(scenario.robots):
        env = zonoenv.parallel_env(scenario.replace(robots=(robot,)), start_noise=[0.05, 0.05, 0.3])
        run_episode(env, GoToGoal(), seed=k)
        reached, collided = _flags(env)
        assert reached[0] and not collided[0]


def _roll(env, policy, seed: int) -> list[dict[str, np.ndarray]]:
    """Run an episode, checking every action against the live agents and their spaces."""
    observations, infos = env.reset(seed=seed)
    policy.reset(env, seed)
    actions = []
    while env.agents:
        act = policy.act(observations, infos)
        assert set(act) == set(env.agents)
        for agent, u in act.items():
            assert env.action_space(agent).contains(u.astype(np.float32)), (agent, u)
            if not infos[agent]["active"]:
                assert np.all(u == 0.0)
        actions.append({a: u.copy() for a, u in act.items()})
        observations, _, _, _, infos = env.step(act)
    return actions


@pytest.mark.parametrize("name", ["paper", "crossing", "circle_swap:n=4"])
def test_full_episode_actions_in_space_and_deterministic(name: str) -> None:
    env = zonoenv.parallel_env(name, start_noise=0.05, start_time_jitter=0.5)
    first = _roll(env, GoToGoal(), seed=3)
    again = _roll(env, GoToGoal(), seed=3)
    assert len(first) == len(again) > 0
    for a, b in zip(first, again, strict=True):
        assert a.keys() == b.keys()
        assert all(np.array_equal(a[k], b[k]) for k in a)


def test_ignores_other_robots_and_collides_head_on() -> None:
    """The point of the baseline: without coordination the crossing robots collide."""
    env = zonoenv.parallel_env("crossing")
    run_episode(env, GoToGoal(), seed=0)
    assert _flags(env)[1].sum() >= 2


def test_path_progress_does_not_skip_to_a_parallel_leg() -> None:
    """A U-shaped path whose return leg passes 0.3 m from the robot: progress stays on leg 1."""
    path = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 0.3], [0.0, 0.3]])
    paths = PathSet([path])
    rows = np.array([0])
    s = paths.project(rows, np.array([[1.0, 0.25]]), np.array([0.8]), window=0.6)
    assert s[0] == pytest.approx(1.0)
    assert np.allclose(paths.point_at(rows, np.array([3.15])), [[3.0, 0.15]])
    assert np.allclose(paths.point_at(rows, np.array([99.0])), [[0.0, 0.3]])


def test_route_paths_start_at_the_starts_and_end_in_the_goals() -> None:
    scenario = load("paper")
    paths, straight = route_paths(scenario)
    assert straight == []
    for robot, path in zip(scenario.robots, paths, strict=True):
        assert np.allclose(path[0], robot.start[:2])
        assert robot.goal.contains(*path[-1])


@pytest.mark.parametrize(
    "kwargs", [{"lookahead": 0.0}, {"heading_gain": 1.5}, {"window": -1.0}, {"lookahead": "1"}]
)
def test_bad_arguments_raise(kwargs: dict) -> None:
    with pytest.raises(ValueError, match="GoToGoal"):
        GoToGoal(**kwargs)


def test_act_before_reset_raises() -> None:
    with pytest.raises(RuntimeError, match="reset"):
        GoToGoal().act({"robot_0": np.zeros(37)}, {"robot_0": {}})


def test_robot_without_a_route_follows_the_straight_segment() -> None:
    """A start 0.15 m from a wall lies in no free cell (the covering keeps r + eps = 0.3 m)."""
    scenario = Scenario(
        name="tight",
        tau=0.3,
        max_time=30.0,
        sensing_radius=1.0,
        bounds=((0.0, 6.0), (0.0, 3.0)),
        obstacles=(Region.box(2.0, 3.0, 0.0, 1.2),),
        robots=(RobotSpec(start=(1.85, 0.5, 1.57), goal=Region.box(4.5, 5.5, 2.0, 2.8)),),
    )
    paths, straight = route_paths(scenario)
    assert straight == [0]
    np.testing.assert_allclose(paths[0], [[1.85, 0.5], [5.0, 2.4]])
    policy = GoToGoal()
    env = zonoenv.parallel_env(scenario)
    run_episode(env, policy, seed=0)  # runs; the segment cuts the box, so it may well collide
    assert policy.straight_line == [0]
