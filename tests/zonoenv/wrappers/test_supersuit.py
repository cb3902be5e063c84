"""zonoenv.wrappers.supersuit: SuperSuit's route to SB3 with the dead-agent handling fixed.

The oracle is the raw env stepped with the same actions: the wrapper must give
the same rewards and flags while robots are live, zeros after, and end every
slot's episode together when the env's episode ends.
"""

from __future__ import annotations

import numpy as np
import pytest

import zonoenv
from zonoenv.errors import EnvStateError
from zonoenv.wrappers import black_death, sb3_vec_env

FAST = np.array([1.0, 0.0], dtype=np.float32)
STOP = np.array([0.0, 0.0], dtype=np.float32)


def _actions(agents):
    # crossing, seed 0: robot_0 drives straight to its goal (reached at step 35),
    # the others stand still until the time limit (60)
    return {a: FAST if a == "robot_0" else STOP for a in agents}


def _raw_run():
    env = zonoenv.parallel_env(scenario="crossing", max_cycles=60)
    env.reset(seed=0)
    steps = []
    while env.agents:
        steps.append(env.step(_actions(env.agents)))
    return steps


def test_matches_raw_env_then_pads_then_ends_together():
    raw = _raw_run()
    env = black_death(zonoenv.parallel_env(scenario="crossing", max_cycles=60))
    obs, _ = env.reset(seed=0)
    names = env.possible_agents
    assert env.agents == names and set(obs) == set(names)
    ended_at: dict[str, int] = {}
    for t, (r_obs, r_rew, r_term, r_trunc, _) in enumerate(raw, start=1):
        assert env.agents == names  # fixed slots all episode long
        obs, rew, term, trunc, info = env.step(_actions(names))
        assert set(obs) == set(rew) == set(term) == set(trunc) == set(info) == set(names)
        for a in names:
            if a in r_obs:
                np.testing.assert_array_equal(obs[a], r_obs[a])
                assert rew[a] == pytest.approx(float(r_rew[a]))
                assert (term[a], trunc[a]) == (bool(r_term[a]), bool(r_trunc[a]))
                if r_term[a] or r_trunc[a]:
                    ended_at[a] = t
                    np.testing.assert_array_equal(info[a]["terminal_observation"], r_obs[a])
                    assert info[a].get("TimeLimit.truncated", False) == (
                        bool(r_trunc[a]) and not bool(r_term[a])
                    )
            else:  # padding after its own end
                assert a in ended_at and ended_at[a] < t
                assert not obs[a].any() and rew[a] == 0.0 and info[a] == {}
                assert not trunc[a] and term[a] == (t == len(raw))
    assert ended_at["robot_0"] == 35 and all(ended_at[a] == 60 for a in names[1:])
    assert env.agents == []
    with pytest.raises(EnvStateError, match="reset"):
        env.step(_actions(names))
    obs, _ = env.reset(seed=1)
    assert env.agents == names


def test_unit_actions_map_onto_each_robots_box():
    raw = zonoenv.parallel_env(scenario="crossing", max_cycles=5)
    env = black_death(zonoenv.parallel_env(scenario="crossing", max_cycles=5), unit_actions=True)
    raw.reset(seed=3)
    env.reset(seed=3)
    a = np.array([0.2, -0.5], dtype=np.float32)
    space = raw.action_space("robot_0")
    u = (space.low + (a.astype(np.float64) + 1) / 2 * (space.high - space.low)).astype(np.float32)
    assert env.action_space("robot_1") == zonoenv.wrappers.supersuit._UNIT
    r = raw.step({n: u for n in raw.agents})
    w = env.step({n: a for n in env.agents})
    for n in raw.possible_agents:
        np.testing.assert_allclose(w[0][n], r[0][n], atol=1e-6)


def test_sb3_ppo_trains_through_supersuit_across_episode_ends():
    sb3 = pytest.importorskip("stable_baselines3")
    pytest.importorskip("supersuit")
    import torch

    torch.set_num_threads(1)
    venv = sb3_vec_env(zonoenv.parallel_env(scenario="crossing", max_cycles=20), num_vec_envs=2)
    assert venv.num_envs == 8
    model = sb3.PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=8 * 32 * 2)  # 64 env steps: three episode ends per copy
    assert model.num_timesteps == 8 * 64
    venv.close()


def test_sb3_vec_env_rejects_bad_counts():
    with pytest.raises(ValueError, match="num_vec_envs"):
        sb3_vec_env(zonoenv.parallel_env(scenario="crossing"), num_vec_envs=0)
