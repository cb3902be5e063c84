"""examples/train_ppo.py end to end, as a subprocess with a tiny budget."""

from __future__ import annotations

import importlib.util
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from torch.distributions import Distribution

import zonoenv
from controllers.baselines import PPOPolicy

ROOT = Path(__file__).resolve().parents[3]
SCRIPT = ROOT / "examples" / "train_ppo.py"


def test_tiny_training_run_writes_checkpoint_curves_split_and_record(tmp_path: Path) -> None:
    """Trains on two families and a fixed scenario, evaluates held-out layouts while training."""
    cmd = [
        sys.executable,
        str(SCRIPT),
        "--total-timesteps", "2000",
        "--n-steps", "32",
        "--batch-size", "128",
        "--seed", "7",
        "--families", "random", "packed",
        "--robots", "2", "3",
        "--held-out", "doorways",
        "--scenarios", "crossing",
        "--max-cycles", "40",
        "--eval-every", "700",
        "--eval-robots", "2",
        "--eval-layouts", "1",
        "--out-dir", str(tmp_path),
    ]  # fmt: skip
    env = {**os.environ, "ZONOENV_PROGRESS": "1"}
    done = subprocess.run(
        cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=120, check=False
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert re.search(r"train_ppo: .*\d+/2000", done.stderr)  # the progress bar (tqdm)
    stem = tmp_path / "ppo_zonoenv"
    for suffix in (".zip", ".npz", ".json", "_curve.png", "_curve.csv", "_heldout.csv"):
        assert Path(str(stem) + suffix).is_file(), suffix
    assert Path(str(stem) + "_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob(".*"))  # no temporary file left behind
    record = json.loads(Path(str(stem) + ".json").read_text())
    assert record["seed"] == 7 and record["timesteps"] >= 2000 and record["wall_time_s"] > 0
    assert record["robot_steps_per_s"] > 0 and record["train_wall_time_s"] <= record["wall_time_s"]
    assert "--total-timesteps 2000" in record["command"]
    assert record["args"]["families"] == ["random", "packed"]
    assert record["num_slots"] == 2 * (2 + 3) + 4  # one slot per robot: 4 copies + crossing
    split = record["split"]
    assert split["train_families"] == ["random", "packed"] and split["train_scenarios"] == [
        "crossing"
    ]
    assert split["held_out_families"] == ["doorways"] and split["train_seeds"][0] >= 2**31
    curve = np.loadtxt(Path(str(stem) + "_curve.csv"), delimiter=",", ndmin=2)
    assert curve.shape[1] == 3 and len(curve) >= 1
    # held-out evaluations: before training, every >= 700 robot-steps (at rollout ends), at the end
    held = np.loadtxt(Path(str(stem) + "_heldout.csv"), delimiter=",", ndmin=2)
    steps = held[:, 0]
    assert steps[0] == 0 and steps[-1] == record["timesteps"] and len(held) >= 3
    assert np.all(np.diff(steps) > 0) and np.all((held[:, 2:] >= 0) & (held[:, 2:] <= 1))
    final = record["final_heldout"]
    assert final["timestep"] == steps[-1] and final["episodes"] == 3  # 3 families x 1 x 1
    assert final["held_out_family_robot_success"] == pytest.approx(held[-1, 3], abs=1e-4)
    assert f"held-out at {int(steps[-1])} steps" in done.stderr
    policy = PPOPolicy(Path(str(stem) + ".npz"))
    env_ = zonoenv.parallel_env("doorways:n_robots=3,seed=5")
    observations, infos = env_.reset(seed=0)
    policy.reset(env_, 0)
    act = policy.act(observations, infos)
    assert set(act) == set(env_.agents)


def test_bad_split_options_are_refused() -> None:
    script = _load_script()
    with pytest.raises(SystemExit):
        script.parse_args(["--families", "maze", "--held-out", "maze"])
    with pytest.raises(SystemExit):
        script.parse_args(["--families", "paper"])  # a fixed scenario is not a family


def _load_script():
    spec = importlib.util.spec_from_file_location("train_ppo_script", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def _train(script, fast: bool) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
    """A short PPO run on the script's env, SB3's defaults or the script's fast settings.

    Returns the policy's parameters before and after learning.
    """
    from stable_baselines3 import PPO

    args = script.parse_args(
        ["--families", "random", "--robots", "3", "--scenarios", "crossing", "--seed", "3"]
    )
    venv = script.make_vec_env(args)
    saved = Distribution._validate_args
    try:
        kwargs = {"net_arch": [16, 16]}
        if fast:
            script.fast_torch()
            kwargs["optimizer_kwargs"] = dict(script.OPTIMIZER_KWARGS)
        model = PPO(
            "MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=3, seed=3,
            policy_kwargs=kwargs, device="cpu",
        )  # fmt: skip
        before = [p.detach().clone() for p in model.policy.parameters()]
        model.learn(total_timesteps=2 * 32 * venv.num_envs)
    finally:
        Distribution.set_default_validate_args(saved)
    assert Distribution._validate_args == saved
    return before, [p.detach().clone() for p in model.policy.parameters()]


def test_speed_settings_learn_exactly_what_sb3_defaults_learn() -> None:
    """The script's torch settings (no argument checks, foreach Adam) change no weight."""
    torch.set_num_threads(1)
    script = _load_script()
    start, default = _train(script, fast=False)
    _, fast = _train(script, fast=True)
    assert len(default) == len(fast)
    assert all(torch.equal(a, b) for a, b in zip(default, fast, strict=True))
    # the comparison has teeth: every weight matrix moved during those updates
    assert all(not torch.equal(a, b) for a, b in zip(start, default, strict=True) if a.ndim == 2)
