"""Baselines on LTLf tasks: the route to the next target, and PPO features with the
automaton state."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import zonoenv
from controllers import run_episode
from controllers.baselines import GoToGoal
from controllers.baselines.ppo_actor import ObservationFeatures

ROOT = Path(__file__).resolve().parents[3]


def test_features_pass_the_automaton_state_through():
    env = zonoenv.parallel_env("patrol", task_obs_states=8)
    obs, _ = env.reset(seed=0)
    f = ObservationFeatures.for_env(env)
    assert f.task_states == 8 and f.obs_dim == obs["robot_0"].shape[0]
    x = f(np.stack([obs[a] for a in env.agents]))
    assert x.shape == (2, f.dim)
    assert np.array_equal(x[:, -8:], np.stack([obs[a][-8:] for a in env.agents]))
    with pytest.raises(ValueError, match="task states"):
        ObservationFeatures().check_env(env)


def test_gotogoal_follows_the_next_targets_of_the_depot():
    """GoToGoal visits pickup, drop-off and charger in order on depot (no hazard on its
    routes there) and the env ends the robots as done."""
    env = zonoenv.parallel_env("depot")
    rec = run_episode(env, GoToGoal(), seed=0)
    assert {a: i["task_done"] for a, i in rec["final"].items()} == dict.fromkeys(
        env.possible_agents, True
    )


@pytest.mark.slow
def test_train_ppo_tasks_smoke(tmp_path):
    out = tmp_path / "ppo"
    subprocess.run(
        [sys.executable, str(ROOT / "examples" / "train_ppo_tasks.py"), "--total-timesteps",
         "256", "--train-layouts", "1", "--copies", "2", "--eval-layouts", "1",
         "--out-dir", str(out)],
        check=True, cwd=tmp_path, timeout=900,
    )  # fmt: skip
    assert (out / "ppo_tasks.npz").is_file() and (out / "ppo_tasks.json").is_file()
