"""The abstraction controller on LTLf tasks: every task done, zero contacts (the independent
oracle), and ``task_done`` as the independent LTLf monitor says, step by step."""

from __future__ import annotations

import numpy as np
import pytest

import zonoenv
import zonoenv.scenario as S
from controllers import AbstractionController
from controllers.abstraction.store import ControllerCache
from controllers.base import rollout
from controllers.errors import ControllerError
from tests.controllers.coordination.oracle import find_contacts
from tests.zonoenv.tasks import monitor

ENV_OPTIONS = {"start_noise": (0.02, 0.02, 0.02), "start_time_jitter": 0.5}


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return ControllerCache(tmp_path_factory.mktemp("tasks"))


def run_checked(label: str, seed: int, cache: ControllerCache) -> dict:
    """One episode: no contact (oracle), the env's moves as the flow says, every robot done,
    and each task robot's ``task_done`` equal to the monitor's verdict at every step."""
    scenario = S.load(label)
    env = zonoenv.parallel_env(scenario, **ENV_OPTIONS)
    policy = AbstractionController(cache=cache, progress=False)
    n = scenario.n_robots
    names = env.possible_agents
    poses, actions, active, done = [], [], [], []
    last: dict[str, dict] = {}
    for step in rollout(env, policy, seed, None):
        poses.append(env.poses.copy())
        if step.number > 0:
            row = np.full((n, 2), np.nan)
            for a, u in step.actions.items():
                row[names.index(a)] = u
            actions.append(row)
            active.append([bool(last[a]["active"]) if a in step.actions else False for a in names])
        for a, info in step.infos.items():
            last[a] = dict(info)
        done.append([bool(last[a].get("task_done")) for a in names])
    poses, actions = np.array(poses), np.array(actions).reshape(-1, n, 2)
    report = find_contacts(scenario, poses, actions, env.start_times)
    assert report.contacts == [], f"{label} seed={seed}: {report.contacts[:5]}"
    assert report.mismatches == []
    assert all(last[a]["reached"] for a in names), {a: last[a]["reached"] for a in names}
    active = np.array(active).reshape(-1, n)
    for i, r in enumerate(scenario.robots):
        if r.task is None:
            continue
        verdict = monitor.verdicts(scenario, i, poses, active[:, i])
        first = verdict.index(True)  # the env ends the robot at its first accepted prefix
        assert [d[i] for d in done[: first + 1]] == verdict[: first + 1], (label, seed, i)
        assert not any(verdict[:first]) and done[first][i]
    return last


SHIPPED = [("depot", 0), ("depot", 3), ("patrol", 0), ("patrol", 5)]


@pytest.mark.slow
@pytest.mark.parametrize(("label", "seed"), SHIPPED)
def test_shipped_task_scenarios(label, seed, cache):
    run_checked(label, seed, cache)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 4])
def test_generated_task_scenarios(seed, cache):
    run_checked(f"tasks:family=doorways,n_robots=3,size=8,seed={seed}", seed, cache)


NARROW = """
name = "narrow"
tau = 0.3
max_time = 30.0
sensing_radius = 1.5

[workspace]
bounds = [[0.0, 6.0], [0.0, 4.0]]

[[obstacles]]
box = [3.0, 3.2, 0.0, 4.0]

[[regions]]
name = "nook"
box = [0.0, 0.5, 0.0, 0.5]

[[robots]]
start = [2.0, 2.0, 0.0]
task = "F nook"

[abstraction]
eps = 0.2
state_eta = [0.05, 0.05, 0.05]
input_eta = [0.1, 0.1]
horizon = 3
zonotopes = 12
"""


def test_a_task_that_the_controller_clearance_cannot_satisfy_is_refused(tmp_path):
    """The nook is within reach at the robot's radius (0.1 m, the env's validation) but
    not at the controller's clearance (radius + eps = 0.3 m): refused at reset."""
    s = S.loads(NARROW.replace("box = [0.0, 0.5, 0.0, 0.5]", "box = [0.0, 0.28, 0.0, 0.28]"))
    env = zonoenv.parallel_env(s)
    env.reset(seed=0)
    policy = AbstractionController(cache=ControllerCache(tmp_path), progress=False)
    with pytest.raises(ControllerError, match=r"robot 0: no path .*clearance 0\.3 m.*'F nook'"):
        policy.reset(env, seed=0)
