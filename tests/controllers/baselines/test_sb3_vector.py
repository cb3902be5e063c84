"""VectorVecEnv: the same slots, rewards, dones and infos as ParallelVecEnv, and PPO on it."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import zonoenv
from controllers.baselines.ppo import ObservationFeatures
from controllers.baselines.sb3_vector import VectorVecEnv
from controllers.baselines.vec_env import ParallelVecEnv

torch.set_num_threads(1)
FEATURES = ObservationFeatures()
NAMES = ["paper", "crossing", "corridor_swap", "circle_swap:n=4"]


def test_same_stream_as_the_per_env_adapter() -> None:
    """Deterministic scenarios (no start noise): both adapters must agree exactly."""
    options = {"max_cycles": 40}
    envs = [zonoenv.parallel_env(n, **options) for n in NAMES]
    old = ParallelVecEnv([(lambda e=e: e) for e in envs], features=FEATURES, seed=0)
    new = VectorVecEnv.from_scenarios(NAMES, features=FEATURES, seed=0, **options)
    assert new.num_envs == old.num_envs == 3 + 4 + 2 + 4
    assert np.array_equal(old.reset(), new.reset())
    rng = np.random.default_rng(1)
    episodes = 0
    for t in range(200):
        a = rng.uniform(-1, 1, (old.num_envs, 2))
        o1, r1, d1, i1 = old.step(a)
        o2, r2, d2, i2 = new.step(a)
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2) and np.array_equal(d1, d2), t
        assert o2.dtype == np.float32 and r2.dtype == np.float32 and d2.dtype == bool
        for x, y in zip(i1, i2, strict=True):
            assert x.keys() == y.keys(), t
            for key in x:
                if key == "terminal_observation":
                    assert np.array_equal(x[key], y[key])
                elif key == "episode":
                    assert (x[key]["r"], x[key]["l"]) == (y[key]["r"], y[key]["l"])
                    episodes += 1
                else:
                    assert x[key] == y[key]
    assert episodes > 10


def test_generator_copies_and_vecenv_wrappers() -> None:
    from stable_baselines3.common.vec_env import VecCheckNan, VecMonitor

    venv = VectorVecEnv.from_scenarios(
        ["random:n_robots=3"], copies=3, features=FEATURES, seed=4, max_cycles=20
    )
    assert venv.num_envs == 9
    wrapped = VecCheckNan(VecMonitor(venv), raise_exception=True)
    obs = wrapped.reset()
    assert obs.shape == (9, FEATURES.dim)
    rng = np.random.default_rng(0)
    layouts = set()
    for _ in range(60):
        obs, rew, done, infos = wrapped.step(rng.uniform(-1, 1, (9, 2)).astype(np.float32))
        assert np.all(np.abs(obs) <= 1.0) and rew.shape == done.shape == (9,)
        for i in np.flatnonzero(done):
            assert infos[i]["terminal_observation"].shape == (FEATURES.dim,)
        layouts.add(tuple(venv.venv.layouts.envs[0].scenario.robots[0].start))
    assert len(layouts) > 1  # new layouts per episode
    assert venv.get_attr("num_envs") == [3] * 9
    assert venv.env_is_wrapped(object) == [False] * 9
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="disabled"):
        VectorVecEnv(zonoenv.vector_env("paper", 2))


def test_short_ppo_learn() -> None:
    from stable_baselines3 import PPO

    venv = VectorVecEnv.from_scenarios(["paper", "crossing"], copies=2, features=FEATURES)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=2 * 32 * venv.num_envs)
    assert model.num_timesteps >= 2 * 32 * venv.num_envs
