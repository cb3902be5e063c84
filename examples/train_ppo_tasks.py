"""Train the shared-parameter PPO baseline on LTLf tasks, scored on held-out layouts.

One network drives every robot (one SB3 slot per robot, through
``controllers.baselines.vec_env.ParallelVecEnv``: the vector env does not follow tasks
yet). Each training copy takes a layout of a pool every episode (``--train-layouts``
``tasks`` layouts per copy, drawn once: a family's map, a waypoint region per robot, a
formula "waypoint then goal"; :mod:`zonoenv.scenarios.tasks`) with layout seeds in the
training range of ``controllers/baselines/ppo_split.py``; the
rewards are the env's task rewards (progress to the next target, automaton stages, task
success and failure) and the observation ends with the one-hot automaton state, which the
features pass through. At the end the actor (numpy, as ``PPOPolicy`` acts) runs one episode
on each of ``--eval-layouts`` held-out layouts (seeds in the evaluation range) of every
family and reports the task success. Writes ``<out>/ppo_tasks.npz`` (the actor) and
``<out>/ppo_tasks.json`` (command, date, steps, wall time, held-out results).

Needs: pip install 'zonoenv[rl]' (tests/test_extras.py checks that it is enough for the
imports) and 'zonoenv[tasks]' with MONA (apt-get install mona) for the task automata.

    nice -n 10 python examples/train_ppo_tasks.py --total-timesteps 200000 --out-dir ppo_tasks
    python examples/train_ppo_tasks.py --total-timesteps 2000 --eval-layouts 1 --out-dir /tmp/p
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import sys
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from anywhere
    sys.path.insert(0, str(ROOT))

import zonoenv  # noqa: E402
from controllers import run_episode  # noqa: E402
from controllers.baselines.ppo import PPOPolicy  # noqa: E402
from controllers.baselines.ppo_actor import ObservationFeatures  # noqa: E402
from controllers.baselines.ppo_checkpoint import export_actor  # noqa: E402
from controllers.baselines.ppo_split import EVAL_SEEDS, TRAIN_SEEDS  # noqa: E402
from controllers.baselines.vec_env import ParallelVecEnv  # noqa: E402
from zonoenv.fileio import atomic_write  # noqa: E402


@dataclass
class Args:
    families: tuple[str, ...] = ("doorways", "maze")
    """families whose maps the tasks are drawn on (training and held-out layouts)"""
    robots: int = 2
    """robots per layout"""
    size: float = 8.0
    """[m] side of the maps"""
    copies: int = 4
    """training envs (each a new layout of the pool per episode)"""
    train_layouts: int = 8
    """training layouts per copy, drawn once (seeds in the training range)"""
    total_timesteps: int = 200_000
    """robot-steps of training"""
    max_cycles: int = 300
    """steps per training episode"""
    seed: int = 0
    """PPO and layout-draw seed"""
    eval_layouts: int = 5
    """held-out layouts per family"""
    out_dir: Path = Path("ppo_tasks")
    """output folder"""


def parse(argv: list[str] | None) -> Args:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for f in dataclasses.fields(Args):
        default = f.default
        kind = type(default)
        if isinstance(default, tuple):
            p.add_argument(f"--{f.name.replace('_', '-')}", nargs="+", default=list(default))
        else:
            p.add_argument(f"--{f.name.replace('_', '-')}", type=kind, default=default)
    ns = vars(p.parse_args(argv))
    ns["families"] = tuple(ns["families"])
    return Args(**ns)


def spec(a: Args, family: str, seed: int) -> str:
    return f"tasks:family={family},n_robots={a.robots},size={a.size:g},seed={seed}"


def main(argv: list[str] | None = None) -> int:
    from stable_baselines3 import PPO

    a = parse(argv)
    rng = np.random.default_rng(a.seed)

    families = [a.families[k % len(a.families)] for k in range(a.copies)]
    pools = [
        [
            zonoenv.parallel_env(
                spec(a, f, int(rng.integers(*TRAIN_SEEDS))), max_cycles=a.max_cycles
            )
            for _ in range(a.train_layouts)
        ]
        for f in families
    ]  # each env made once (a map and its faces cost more than an episode), one pool a copy

    def factory(k: int):
        def make():
            return pools[k][int(rng.integers(len(pools[k])))]

        return make

    probe = zonoenv.parallel_env(spec(a, families[0], TRAIN_SEEDS[0]))
    features = ObservationFeatures.for_env(probe)
    venv = ParallelVecEnv([factory(k) for k in range(a.copies)], features=features, seed=a.seed)
    model = PPO("MlpPolicy", venv, seed=a.seed, n_steps=256, batch_size=256, verbose=0)
    t0 = time.perf_counter()
    model.learn(a.total_timesteps)
    wall = time.perf_counter() - t0
    a.out_dir.mkdir(parents=True, exist_ok=True)
    path = export_actor(model, a.out_dir / "ppo_tasks.npz", features, {"args": str(a)})
    results = []
    policy = PPOPolicy(path)
    for family in a.families:
        for k in range(a.eval_layouts):
            s = spec(a, family, EVAL_SEEDS[0] + k)
            env = zonoenv.parallel_env(s)
            rec = run_episode(env, policy, seed=k)
            done = [bool(info.get("reached")) for info in rec["final"].values()]
            failed = [bool(info.get("task_failed")) for info in rec["final"].values()]
            results.append(
                {"scenario": s, "task_success": float(np.mean(done)), "violations": sum(failed),
                 "contacts": len(rec["collisions"])}
            )  # fmt: skip
    success = float(np.mean([r["task_success"] for r in results]))
    summary = {
        "command": " ".join(sys.argv),
        "date_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": platform.node(),
        "robot_steps": int(model.num_timesteps),
        "wall_s": round(wall, 1),
        "held_out_task_success": success,
        "held_out": results,
    }
    atomic_write(a.out_dir / "ppo_tasks.json", json.dumps(summary, indent=2) + "\n")
    print(f"trained {model.num_timesteps} robot-steps in {wall:.0f} s; held-out task success "
          f"{success:.2f} over {len(results)} layouts; actor {path}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
