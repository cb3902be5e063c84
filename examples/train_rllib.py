"""Train PPO with RLlib through its ``ParallelPettingZooEnv`` (one policy shared by all robots).

RLlib's ``ray.rllib.env.wrappers.pettingzoo_env.ParallelPettingZooEnv`` turns
the zonoenv ParallelEnv into an RLlib ``MultiAgentEnv``; every robot maps to
one module ``"shared"`` (parameter sharing). Runs on the local machine
(``ray.init`` with ``--cpus`` CPUs, no dashboard) with ``--runners`` env
runners (0: sampling in the driver). Writes an RLlib checkpoint to
``OUT/checkpoint`` and prints each iteration's mean episode return.

``--steps`` and ``--batch`` count robot-steps, as in every ``examples/train_*.py``: one env
step of a fleet of n robots is n robot-steps (RLlib's train batch counts env steps, so it
gets ``ceil(batch / n)`` of them).

    python examples/train_rllib.py --scenario crossing --steps 100000 --out rllib_ppo
    python examples/train_rllib.py --steps 200 --out /tmp/rllib_smoke      # a smoke run

Needs: pip install 'zonoenv[rllib]' (tests/test_extras.py checks that it is enough).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="crossing", help="a zonoenv scenario spec")
    p.add_argument(
        "--steps", type=int, default=100_000, help="robot-steps of experience (env steps x robots)"
    )
    p.add_argument("--batch", type=int, default=8000, help="robot-steps per training iteration")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-cycles", type=int, default=300, help="steps before truncation")
    p.add_argument("--cpus", type=int, default=1, help="CPUs for ray.init")
    p.add_argument("--runners", type=int, default=0, help="RLlib env runners (0: in the driver)")
    p.add_argument("--out", default="rllib_ppo", help="folder for the RLlib checkpoint")
    args = p.parse_args(argv)
    for name in ("steps", "batch", "max_cycles", "cpus"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    if args.runners < 0:
        p.error(f"--runners must be >= 0, got {args.runners}")
    args.batch = min(args.batch, args.steps)
    return args


def main(argv: list[str] | None = None) -> int:
    """Train and save a checkpoint; returns the exit status."""
    args = parse_args(argv)
    import ray
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
    from ray.tune.registry import register_env

    import zonoenv
    from controllers.progress import Progress
    from zonoenv.scenario import load as load_scenario

    def make_env(config: dict) -> ParallelPettingZooEnv:
        return ParallelPettingZooEnv(
            zonoenv.parallel_env(scenario=config["scenario"], max_cycles=config["max_cycles"])
        )

    env_config = {"scenario": args.scenario, "max_cycles": args.max_cycles}
    # robot-steps -> RLlib's env steps (its train batch counts env steps of the whole fleet)
    n_robots = load_scenario(args.scenario).n_robots
    batch = -(-args.batch // n_robots)
    ray.init(num_cpus=args.cpus, include_dashboard=False, log_to_driver=False)
    register_env("zonoenv", make_env)
    config = (
        PPOConfig()
        .environment("zonoenv", env_config=env_config)
        .env_runners(num_env_runners=args.runners, num_cpus_per_env_runner=1)
        .multi_agent(policies={"shared"}, policy_mapping_fn=lambda agent_id, *a, **k: "shared")
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={"shared": RLModuleSpec()}))
        .training(
            train_batch_size_per_learner=batch,
            minibatch_size=min(128, batch),
            num_epochs=2,
            lr=3e-4,
        )
        .debugging(seed=args.seed)
    )
    algo = config.build_algo()
    iterations = math.ceil(args.steps / (batch * n_robots))
    bar = Progress(iterations, "train_rllib", "iterations")
    t0 = time.perf_counter()
    steps = 0
    for _ in range(iterations):
        result = algo.train()
        runners = result.get("env_runners", {})
        steps = int(runners.get("num_env_steps_sampled_lifetime", steps + batch))
        ret = runners.get("episode_return_mean", float("nan"))
        bar.update(1, postfix=f"{steps * n_robots} robot-steps, episode return {ret:.2f}")
    bar.close()
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    algo.save_to_path(str(out / "checkpoint"))
    algo.stop()
    ray.shutdown()
    print(
        f"trained {steps * n_robots} robot-steps ({steps} env steps x {n_robots} robots) on "
        f"{args.scenario} with RLlib in "
        f"{time.perf_counter() - t0:.1f} s; wrote {out / 'checkpoint'}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
