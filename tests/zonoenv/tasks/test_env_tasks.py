"""Tasks in the env: automaton state, termination, rewards, observation, infos; checked
step by step against the independent monitor (``monitor.py``, ``ltlf_oracle.py``)."""

from __future__ import annotations

import numpy as np
import pytest

import zonoenv
import zonoenv.scenario as S
from tests.zonoenv.tasks import monitor
from zonoenv.errors import OptionError, ScenarioError

OPEN = """
name = "open"
tau = 0.3
max_time = 60.0
sensing_radius = 1.5

[workspace]
bounds = [[0.0, 8.0], [0.0, 6.0]]

[[regions]]
name = "a"
box = [1.0, 2.0, 4.0, 5.0]

[[regions]]
name = "b"
box = [6.0, 7.0, 4.0, 5.0]

[[regions]]
name = "hazard"
polygon = [[3.5, 0.5], [4.5, 0.5], [4.0, 1.5]]

[[robots]]
start = [1.0, 1.0, 0.0]
task = "F(a & F b) & G !hazard"

[[robots]]
start = [7.0, 1.0, 3.14159]
task = "G !hazard & F a"
start_time = 1.0

[[robots]]
start = [4.0, 3.0, 0.0]
goal = { box = [3.5, 4.5, 4.5, 5.5] }
"""


def _drive(infos: dict, agents: list[str], aim: dict[str, np.ndarray]) -> dict:
    """A unicycle P-law toward ``aim[agent]`` (default: the env's task target)."""
    out = {}
    for a in agents:
        p = infos[a]["pose"]
        t = aim.get(a, infos[a]["task_target"])
        e = (np.arctan2(t[1] - p[1], t[0] - p[0]) - p[2] + np.pi) % (2 * np.pi) - np.pi
        out[a] = np.array([0.8 if abs(e) < 0.4 else 0.0, np.clip(2.0 * e, -1.5, 1.5)])
    return out


def _episode(s, aim, seed=0, **options):
    env = zonoenv.parallel_env(s, **options)
    _, infos = env.reset(seed=seed)
    n = s.n_robots
    poses, active, done, failed = [env.poses.copy()], [], [], []
    rewards, terms = [], []
    last = {a: dict(infos[a]) for a in env.agents}
    while env.agents:
        act = _drive(infos, env.agents, aim)
        live = set(env.agents)
        active.append([a in live and bool(last[a]["active"]) for a in env.possible_agents])
        _obs, r, te, _tr, infos = env.step(act)
        poses.append(env.poses.copy())
        for a, info in infos.items():
            last[a] = dict(info)
        done.append([bool(last[a]["task_done"]) for a in env.possible_agents])
        failed.append([bool(last[a]["task_failed"]) for a in env.possible_agents])
        rewards.append(r)
        terms.append(te)
    return env, np.array(poses), np.array(active).reshape(-1, n), done, failed, rewards, terms


def test_task_done_agrees_with_the_independent_monitor():
    s = S.loads(OPEN)
    hazard = np.array([4.0, 0.9])
    _env, poses, active, done, failed, rewards, terms = _episode(s, {"robot_1": hazard})
    # robot 0 follows its targets: a, then b, and is done exactly when the monitor says
    v0 = monitor.verdicts(s, 0, poses, active[:, 0])
    first = v0.index(True)
    assert [d[0] for d in done[: first - 1]] == [False] * (first - 1)
    assert done[first - 1][0] and terms[first - 1]["robot_0"]
    assert rewards[first - 1]["robot_0"] > 9.0  # goal_reward 10 less a step's time penalty
    # robot 1 drives into the hazard: its task fails (no continuation can satisfy it)
    v1 = monitor.verdicts(s, 1, poses, active[:, 1])
    k = next(k for k, f in enumerate(failed) if f[1])
    assert not any(v1) and terms[k]["robot_1"]
    assert rewards[k]["robot_1"] < -9.0
    shapes = monitor.region_shapes(s)
    assert "hazard" in monitor.label(shapes, poses[k + 1, 1])
    assert all("hazard" not in monitor.label(shapes, poses[j, 1]) for j in range(k + 1))


def test_observation_and_infos_of_a_task_scenario():
    s = S.loads(OPEN)
    env = zonoenv.parallel_env(s, task_obs_states=8)
    obs, infos = env.reset(seed=0)
    base = 5 + 4 * env.k_neighbors + env.n_lidar
    assert env.observation_space("robot_0").shape == (base + 8,)
    for a in env.agents:
        assert env.observation_space(a).contains(obs[a])
        assert set(infos[a]) >= {"task_state", "task_done", "task_failed", "task_target"}
    one_hot = obs["robot_0"][base:]
    assert one_hot.sum() == 1.0 and one_hot[infos["robot_0"]["task_state"]] == 1.0
    assert obs["robot_2"][base:].sum() == 0.0  # a goal robot
    assert infos["robot_2"]["task_state"] == -1
    # the observation's goal entries point at the next target (region a's centre)
    assert np.allclose(infos["robot_0"]["task_target"], [1.5, 4.5])
    arr = zonoenv.parallel_env(s, array_infos=True)
    _, ainfos = arr.reset(seed=0)
    assert isinstance(ainfos["robot_0"]["task_state"], int)
    assert ainfos["robot_0"]["task_target"].shape == (2,)


def test_reach_avoid_scenarios_have_no_task_keys():
    env = zonoenv.parallel_env("crossing")
    obs, infos = env.reset(seed=0)
    assert not any(k.startswith("task_") for k in infos["robot_0"])
    assert obs["robot_0"].shape == (5 + 4 * env.k_neighbors + env.n_lidar,)


def test_too_few_observed_states_is_an_option_error():
    with pytest.raises(OptionError, match="task_obs_states"):
        zonoenv.parallel_env(S.loads(OPEN), task_obs_states=2)


def test_vector_env_refuses_tasks():
    with pytest.raises(ScenarioError, match=r"robots\[0\]\.task.*vector env"):
        zonoenv.vector_env(S.loads(OPEN), num_envs=2)


def test_start_letter_is_read_at_reset():
    """A robot that starts inside region a has read it: its next target is b."""
    s = S.loads(OPEN.replace("start = [1.0, 1.0, 0.0]", "start = [1.5, 4.5, 0.0]"))
    env = zonoenv.parallel_env(s)
    _, infos = env.reset(seed=0)
    assert np.allclose(infos["robot_0"]["task_target"], [6.5, 4.5])
