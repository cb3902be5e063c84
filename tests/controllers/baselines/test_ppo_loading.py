"""PPO checkpoints: no code from an untrusted file; user-trained SB3 models; the converter."""

from __future__ import annotations

import os
import pickle
import sys
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest

import zonoenv
from controllers.baselines.ppo import (
    DEFAULT_CHECKPOINT,
    ObservationFeatures,
    PPOPolicy,
    RawObservations,
    convert_checkpoint,
    load_actor,
)
from controllers.baselines.ppo_checkpoint import main as convert_main
from controllers.errors import CheckpointError, CheckpointNotFoundError, UntrustedCheckpointError
from zonoenv.errors import DependencyNotInstalled


class _Payload:
    """Unpickling this creates the marker file: what a hostile checkpoint would do."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def _evil_zip(path: Path, marker: Path) -> Path:
    """An SB3-shaped zip whose entries are pickles that run code when loaded."""
    blob = pickle.dumps(_Payload(marker))
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("data", blob)
        zf.writestr("policy.pth", blob)
        zf.writestr("_stable_baselines3_version", "2.3.0")
    return path


def _tree(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def test_zip_without_trusted_is_refused_and_runs_nothing(tmp_path):
    marker = tmp_path / "pwned"
    evil = _evil_zip(tmp_path / "x.zip", marker)
    tracemalloc.start()
    with pytest.raises(UntrustedCheckpointError, match="trusted=True") as info:
        PPOPolicy(evil)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert "unpickling" in str(info.value) and "run any code" in str(info.value)
    assert not marker.exists() and peak < 8 * 2**20
    with pytest.raises(UntrustedCheckpointError):
        load_actor(evil)
    with pytest.raises(UntrustedCheckpointError):
        convert_checkpoint(evil, tmp_path / "out.npz")
    assert _tree(tmp_path) == ["x.zip"]


def test_numpy_loader_never_unpickles(tmp_path):
    marker = tmp_path / "pwned"
    # an SB3 zip renamed .npz, and an npz whose config is a pickled object
    renamed = _evil_zip(tmp_path / "renamed.npz", marker)
    with pytest.raises(CheckpointError, match="not a zonoenv PPO checkpoint"):
        PPOPolicy(renamed)
    obj = tmp_path / "obj.npz"
    np.savez(obj, config=np.array([_Payload(marker)], dtype=object), w0=np.zeros((2, 3)))
    with pytest.raises(CheckpointError):
        PPOPolicy(obj)
    assert not marker.exists()
    with pytest.raises(CheckpointNotFoundError):
        PPOPolicy(tmp_path / "missing.npz")
    with pytest.raises(FileNotFoundError):  # still what callers caught before
        PPOPolicy(tmp_path / "missing.zip", trusted=True)


def test_numpy_checkpoint_with_a_huge_member_is_refused_before_inflating(tmp_path):
    path = tmp_path / "big.npz"
    chunk = bytes(2**20)
    with (
        zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as zf,
        zf.open("w0.npy", "w", force_zip64=True) as fh,
    ):
        for _ in range(300):  # 300 MiB of zeros, about 1 MB on disk
            fh.write(chunk)
    assert path.stat().st_size < 4 * 2**20
    tracemalloc.start()
    with pytest.raises(CheckpointError, match="declare"):
        PPOPolicy(path)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 16 * 2**20


def test_missing_sb3_names_the_rl_extra(tmp_path, monkeypatch):
    zip_path = tmp_path / "x.zip"
    zip_path.write_bytes(DEFAULT_CHECKPOINT.with_suffix(".zip").read_bytes())
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # as if not installed
    with pytest.raises(DependencyNotInstalled, match=r"pip install 'zonoenv\[rl\]'"):
        PPOPolicy(zip_path, trusted=True)


# -- user-trained models --------------------------------------------------------------------


@pytest.fixture(scope="module")
def sb3_models(tmp_path_factory):
    """Two untrained SB3 PPO models saved as users would: on features and on raw observations.

    No training is needed to test loading: the weights are whatever PPO initialised.
    """
    import torch

    torch.set_num_threads(1)
    from stable_baselines3 import PPO

    from controllers.baselines.vec_env import ParallelVecEnv

    root = tmp_path_factory.mktemp("models")
    probe = zonoenv.parallel_env("crossing")
    features = ObservationFeatures.for_env(probe)
    out = {}
    for name, feats in (("features", features), ("raw", None)):
        venv = ParallelVecEnv([lambda: zonoenv.parallel_env("crossing")], features=feats, seed=0)
        model = PPO("MlpPolicy", venv, n_steps=8, batch_size=8, seed=0, device="cpu")
        path = root / f"my_{name}.zip"
        model.save(path)
        out[name] = (path, model)
    return out


def _acts(policy, env, seed=0, steps=5):
    obs, infos = env.reset(seed=seed)
    policy.reset(env, seed)
    out = []
    for _ in range(steps):
        act = policy.act(obs, infos)
        out.append(act)
        obs, _, _, _, infos = env.step(act)
        if not env.agents:
            break
    return out


@pytest.mark.parametrize("kind", ["features", "raw"])
def test_user_trained_zip_loads_without_a_json(sb3_models, kind, tmp_path):
    path, model = sb3_models[kind]
    assert not path.with_suffix(".json").exists()
    policy = PPOPolicy(path, trusted=True)
    assert policy.features is None  # derived from the env at reset
    env = zonoenv.parallel_env("crossing")
    obs, infos = env.reset(seed=3)
    policy.reset(env, 3)
    want = ObservationFeatures if kind == "features" else RawObservations
    assert type(policy.features) is want
    # the numpy actor acts as SB3's own deterministic predict does
    agents = [a for a in env.agents if infos[a]["active"]]
    x = policy.features(np.stack([obs[a] for a in agents]))
    expected, _ = model.predict(x, deterministic=True)
    np.testing.assert_allclose(np.clip(policy.actor(x), -1, 1), expected, atol=1e-5)
    for act in _acts(policy, env):
        for agent, u in act.items():
            assert env.action_space(agent).contains(u.astype(np.float32))


def test_zip_on_another_observation_layout_is_refused_at_reset(sb3_models):
    path, _ = sb3_models["features"]
    policy = PPOPolicy(path, trusted=True)
    with pytest.raises(CheckpointError, match="n_lidar=8"):
        policy.reset(zonoenv.parallel_env("crossing", n_lidar=8))


@pytest.mark.parametrize("kind", ["features", "raw"])
def test_converter_makes_a_numpy_checkpoint_that_acts_the_same(sb3_models, kind, tmp_path):
    path, _ = sb3_models[kind]
    env = zonoenv.parallel_env("crossing")
    out = convert_checkpoint(path, tmp_path / "my.npz", trusted=True, env=env)
    assert _tree(tmp_path) == ["my.npz"]
    trusted = _acts(PPOPolicy(path, trusted=True), env)
    converted = _acts(PPOPolicy(out), env)  # no trusted needed: plain arrays
    assert len(trusted) == len(converted) > 0
    for a, b in zip(trusted, converted, strict=True):
        assert a.keys() == b.keys()
        for k in a:
            np.testing.assert_allclose(a[k], b[k], atol=1e-6)
    _, features, meta = load_actor(out)
    assert meta["converted_from"] == str(path)
    assert type(features) is (ObservationFeatures if kind == "features" else RawObservations)


def test_converter_command(sb3_models, tmp_path, capsys):
    path, _ = sb3_models["features"]
    out = tmp_path / "cli.npz"
    assert convert_main([str(path), str(out)]) == 2  # without --trusted
    assert "trusted" in capsys.readouterr().err and not out.exists()
    assert convert_main([str(path), str(out), "--trusted"]) == 0
    PPOPolicy(out)
    assert os.listdir(tmp_path) == ["cli.npz"]


def test_bad_sidecar_json_is_a_typed_error(tmp_path):
    zip_path = tmp_path / "m.zip"
    zip_path.write_bytes(DEFAULT_CHECKPOINT.with_suffix(".zip").read_bytes())
    zip_path.with_suffix(".json").write_text('{"features": {"k_neighbors": "four"}}')
    with pytest.raises(CheckpointError, match=r"m\.json"):
        PPOPolicy(zip_path, trusted=True)


def test_shipped_zip_with_its_json_matches_the_npz():
    zip_policy = PPOPolicy(DEFAULT_CHECKPOINT.with_suffix(".zip"), trusted=True)
    npz_policy = PPOPolicy()
    assert zip_policy.features == npz_policy.features
    x = np.random.default_rng(1).uniform(-1, 1, (8, npz_policy.features.dim)).astype(np.float32)
    np.testing.assert_allclose(zip_policy.actor(x), npz_policy.actor(x), atol=1e-6)
