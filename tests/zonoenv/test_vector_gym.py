"""The vector env under Gymnasium's vector wrappers (``per_copy=True``), and ``render``."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.wrappers.vector import RecordEpisodeStatistics

import zonoenv
from zonoenv.errors import OptionError


def _steps(venv, rng, k):
    low, high = venv.single_action_space.low, venv.single_action_space.high
    for _ in range(k):
        u = rng.uniform(low, high, size=(venv.num_envs, *low.shape)).astype(np.float32)
        yield venv.step(u)


def test_record_episode_statistics_counts_every_copys_fleet_return():
    plain = zonoenv.vector_env("crossing", 4, max_cycles=30, start_noise=0.05)
    venv = RecordEpisodeStatistics(
        zonoenv.vector_env("crossing", 4, max_cycles=30, start_noise=0.05, per_copy=True)
    )
    plain.reset(seed=3)
    venv.reset(seed=3)
    rng_a, rng_b = np.random.default_rng(0), np.random.default_rng(0)
    returns, lengths, episodes = np.zeros(4), np.zeros(4, int), []
    for (o1, r1, _te1, _tr1, i1), (o2, r2, te2, tr2, i2) in zip(
        _steps(plain, rng_a, 100), _steps(venv, rng_b, 100), strict=True
    ):
        np.testing.assert_array_equal(o1, o2)
        assert r2.shape == te2.shape == tr2.shape == (4,)
        np.testing.assert_array_equal(i2["robot_reward"], r1)  # per robot, kept in infos
        np.testing.assert_allclose(r2, r1.sum(axis=1))
        fresh = i1["autoreset"]
        returns[fresh], lengths[fresh] = 0.0, 0
        returns += r1.sum(axis=1)
        lengths += ~fresh
        done = te2 | tr2
        assert not (te2 & tr2).any()
        # a copy's episode ends in the step its last robot finishes (max_cycles: truncated)
        np.testing.assert_array_equal(done, ~i1["live"].any(axis=1) & ~fresh)
        if done.any():
            assert "episode" in i2
            np.testing.assert_allclose(i2["episode"]["r"][done], returns[done])
            np.testing.assert_array_equal(i2["episode"]["l"][done], lengths[done])
            episodes += np.flatnonzero(done).tolist()
    assert len(episodes) >= 8  # autoresets happened, every copy finished episodes
    assert set(episodes) == {0, 1, 2, 3}


def test_a_copy_whose_robots_all_terminate_is_terminated_not_truncated():
    venv = zonoenv.vector_env("circle_swap:n=2", 1, per_copy=True)
    venv.reset(seed=0)
    # both robots at full speed along their headings: head-on, they end by contact
    u = np.zeros((1, venv.max_robots, 2), np.float32)
    u[..., 0] = 1.0
    for _ in range(200):
        _, _, te, tr, info = venv.step(u)
        if te.any() or tr.any():
            break
    assert te[0] and not tr[0]
    assert info["robot_terminated"][0, :2].all() and not info["robot_truncated"].any()


def test_reset_options_other_than_reset_mask_are_refused():
    venv = zonoenv.vector_env("paper", 2)
    with pytest.raises(OptionError, match=r"unknown options \['seed_mask'\]"):
        venv.reset(seed=0, options={"seed_mask": np.ones(2, bool)})
    venv.reset(seed=0, options={})


@pytest.mark.parametrize("spec", ["paper", "random:n_robots=4"])
def test_render_draws_the_chosen_copy_as_the_parallel_env_draws_it(spec):
    venv = zonoenv.vector_env(spec, 3, render_mode="rgb_array", render_copy=2)
    venv.reset(seed=5)
    env = zonoenv.parallel_env(spec, render_mode="rgb_array")
    env.reset(seed=7)  # copy c is seeded seed + c
    rng = np.random.default_rng(1)
    for _ in range(3):
        u = rng.uniform(0.0, 0.5, size=(3, venv.max_robots, 2)).astype(np.float32)
        venv.step(u)
        env.step({a: u[2, int(a.split("_")[1])] for a in env.agents})
    image = venv.render()
    assert image.dtype == np.uint8 and image.ndim == 3 and image.shape[2] == 3
    np.testing.assert_array_equal(image, env.render())
    venv.render_copy = 0
    assert not np.array_equal(venv.render(), image)
    venv.close()


def test_render_options_are_checked():
    with pytest.raises(OptionError, match="render_mode"):
        zonoenv.vector_env("paper", 2, render_mode="ascii")
    with pytest.raises(OptionError, match="render_copy"):
        zonoenv.vector_env("paper", 2, render_mode="rgb_array", render_copy=2)
    assert zonoenv.vector_env("paper", 2).render() is None  # no render_mode: a warning
