"""The "Training your own policy" examples run end to end with a tiny budget.

``COMMANDS`` are the README's commands (between ``<!-- train-commands -->``
markers; a test checks they agree), each run as a subprocess in a fresh folder.
The SB3 one runs by default; SuperSuit, TorchRL and RLlib (which starts a Ray
instance) are ``slow`` (the SuperSuit wrapper has fast tests of its own).
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
PY = ".venv/bin/python"  # as a user runs them after the README's Quick start (its .venv)
COMMANDS = [
    f"{PY} examples/train_sb3.py --scenario crossing --steps 200 --out sb3_ppo",
    f"{PY} examples/train_supersuit.py --scenario crossing --steps 200 --out supersuit_ppo",
    f"{PY} examples/train_torchrl.py --scenario crossing --steps 200 --out torchrl_ppo",
    f"{PY} examples/train_rllib.py --scenario crossing --steps 200 --out rllib_ppo",
]


def _run(command: str, cwd: Path, timeout: float = 240) -> str:
    argv = shlex.split(command)
    assert argv[0] == PY  # run here with this interpreter
    argv = [sys.executable, str(ROOT / argv[1]), *argv[2:]]
    env = {
        **os.environ,
        "PYTHONPATH": str(ROOT),
        "ZONOENV_PROGRESS": "0",
        "SDL_VIDEODRIVER": "dummy",
        "MPLBACKEND": "Agg",
    }
    proc = subprocess.run(
        argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False
    )
    assert proc.returncode == 0, f"{command}\n{proc.stdout}\n{proc.stderr[-3000:]}"
    return proc.stdout


def test_readme_lists_exactly_these_commands():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = re.search(r"<!-- train-commands -->(.*?)<!-- /train-commands -->", text, re.S)
    assert block, "README.md has no <!-- train-commands --> block"
    lines = [ln.strip() for ln in block.group(1).splitlines()]
    assert [ln for ln in lines if ln.startswith(PY + " ")] == COMMANDS


@pytest.mark.parametrize("script", sorted((ROOT / "examples").glob("train_*.py")))
def test_steps_means_robot_steps_in_every_training_example(script):
    text = script.read_text(encoding="utf-8")
    if "--steps" not in text:  # train_ppo.py counts --total-timesteps (SB3's robot-steps)
        assert "--total-timesteps" in text
        return
    helps = re.findall(r'"--steps",[^)]*help="([^"]+)"', text, re.S)
    assert helps == ["robot-steps of experience (env steps x robots)"], script.name


def test_sb3_example_trains_saves_and_evaluates_through_ppopolicy(tmp_path):
    from stable_baselines3 import PPO

    import zonoenv
    from controllers.baselines.ppo import PPOPolicy, to_box

    out = _run(COMMANDS[0], tmp_path)
    assert re.search(r"trained 2\d\d robot-steps on crossing", out), out
    assert re.search(r"evaluation: \d+/12 robots reached their goals, 3 episodes", out), out
    folder = tmp_path / "sb3_ppo"
    # the numpy actor acts as SB3's own deterministic predict, clipped and mapped onto U
    model = PPO.load(folder / "model.zip", device="cpu")
    policy = PPOPolicy(folder / "model.npz")
    env = zonoenv.parallel_env(scenario="crossing")
    obs, infos = env.reset(seed=5)
    policy.reset(env)
    acts = policy.act(obs, infos)
    x = policy.features(np.stack([obs[a] for a in env.agents]))
    a_sb3, _ = model.predict(x, deterministic=True)
    space = env.action_space("robot_0")
    want = to_box(np.clip(a_sb3, -1, 1), space.low, space.high)
    got = np.stack([acts[a] for a in env.agents])
    np.testing.assert_allclose(got, want, atol=1e-5)


@pytest.mark.slow
def test_supersuit_example_trains_across_episode_ends(tmp_path):
    out = _run(COMMANDS[1], tmp_path)
    m = re.search(r"trained (\d+) robot-steps on crossing through SuperSuit", out)
    assert m and int(m.group(1)) >= 200, out
    assert (tmp_path / "supersuit_ppo" / "model.zip").is_file()
    assert re.search(r"evaluation: \d+/4 robots reached their goals, 1 episode", out), out


@pytest.mark.slow
def test_torchrl_example_rolls_out_with_array_infos(tmp_path):
    import torch

    out = _run(COMMANDS[2], tmp_path)
    m = re.search(r"trained (\d+) robot-steps \((\d+) env steps x 4 robots\) on crossing", out)
    assert m and int(m.group(1)) == 4 * int(m.group(2)) == 200, out  # --steps: robot-steps
    state = torch.load(tmp_path / "torchrl_ppo" / "actor.pt", weights_only=True)
    assert state and all(torch.isfinite(v).all() for v in state.values())


@pytest.mark.slow
def test_rllib_example_trains_and_checkpoints(tmp_path):
    out = _run(COMMANDS[3], tmp_path, timeout=400)
    m = re.search(r"trained (\d+) robot-steps \((\d+) env steps x 4 robots\) on crossing", out)
    assert m and int(m.group(1)) == 4 * int(m.group(2)) >= 200, out  # --steps: robot-steps
    assert any((tmp_path / "rllib_ppo" / "checkpoint").iterdir())
