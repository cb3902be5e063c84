"""PPOPolicy: the shipped checkpoint, its features and action map, and the numpy actor."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import zonoenv
from controllers.baselines import PPOPolicy
from controllers.baselines.ppo import (
    DEFAULT_CHECKPOINT,
    ObservationFeatures,
    load_actor,
    to_box,
)

ROOT = Path(__file__).resolve().parents[3]


def _roll(env, policy, seed: int) -> list[dict[str, np.ndarray]]:
    observations, infos = env.reset(seed=seed)
    policy.reset(env, seed)
    out = []
    while env.agents:
        act = policy.act(observations, infos)
        assert set(act) == set(env.agents)
        for agent, u in act.items():
            assert env.action_space(agent).contains(u.astype(np.float32)), (agent, u)
            if not infos[agent]["active"]:
                assert np.all(u == 0.0)
        out.append(act)
        observations, _, _, _, infos = env.step(act)
    return out


@pytest.mark.parametrize("name", ["paper", "crossing", "circle_swap"])
def test_shipped_checkpoint_runs_full_episodes_deterministically(name: str) -> None:
    policy = PPOPolicy()
    env = zonoenv.parallel_env(name, start_noise=0.05, start_time_jitter=0.5)
    first, again = _roll(env, policy, 5), _roll(env, policy, 5)
    assert len(first) == len(again) > 0
    for a, b in zip(first, again, strict=True):
        assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def test_shipped_checkpoint_records_how_it_was_trained() -> None:
    assert DEFAULT_CHECKPOINT.is_file()
    assert DEFAULT_CHECKPOINT.stat().st_size < 200_000
    record = json.loads(DEFAULT_CHECKPOINT.with_suffix(".json").read_text())
    assert record["command"].startswith("python examples/train_ppo.py")
    for key in ("seed", "timesteps", "wall_time_s", "final_mean_return", "features"):
        assert key in record
    _, features, meta = load_actor(DEFAULT_CHECKPOINT)
    assert meta["seed"] == record["seed"] and features == ObservationFeatures(**record["features"])


def test_shipped_checkpoint_was_trained_on_a_distribution_and_scored_on_held_out_maps() -> None:
    from controllers.evaluation.episodes import _SEED_MODULUS

    stem = str(DEFAULT_CHECKPOINT.with_suffix(""))
    record = json.loads(DEFAULT_CHECKPOINT.with_suffix(".json").read_text())
    split = record["split"]
    assert len(split["held_out_families"]) >= 3 and split["train_families"]
    assert not set(split["train_families"]) & set(split["held_out_families"])
    assert split["train_seeds"][0] >= _SEED_MODULUS  # above every bench layout seed
    assert min(split["train_robots"]) == 2 and max(split["train_robots"]) == 10
    held = np.loadtxt(stem + "_heldout.csv", delimiter=",", ndmin=2)
    assert held[0, 0] == 0 and held[-1, 0] == record["timesteps"] and len(held) >= 5
    final = record["final_heldout"]
    assert final["held_out_family_robot_success"] == pytest.approx(held[-1, 3], abs=1e-4)
    assert final["train_family_robot_success"] == pytest.approx(held[-1, 2], abs=1e-4)
    assert record["robot_steps_per_s"] > 0 and "--out-dir" in record["command"]
    assert Path(stem + "_curve.png").read_bytes()[:4] == b"\x89PNG"


def test_numpy_actor_matches_sb3_predict() -> None:
    import torch

    torch.set_num_threads(1)
    from stable_baselines3 import PPO

    model = PPO.load(DEFAULT_CHECKPOINT.with_suffix(".zip"), device="cpu")
    actor, features, _ = load_actor(DEFAULT_CHECKPOINT)
    x = np.random.default_rng(0).uniform(-1, 1, (64, features.dim)).astype(np.float32)
    expected, _ = model.predict(x, deterministic=True)
    np.testing.assert_allclose(np.clip(actor(x), -1, 1), expected, atol=1e-5)
    zip_actor, zip_features, _ = load_actor(DEFAULT_CHECKPOINT.with_suffix(".zip"), trusted=True)
    assert zip_features == features
    np.testing.assert_allclose(zip_actor(x), actor(x), atol=1e-6)


def test_acting_imports_neither_torch_nor_sb3() -> None:
    code = (
        "import sys, zonoenv\n"
        "import controllers.baselines as b\n"
        "assert 'torch' not in sys.modules\n"
        "env = zonoenv.parallel_env('crossing')\n"
        "obs, infos = env.reset(seed=0)\n"
        "p = b.PPOPolicy(); p.reset(env, 0)\n"
        "p.act(obs, infos)\n"
        "env = zonoenv.parallel_env('doorways:n_robots=4,seed=3')  # a held-out family\n"
        "obs, infos = env.reset(seed=0); p.reset(env, 0)\n"
        "while env.agents:\n"
        "    obs, _, _, _, infos = env.step(p.act(obs, infos))\n"
        "assert 'torch' not in sys.modules and 'stable_baselines3' not in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT, timeout=60)


def test_features_ignore_the_absolute_pose_and_are_scaled() -> None:
    f = ObservationFeatures(k_neighbors=2, n_lidar=4, lidar_range=3.0)
    obs = np.zeros((2, f.obs_dim), dtype=np.float32)
    obs[:, 3:5] = [3.0, 4.0]  # goal 5 m ahead-left
    obs[:, 5:9] = [0.3, -0.4, np.pi / 2, 1.0]  # one neighbour
    obs[:, 13:] = [3.0, 1.5, 0.0, 3.0]
    obs[1, :3] = [7.0, -2.0, 1.0]  # another position and heading: same features
    x = f(obs)
    assert x.shape == (2, f.dim) == (2, 3 + 5 * 2 + 4)
    np.testing.assert_array_equal(x[0], x[1])
    np.testing.assert_allclose(x[0, :3], [0.6, 0.8, 1.0])
    np.testing.assert_allclose(x[0, 3:8], [0.2, -0.4 / 1.5, 0.0, 1.0, 1.0], atol=1e-7)
    assert not x[0, 8:13].any()  # an empty neighbour slot
    np.testing.assert_allclose(x[0, 13:], [1.0, 0.5, 0.0, 1.0])
    assert f.space.contains(x[0])
    with pytest.raises(ValueError, match="shape"):
        f(np.zeros((1, 5)))


def test_to_box_clips_then_maps_affinely() -> None:
    low, high = np.array([0.0, -1.5]), np.array([1.0, 1.5])
    u = to_box([[-1.0, -1.0], [1.0, 1.0], [0.0, 0.0], [5.0, -9.0]], low, high)
    np.testing.assert_allclose(u, [[0.0, -1.5], [1.0, 1.5], [0.5, 0.0], [1.0, -1.5]])


def test_env_with_another_observation_layout_is_refused() -> None:
    policy = PPOPolicy()
    with pytest.raises(ValueError, match="n_lidar"):
        policy.reset(zonoenv.parallel_env("crossing", n_lidar=8))


def test_bad_checkpoints_raise(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        PPOPolicy(tmp_path / "missing.npz")
    junk = tmp_path / "junk.npz"
    np.savez(junk, x=np.zeros(3))
    with pytest.raises(ValueError, match="not a zonoenv PPO checkpoint"):
        PPOPolicy(junk)
    lone_zip = tmp_path / "model.zip"
    lone_zip.write_bytes(DEFAULT_CHECKPOINT.with_suffix(".zip").read_bytes())
    with pytest.raises(ValueError, match="trusted=True"):  # a pickle: never without consent
        PPOPolicy(lone_zip)
