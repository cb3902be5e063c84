"""Train stable-baselines3 PPO through SuperSuit's vector envs (the standard PettingZoo route).

SuperSuit's usual chain ``black_death_v3`` -> ``pettingzoo_env_to_vec_env_v1``
-> ``concat_vec_envs_v1`` crashes on zonoenv with SuperSuit 3.11 (its
black-death wrapper steps an env with no live agents); ``zonoenv.wrappers
.black_death`` replaces its first link and ``zonoenv.wrappers.sb3_vec_env``
builds the whole chain. Every robot is one slot of the vector (one network
shared by all robots, raw observations, actions in ``[-1, 1]^2`` mapped onto
each robot's input box). Writes ``OUT/model.zip``, prints the mean return of
the robot episodes that ended during training, then evaluates the model through
``PPOPolicy("OUT/model.zip", trusted=True)`` (which maps actions the same way).

    python examples/train_supersuit.py --scenario crossing --steps 100000 --out ss_ppo
    python examples/train_supersuit.py --steps 200 --out /tmp/ss_smoke      # a smoke run

Needs: pip install 'zonoenv[supersuit]' (tests/test_extras.py checks that it is enough).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="crossing", help="a zonoenv scenario spec")
    p.add_argument("--copies", type=int, default=2, help="copies of the env in the vector")
    p.add_argument(
        "--steps", type=int, default=100_000, help="robot-steps of experience (env steps x robots)"
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-cycles", type=int, default=300, help="steps before truncation")
    p.add_argument("--episodes", type=int, default=1, help="evaluation episodes")
    p.add_argument("--out", default="supersuit_ppo", help="folder for model.zip")
    args = p.parse_args(argv)
    for name in ("copies", "steps", "max_cycles"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    if args.episodes < 0:
        p.error(f"--episodes must be >= 0, got {args.episodes}")
    return args


def main(argv: list[str] | None = None) -> int:
    """Train and save; returns the exit status."""
    args = parse_args(argv)
    import numpy as np
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    import zonoenv
    from controllers import run_episode
    from controllers.baselines import PPOPolicy
    from controllers.progress import Progress
    from zonoenv.wrappers import sb3_vec_env

    torch.set_num_threads(1)
    env = zonoenv.parallel_env(scenario=args.scenario, max_cycles=args.max_cycles)
    venv = sb3_vec_env(env, num_vec_envs=args.copies)  # black_death -> SuperSuit -> SB3
    n_steps = int(np.clip(args.steps // venv.num_envs, 8, 512))
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=n_steps,
        batch_size=min(256, n_steps * venv.num_envs),
        seed=args.seed,
        device="cpu",
    )

    class Returns(BaseCallback):
        """Sums each slot's rewards; keeps the return of every robot episode that ends."""

        def _on_training_start(self) -> None:
            self.bar = Progress(args.steps, "train_supersuit", "steps")
            self.ret = np.zeros(venv.num_envs)
            self.done: list[float] = []

        def _on_step(self) -> bool:
            self.ret += self.locals["rewards"]
            for i, (d, info) in enumerate(
                zip(self.locals["dones"], self.locals["infos"], strict=True)
            ):
                if d and "terminal_observation" in info and info.get("pose") is not None:
                    self.done.append(float(self.ret[i]))  # a real robot's episode, not padding
                if d:
                    self.ret[i] = 0.0
            self.bar.set(min(self.num_timesteps, args.steps))
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    cb = Returns()
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.steps, callback=cb)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    model.save(out / "model.zip")
    venv.close()
    mean = f"{np.mean(cb.done):.2f}" if cb.done else "n/a"
    print(
        f"trained {model.num_timesteps} robot-steps on {args.scenario} through SuperSuit in "
        f"{time.perf_counter() - t0:.1f} s; {len(cb.done)} robot episodes ended, mean return "
        f"{mean}; wrote {out / 'model.zip'}"
    )
    # raw observations in, [-1, 1]^2 out, mapped onto U: what PPOPolicy does with a zip
    # that has no features file (trusted=True: SB3 unpickles it, our own file)
    policy = PPOPolicy(out / "model.zip", trusted=True)
    reached = robots = 0
    for episode in range(args.episodes):
        record = run_episode(env, policy, seed=args.seed + 1000 + episode)
        reached += sum(bool(info["reached"]) for info in record["final"].values())
        robots += len(record["final"])
    if args.episodes:
        print(
            f"evaluation: {reached}/{robots} robots reached their goals, {args.episodes} episode(s)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
