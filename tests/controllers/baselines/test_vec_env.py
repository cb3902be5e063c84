"""ParallelVecEnv: a fixed number of robot slots through terminations and resets, under SB3."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import zonoenv
from controllers.baselines.ppo import ObservationFeatures
from controllers.baselines.vec_env import ParallelVecEnv
from zonoenv.scenario import Region, RobotSpec, Scenario

torch.set_num_threads(1)
FEATURES = ObservationFeatures()


def _fixed(name: str | Scenario, **options):
    env = zonoenv.parallel_env(name, **options)
    return lambda: env


def _sprint() -> Scenario:
    """One robot whose goal is 0.3 m straight ahead: full speed reaches it in one step."""
    return Scenario(
        name="sprint",
        tau=0.3,
        max_time=10.0,
        sensing_radius=1.0,
        bounds=((0.0, 3.0), (0.0, 2.0)),
        robots=(RobotSpec(start=(1.0, 1.0, 0.0), goal=Region.box(1.25, 1.6, 0.8, 1.2)),),
    )


def test_slots_stay_fixed_through_terminations_starts_and_resets() -> None:
    factories = [
        _fixed("paper", max_cycles=40),
        _fixed("crossing", max_cycles=25),
        _fixed("corridor_swap"),
    ]
    venv = ParallelVecEnv(factories, features=FEATURES, seed=0)
    assert venv.num_envs == 3 + 4 + 2
    obs = venv.reset()
    assert obs.shape == (9, FEATURES.dim) and obs.dtype == np.float32
    # paper's robots 1 and 2 start at 2.1 s and 6.3 s: padded with zeros until then
    assert np.any(obs[0] != 0) and not obs[1].any() and not obs[2].any()
    rng = np.random.default_rng(0)
    started_at = None
    ended = truncated = 0
    for t in range(1, 121):
        obs, rewards, dones, infos = venv.step(rng.uniform(-1, 1, (9, 2)))
        assert obs.shape == (9, FEATURES.dim) and rewards.shape == dones.shape == (9,)
        assert len(infos) == 9
        assert np.all(np.abs(obs) <= 1.0)
        for i in np.flatnonzero(dones):
            assert infos[i]["terminal_observation"].shape == (FEATURES.dim,)
        for i, info in enumerate(infos):
            if "episode" in info:  # a real robot episode ended here
                assert dones[i] and info["episode"]["l"] >= 1
                ended += 1
                truncated += info["TimeLimit.truncated"]
            elif dones[i]:  # a padding stretch ended: no reward, zero terminal observation
                assert rewards[i] == 0.0 and not info["terminal_observation"].any()
        if started_at is None and obs[1].any():
            started_at = t
            assert dones[1] and "episode" not in infos[1]  # padding ends when robot_1 starts
        if t == 25:  # crossing truncates at 25 steps: its robots' episodes end at once
            assert dones[3:7].all()
    assert started_at == 7  # 2.1 s / 0.3 s
    assert ended >= 8 and truncated >= 1


def test_reached_robot_reports_success_and_the_next_episode_starts() -> None:
    venv = ParallelVecEnv([_fixed(_sprint())], features=FEATURES, seed=1)
    first = venv.reset()
    obs, rewards, dones, infos = venv.step(np.array([[1.0, 0.0]]))  # v = 1 m/s, omega = 0
    assert dones[0] and infos[0]["is_success"] and not infos[0]["TimeLimit.truncated"]
    assert infos[0]["episode"]["l"] == 1 and infos[0]["episode"]["r"] == pytest.approx(rewards[0])
    assert rewards[0] > 10.0 - 1e-6  # goal reward plus progress
    assert infos[0]["terminal_observation"].any()
    np.testing.assert_array_equal(obs, first)  # the env was reset to the same start


def test_padding_actions_are_ignored() -> None:
    def run(pad_action: float) -> list[np.ndarray]:
        venv = ParallelVecEnv([_fixed("paper", start_noise=0.05)], features=FEATURES, seed=2)
        out = [venv.reset()]
        for _ in range(6):  # robots 1 and 2 have not started (robot 1 starts at step 7)
            a = np.array([[0.5, 0.1], [pad_action, pad_action], [-pad_action, pad_action]])
            out.append(venv.step(a)[0])
        return out

    for x, y in zip(run(1.0), run(-1.0), strict=True):
        np.testing.assert_array_equal(x, y)


def test_seeds_make_episodes_reproducible() -> None:
    def run(seed: int) -> np.ndarray:
        venv = ParallelVecEnv(
            [_fixed("crossing", start_noise=0.1, max_cycles=8)], features=FEATURES, seed=seed
        )
        rng = np.random.default_rng(0)
        out = [venv.reset()]
        out += [venv.step(rng.uniform(-1, 1, (4, 2)))[0] for _ in range(20)]
        return np.array(out)

    np.testing.assert_array_equal(run(3), run(3))
    assert not np.array_equal(run(3), run(4))


def test_factories_can_draw_new_layouts_but_not_new_sizes() -> None:
    layouts = iter(range(100))

    def random_layout():
        return zonoenv.parallel_env(f"random:n_robots=3,seed={next(layouts)}", max_cycles=3)

    venv = ParallelVecEnv([random_layout], features=FEATURES, seed=0)
    venv.reset()
    names = {venv.get_attr("scenario", [0])[0].name}
    for _ in range(7):
        venv.step(np.zeros((3, 2)))
        names.add(venv.get_attr("scenario", [0])[0].name)
    assert len(names) >= 3

    sizes = iter(["crossing", "paper"])
    bad = ParallelVecEnv([lambda: zonoenv.parallel_env(next(sizes))], features=FEATURES)
    with pytest.raises(ValueError, match="agents"):
        bad.reset()


def test_raw_observations_and_vecenv_methods() -> None:
    venv = ParallelVecEnv([_fixed("crossing"), _fixed("circle_swap:n=3")])
    assert venv.reset().shape == (7, 37)
    assert venv.get_attr("tau") == [0.3] * 7
    assert len(venv.env_method("state", indices=[0])[0]) == 8 * 4
    assert venv.env_is_wrapped(object) == [False] * 7
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((6, 2)))
    with pytest.raises(ValueError, match="differ in shape"):
        ParallelVecEnv([_fixed("crossing"), _fixed("paper", n_lidar=8)])
    with pytest.raises(ValueError, match="empty"):
        ParallelVecEnv([])


def test_sb3_ppo_learns_on_it() -> None:
    from stable_baselines3 import PPO

    venv = ParallelVecEnv(
        [_fixed("crossing", max_cycles=12), _fixed("paper", max_cycles=12)], features=FEATURES
    )
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=56, n_epochs=2, seed=0, device="cpu")
    model.learn(total_timesteps=400)
    assert model.num_timesteps >= 400
    assert len(model.ep_info_buffer) > 0  # per-robot episodes reached SB3's logger
    actions, _ = model.predict(venv.reset(), deterministic=True)
    assert actions.shape == (7, 2) and np.all(np.abs(actions) <= 1.0)
