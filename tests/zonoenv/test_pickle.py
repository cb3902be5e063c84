"""The env survives pickle and cloudpickle (vector-env wrappers copy it into workers)."""

from __future__ import annotations

import pickle

import cloudpickle
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence

import zonoenv

from .env_helpers import random_actions


def _continue(env, rng_seed, steps):
    rng = np.random.default_rng(rng_seed)
    out = []
    for _ in range(steps):
        if not env.agents:
            out.append(env.reset())
        out.append(env.step(random_actions(env, rng)))
        out.append(env.poses.copy())
    return out


@pytest.mark.parametrize("dumps", [pickle.dumps, cloudpickle.dumps])
@pytest.mark.parametrize("name", ["paper", "random"])
def test_round_trip_mid_episode_gives_identical_steps(dumps, name):
    env = zonoenv.parallel_env(name, start_noise=0.02, start_time_jitter=0.2)
    env.reset(seed=5)
    rng = np.random.default_rng(9)
    for _ in range(4):
        env.step(random_actions(env, rng))
    clone = pickle.loads(dumps(env))
    assert clone.world.space is not env.world.space  # rebuilt, not shared
    assert data_equivalence(_continue(clone, 1, 60), _continue(env, 1, 60))


def test_round_trip_before_reset_and_after_rendering():
    env = zonoenv.parallel_env("paper", render_mode="rgb_array")
    clone = pickle.loads(pickle.dumps(env))
    clone.reset(seed=0)
    env.reset(seed=0)
    frame = env.render()
    clone2 = cloudpickle.loads(cloudpickle.dumps(env))  # with a live renderer
    np.testing.assert_array_equal(clone2.render(), frame)
    np.testing.assert_array_equal(clone.render(), frame)


def test_aec_form_pickles():
    aec = zonoenv.env("crossing")
    aec.reset(seed=0)
    clone = cloudpickle.loads(cloudpickle.dumps(aec))
    for e in (aec, clone):
        for _ in range(4):
            e.step(np.zeros(2, np.float32))
    np.testing.assert_array_equal(clone.unwrapped.poses, aec.unwrapped.poses)
