"""Train your own policy with stable-baselines3 PPO through ``ParallelVecEnv``, then evaluate it.

``controllers.baselines.vec_env.ParallelVecEnv`` turns zonoenv ParallelEnvs into one
SB3 ``VecEnv`` with one slot per robot (one network shared by every robot,
per-robot episodes, robots that have not started or have finished are padding;
its module docstring compares it with SuperSuit's route, examples/train_supersuit.py).
The network
sees :class:`~controllers.baselines.ppo.ObservationFeatures` of each robot's
observation and outputs ``[-1, 1]^2``, mapped onto the robot's input box.

Writes ``OUT/model.zip`` (the SB3 model), ``OUT/model.json`` (its exact
features, which ``PPOPolicy`` reads beside a ``.zip``) and ``OUT/model.npz`` (the actor
alone: numpy-only acting, ``PPOPolicy("OUT/model.npz")``), then loads the zip
back with ``PPOPolicy("OUT/model.zip", trusted=True)`` (SB3 unpickles it, so only
for files you trust), runs ``--episodes`` episodes and prints how many robots
reached their goals.

    python examples/train_sb3.py --scenario crossing --steps 200000 --out my_ppo
    python examples/train_sb3.py --steps 200 --out /tmp/sb3_smoke      # a smoke run

Needs: pip install 'zonoenv[rl]' (tests/test_extras.py checks that it is enough).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="crossing", help="a zonoenv scenario spec")
    p.add_argument("--envs", type=int, default=1, help="parallel envs of the scenario")
    p.add_argument(
        "--steps", type=int, default=100_000, help="robot-steps of experience (env steps x robots)"
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-cycles", type=int, default=300, help="steps before truncation")
    p.add_argument("--episodes", type=int, default=3, help="evaluation episodes")
    p.add_argument("--out", default="sb3_ppo", help="folder for model.zip/.json/.npz")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    for name in ("envs", "steps", "max_cycles"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    if args.episodes < 0:
        p.error(f"--episodes must be >= 0, got {args.episodes}")
    return args


def main(argv: list[str] | None = None) -> int:
    """Train, save, reload through ``PPOPolicy`` and evaluate; returns the exit status."""
    args = parse_args(argv)
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    import zonoenv
    from controllers import run_episode
    from controllers.baselines.ppo import ObservationFeatures, PPOPolicy, export_actor
    from controllers.baselines.vec_env import ParallelVecEnv
    from controllers.progress import Progress

    torch.set_num_threads(1)

    def make_env():
        return zonoenv.parallel_env(scenario=args.scenario, max_cycles=args.max_cycles)

    probe = make_env()
    features = ObservationFeatures.for_env(probe)
    probe.close()
    venv = ParallelVecEnv([make_env] * args.envs, features=features, seed=args.seed)
    # one rollout of n_steps per slot; small budgets get short rollouts so they still learn
    n_steps = int(np.clip(args.steps // venv.num_envs, 8, 512))
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=n_steps,
        batch_size=min(256, n_steps * venv.num_envs),
        learning_rate=3e-4,
        gamma=0.99,
        seed=args.seed,
        device="cpu",
        verbose=0,
    )

    class Bar(BaseCallback):
        def _on_training_start(self) -> None:
            self.bar = Progress(args.steps, "train_sb3", "steps", enabled=not args.quiet)

        def _on_step(self) -> bool:
            self.bar.set(min(self.num_timesteps, args.steps))
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    t0 = time.perf_counter()
    model.learn(total_timesteps=args.steps, callback=Bar())
    train_s = time.perf_counter() - t0
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    model.save(out / "model.zip")
    meta = {"scenario": args.scenario, "steps": int(model.num_timesteps), "seed": args.seed}
    (out / "model.json").write_text(
        json.dumps({"features": features.__dict__, **meta}, indent=1), encoding="utf-8"
    )
    export_actor(model, out / "model.npz", features, meta=meta)
    venv.close()
    print(
        f"trained {model.num_timesteps} robot-steps on {args.scenario} in {train_s:.1f} s; "
        f"wrote {out / 'model.zip'}, {out / 'model.json'}, {out / 'model.npz'}"
    )

    # the trained model, loaded back as a policy like any other baseline; trusted=True
    # because SB3 unpickles the zip (which can run code): fine for a file we just wrote
    policy = PPOPolicy(out / "model.zip", trusted=True)
    env = make_env()
    reached = 0
    robots = 0
    for episode in range(args.episodes):
        record = run_episode(env, policy, seed=args.seed + 1000 + episode)
        reached += sum(bool(info["reached"]) for info in record["final"].values())
        robots += len(record["final"])
    if args.episodes:
        print(
            f"evaluation: {reached}/{robots} robots reached their goals, {args.episodes} episodes"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
