"""Train the shared-parameter PPO baseline on a mix of zonoenv scenarios (CleanRL's shape).

One network drives every robot (one vector slot per robot, see
``controllers/baselines/sb3_vector.py``: every scenario copy is stepped by one
batched :func:`zonoenv.vector_env`); stable-baselines3 PPO trains it on the
scenarios in ``--scenarios`` at once, ``random:...`` entries drawing a new
layout every episode. Writes to ``--out-dir``: ``<exp-name>.zip`` (the SB3
model), ``<exp-name>.npz`` (the actor that ``PPOPolicy`` loads),
``<exp-name>.json`` (the exact command, seed, steps, wall time, final mean
return, versions), ``<exp-name>_curve.png`` and ``<exp-name>_curve.csv`` (the
plotted curve: timestep, moving-average return and success over robot
episodes, at most 500 rows).

    python examples/train_ppo.py                                  # the shipped checkpoint
    python examples/train_ppo.py --total-timesteps 3000 --out-dir /tmp/ppo   # a smoke run

``python examples/train_ppo.py --help`` lists every option.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import gc
import itertools
import json
import platform
import shlex
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np


@dataclass
class Args:
    exp_name: str = "ppo_zonoenv"
    """name of the run: the stem of every file written"""
    seed: int = 1
    """seed of python, numpy, torch, the episode seeds and the random layouts"""
    total_timesteps: int = 2_000_000
    """robot-steps of experience (one per robot slot per env step)"""
    scenarios: tuple[str, ...] = (
        "paper",
        "crossing",
        "corridor_swap",
        "circle_swap:n=4",
        "circle_swap",
        "random:n_robots=4",
        "random:n_robots=10",
    )
    """the training mix, one parallel env per entry; a `random:...` entry gets a new layout
    every episode, its generator seed drawn from [1e6, 2e6) by a generator seeded with --seed"""
    copies: int = 1
    """copies of every scenario in the batch (1: one per entry, the shipped recipe's slots)"""
    max_cycles: int = 300
    """truncate an episode after this many steps (90 s at tau = 0.3 s)"""
    start_noise: float = 0.1
    """[m] std of the start-position noise (and [rad] of the heading noise, times 3)"""
    start_time_jitter: float = 1.0
    """[s] start times move by a uniform draw in [-J, J]"""
    progress_reward: float = 1.0
    """env reward per metre of progress to the goal"""
    goal_reward: float = 10.0
    """env reward for reaching the goal"""
    collision_penalty: float = 10.0
    """env penalty for a contact (which also ends the robot's episode)"""
    time_penalty: float = 0.01
    """env penalty per step"""
    learning_rate: float = 3e-4
    """Adam step size"""
    n_steps: int = 256
    """rollout length per slot between updates"""
    batch_size: int = 1024
    """minibatch size of the PPO update"""
    n_epochs: int = 5
    """passes over each rollout"""
    gamma: float = 0.99
    """discount factor"""
    gae_lambda: float = 0.95
    """GAE lambda"""
    clip_range: float = 0.2
    """PPO clipping range"""
    ent_coef: float = 0.0
    """entropy bonus coefficient"""
    net_arch: tuple[int, ...] = (64, 64)
    """hidden layer sizes of the actor and of the critic (separate networks)"""
    threads: int = 1
    """torch threads (one is fastest for a network this small; two measured 10x slower)"""
    out_dir: str = "runs/ppo"
    """where the files go"""
    curve_window: int = 200
    """episodes in the moving average of the learning curve"""
    progress: bool = True
    """show a progress bar"""


# SB3's default Adam for PPO (eps 1e-5), with the update done in one call for all
# tensors ("foreach"): the same numbers, fewer small-tensor calls per minibatch.
OPTIMIZER_KWARGS: dict[str, Any] = {"eps": 1e-5, "foreach": True}


def fast_torch() -> None:
    """Turn off torch.distributions' argument checks (on by default in every process).

    SB3 builds a ``Normal`` per forward pass and checks its arguments and samples each
    time: about 5 % of training, and no number changes (tests/controllers/baselines/
    test_train_script.py trains with and without these settings and compares weights).
    """
    import torch

    torch.distributions.Distribution.set_default_validate_args(False)


# ---------------------------------------------------------------------- command line


def _field_docs(cls: type) -> dict[str, str]:
    """The docstring under each field of a dataclass, read from this file's source."""
    tree = ast.parse(Path(__file__).read_text(encoding="utf-8"))
    docs: dict[str, str] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef) and node.name == cls.__name__:
            body = node.body
            for a, b in itertools.pairwise(body):
                if (
                    isinstance(a, ast.AnnAssign)
                    and isinstance(a.target, ast.Name)
                    and isinstance(b, ast.Expr)
                    and isinstance(b.value, ast.Constant)
                ):
                    docs[a.target.id] = " ".join(str(b.value.value).split())
    return docs


def parse_args(argv: list[str] | None = None) -> Args:
    """``Args`` from the command line (``--total-timesteps 3000``, ``--no-progress``, ...)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    docs = _field_docs(Args)
    for f in dataclasses.fields(Args):
        flag = "--" + f.name.replace("_", "-")
        default = f.default
        helptext = f"{docs.get(f.name, '')} (default: {default})"
        if isinstance(default, bool):
            parser.add_argument(
                flag, action=argparse.BooleanOptionalAction, default=default, help=helptext
            )
        elif isinstance(default, tuple):
            kind = type(default[0]) if default else str
            parser.add_argument(flag, nargs="+", type=kind, default=default, help=helptext)
        else:
            parser.add_argument(flag, type=type(default), default=default, help=helptext)
    ns = parser.parse_args(argv)
    values = {f.name: getattr(ns, f.name) for f in dataclasses.fields(Args)}
    values["scenarios"] = tuple(values["scenarios"])
    values["net_arch"] = tuple(values["net_arch"])
    args = Args(**values)
    if args.total_timesteps < 1 or args.n_steps < 1 or args.batch_size < 1:
        parser.error("total-timesteps, n-steps and batch-size must be positive")
    return args


# ---------------------------------------------------------------------- environments


def env_options(args: Args) -> dict[str, Any]:
    """The zonoenv options of every training env."""
    return {
        "max_cycles": args.max_cycles,
        "start_noise": [args.start_noise, args.start_noise, 3.0 * args.start_noise],
        "start_time_jitter": args.start_time_jitter,
        "progress_reward": args.progress_reward,
        "goal_reward": args.goal_reward,
        "collision_penalty": args.collision_penalty,
        "time_penalty": args.time_penalty,
    }


def make_vec_env(args: Args) -> Any:
    """The training batch: ``args.copies`` copies of every entry of ``args.scenarios``.

    One :func:`zonoenv.vector_env` steps every copy in one compiled call per
    phase; :class:`~controllers.baselines.sb3_vector.VectorVecEnv` gives each
    robot a slot. A ``random:...`` entry (no ``seed``) draws a new layout every
    episode; copy ``c``'s layouts come from its own seed, ``args.seed + c``.
    """
    import zonoenv
    from controllers.baselines.ppo import ObservationFeatures
    from controllers.baselines.sb3_vector import VectorVecEnv

    specs = [name for name in args.scenarios for _ in range(args.copies)]
    batch = zonoenv.vector_env(specs, len(specs), autoreset_mode="disabled", **env_options(args))
    features = ObservationFeatures.for_env(batch)
    return VectorVecEnv(batch, features=features, seed=args.seed)


# ---------------------------------------------------------------------- curve and record


def learning_curve(rows: np.ndarray, window: int, points: int = 500) -> np.ndarray:
    """Moving averages over robot episodes, at most ``points`` rows.

    Args:
        rows: ``(E, 3)`` per finished robot episode: timestep, return, success.
        window: episodes per average.
        points: most rows kept (evenly spaced).

    Returns:
        ``(k, 3)``: timestep, mean return, success rate of the ``window`` episodes
        ending there.
    """
    if not len(rows):
        return np.zeros((0, 3))
    w = max(1, min(window, len(rows)))
    kernel = np.ones(w) / w
    curve = np.stack(
        [
            rows[w - 1 :, 0],
            np.convolve(rows[:, 1], kernel, mode="valid"),
            np.convolve(rows[:, 2], kernel, mode="valid"),
        ],
        axis=1,
    )
    keep = np.unique(np.linspace(0, len(curve) - 1, min(points, len(curve))).round().astype(int))
    return curve[keep]


def plot_curve(curve: np.ndarray, path: Path, window: int, title: str) -> None:
    """The learning curve (return and success rate over timesteps) as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(curve[:, 0], curve[:, 1], color="C0")
    ax2 = ax.twinx()
    ax2.plot(curve[:, 0], curve[:, 2], color="C1")
    ax2.set_ylabel("success rate", color="C1")
    ax2.set_ylim(0, 1)
    ax.set_xlabel("timesteps (robot-steps)")
    ax.set_ylabel(f"episode return (mean of {window} robot episodes)", color="C0")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Train, save the checkpoint, the curve and the run record; return the record."""
    args = parse_args(argv)
    import torch

    torch.set_num_threads(args.threads)
    fast_torch()
    import stable_baselines3
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    from controllers.baselines.ppo import export_actor
    from zonoenv.progress import Progress

    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)

    venv = make_vec_env(args)
    features = venv.features
    episodes: list[tuple[int, float, float]] = []

    class Record(BaseCallback):
        """Collects per-robot episodes and drives the progress bar."""

        def __init__(self) -> None:
            super().__init__()
            self.bar = Progress(args.total_timesteps, "train_ppo", "steps", enabled=args.progress)

        def _on_step(self) -> bool:
            for info in self.locals["infos"]:
                if info:  # most slots' infos are empty dicts
                    ep = info.get("episode")
                    if ep is not None:
                        episodes.append((self.num_timesteps, ep["r"], float(info["is_success"])))
            post = ""
            if args.progress and episodes:  # the bar's text, only when it is shown
                recent = episodes[-args.curve_window :]
                r = np.mean([e[1] for e in recent])
                s = np.mean([e[2] for e in recent])
                post = f"ep_return={r:.2f} success={s:.2f} episodes={len(episodes)}"
            self.bar.update(venv.num_envs, post)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    model = PPO(
        "MlpPolicy",
        venv,
        learning_rate=args.learning_rate,
        n_steps=args.n_steps,
        batch_size=args.batch_size,
        n_epochs=args.n_epochs,
        gamma=args.gamma,
        gae_lambda=args.gae_lambda,
        clip_range=args.clip_range,
        ent_coef=args.ent_coef,
        policy_kwargs={
            "net_arch": list(args.net_arch),
            "optimizer_kwargs": dict(OPTIMIZER_KWARGS),
        },
        seed=args.seed,  # seeds python's random, numpy and torch, and venv.seed()
        device="cpu",
        verbose=0,
    )
    # Everything built so far (torch, SB3, the envs) lives for the whole run: keep it out
    # of the cyclic collector's scans, which otherwise took ~8 % of training.
    gc.collect()
    gc.freeze()
    t0, cpu0 = time.perf_counter(), time.process_time()
    model.learn(total_timesteps=args.total_timesteps, callback=Record())
    wall = time.perf_counter() - t0
    cpu = time.process_time() - cpu0  # robust to other processes taking the cores
    venv.close()

    rows = np.array(episodes, dtype=np.float64).reshape(-1, 3)
    tail = rows[-args.curve_window :]
    final_return = float(tail[:, 1].mean()) if len(tail) else float("nan")
    final_success = float(tail[:, 2].mean()) if len(tail) else float("nan")
    command = "python examples/train_ppo.py " + shlex.join(sys.argv[1:] if argv is None else argv)
    record = {
        "command": command.strip(),
        "seed": args.seed,
        "args": {k: list(v) if isinstance(v, tuple) else v for k, v in vars(args).items()},
        "timesteps": int(model.num_timesteps),
        "episodes": len(rows),
        "wall_time_s": round(wall, 1),
        "cpu_time_s": round(cpu, 1),
        "final_mean_return": round(final_return, 3),
        "final_success_rate": round(final_success, 3),
        "final_window_episodes": len(tail),
        "num_slots": venv.num_envs,
        "features": dataclasses.asdict(features),
        "action_map": "mean action clipped to [-1, 1], mapped affinely onto each robot's U",
        "versions": {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "torch": torch.__version__,
            "stable_baselines3": stable_baselines3.__version__,
        },
        "machine": f"{platform.machine()}, torch threads {args.threads}",
    }
    stem = out / args.exp_name
    model.save(str(stem) + ".zip")
    export_actor(model, str(stem) + ".npz", features, meta=record)
    curve = learning_curve(rows, args.curve_window)
    np.savetxt(
        str(stem) + "_curve.csv",
        curve,
        delimiter=",",
        header="timestep,mean_return,success_rate",
        fmt=["%d", "%.4f", "%.4f"],
    )
    title = f"PPO, shared by all robots, on {len(args.scenarios)} scenarios (seed {args.seed})"
    plot_curve(curve, Path(str(stem) + "_curve.png"), args.curve_window, title)
    Path(str(stem) + ".json").write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    print(
        f"train_ppo: {record['timesteps']} steps in {wall:.0f} s (CPU {cpu:.0f} s), "
        f"final mean return {final_return:.2f}, success {final_success:.2f} "
        f"(last {len(tail)} robot episodes); "
        f"wrote {stem}.{{zip,npz,json}} and {stem}_curve.png"
    )
    return record


if __name__ == "__main__":
    main()
