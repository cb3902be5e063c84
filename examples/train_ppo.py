"""Train the shared-parameter PPO baseline on a distribution of maps, scored on held-out ones.

One network drives every robot (one vector slot per robot, see
``controllers/baselines/sb3_vector.py``: every copy is stepped by one batched
:func:`zonoenv.vector_env`); stable-baselines3 PPO trains it, with the env's
observation (through ``ObservationFeatures``) and reward, on one copy per
training family and robot count (``--families random maze corridor packed``,
``--robots 2 4 6 8 10``), each copy drawing a new layout every episode.

The split (``controllers/baselines/ppo_split.py``): training layout seeds lie in
``[2**31, 2**32)``, the held-out evaluation's in ``[2**32, 2**32 + 2**20)``, and
``zonoenv bench``'s layout seeds (its episode seeds) in ``[0, 2**31 - 1)``: disjoint
by construction. The ``--held-out`` families (``doorways junction staggered``) are
never trained on. Before training, every ``--eval-every`` robot-steps (at the next
rollout end) and at the end, the current actor (numpy, as ``PPOPolicy`` acts) runs
one episode on each fixed held-out layout (``--eval-layouts`` per family and
``--eval-robots`` count) of the training families and of the held-out families.

Writes to ``--out-dir``, each file atomically: ``<exp-name>.zip`` (the SB3 model),
``<exp-name>.npz`` (the actor that ``PPOPolicy`` loads), ``<exp-name>.json`` (the exact
command, date, seed, robot-steps, wall time, robot-steps/s, the split, the final
held-out success, versions), ``<exp-name>_heldout.csv`` (one row per held-out
evaluation, rewritten after each), ``<exp-name>_curve.csv`` (training episodes'
moving averages) and ``<exp-name>_curve.png`` (both curves).

    python examples/train_ppo.py --total-timesteps 30000000 --time-limit-s 3600 \\
        --eval-every 1500000 --eval-layouts 4 --out-dir controllers/baselines/checkpoints \\
        --no-progress                                                # the shipped checkpoint
    python examples/train_ppo.py --total-timesteps 3000 --robots 2 3 --eval-robots 2 \\
        --eval-layouts 1 --out-dir /tmp/ppo                          # a smoke run

``python examples/train_ppo.py --help`` lists every option.

Needs: pip install 'zonoenv[rl]' (tests/test_extras.py checks that it is enough).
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

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from anywhere
    sys.path.insert(0, str(ROOT))

from controllers.baselines.ppo_curve import (  # noqa: E402
    learning_curve,
    plot_curves,
    write_heldout_csv,
    write_train_csv,
)
from controllers.baselines.ppo_eval import evaluate, pooled  # noqa: E402
from controllers.baselines.ppo_split import (  # noqa: E402
    EVAL_ROBOTS,
    HELD_OUT_FAMILIES,
    TRAIN_FAMILIES,
    TRAIN_ROBOTS,
    TRAIN_SEEDS,
    draw_layouts_from,
    eval_specs,
    split_record,
    train_specs,
)
from zonoenv.fileio import atomic_write, atomic_writer  # noqa: E402


@dataclass
class Args:
    exp_name: str = "ppo_zonoenv"
    """name of the run: the stem of every file written"""
    seed: int = 1
    """seed of python, numpy, torch, the episode seeds and the layout streams"""
    total_timesteps: int = 3_000_000
    """robot-steps of experience (one per robot slot per env step)"""
    families: tuple[str, ...] = TRAIN_FAMILIES
    """generators trained on: one copy per family and robot count, a new layout (seed in
    [2**31, 2**32), disjoint from the bench's) every episode"""
    robots: tuple[int, ...] = TRAIN_ROBOTS
    """robot counts of the training copies"""
    held_out: tuple[str, ...] = HELD_OUT_FAMILIES
    """generators never trained on, evaluated during training"""
    scenarios: tuple[str, ...] = ()
    """more training entries as given (fixed scenarios such as `crossing`, or generators,
    which then also draw their layouts from the training seeds)"""
    copies: int = 1
    """copies of every training entry in the batch"""
    max_cycles: int = 0
    """truncate an episode after this many steps (0: at the scenario's max_time, as the bench)"""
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
    batch_size: int = 2048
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
    curve_window: int = 500
    """episodes in the moving average of the training curve"""
    eval_every: int = 250_000
    """robot-steps between held-out evaluations (also one before training and one at the end)"""
    eval_robots: tuple[int, ...] = EVAL_ROBOTS
    """robot counts of the held-out evaluation layouts"""
    eval_layouts: int = 3
    """held-out layouts per family and robot count (seeds 2**32 + k)"""
    time_limit_s: float = 0.0
    """stop training at the first rollout end after this many seconds (0: no limit); the
    record says how many robot-steps were done"""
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
    for f in dataclasses.fields(Args):
        if isinstance(f.default, tuple):
            values[f.name] = tuple(values[f.name])
    args = Args(**values)
    if args.total_timesteps < 1 or args.n_steps < 1 or args.batch_size < 1:
        parser.error("total-timesteps, n-steps and batch-size must be positive")
    if args.eval_every < 1 or args.eval_layouts < 1 or args.max_cycles < 0:
        parser.error("eval-every and eval-layouts must be positive, max-cycles >= 0")
    if not args.families and not args.scenarios:
        parser.error("give at least one of --families, --scenarios")
    both = sorted(set(args.families) & set(args.held_out))
    if both:
        parser.error(f"--held-out families {both} are also in --families")
    from controllers.evaluation.episodes import SEEDED_GENERATORS

    for name in (*args.families, *args.held_out):
        if name not in SEEDED_GENERATORS:
            parser.error(f"{name!r} is not a seeded scenario generator (see zonoenv list)")
    if any(n < 1 for n in (*args.robots, *args.eval_robots)):
        parser.error("--robots and --eval-robots must be positive counts")
    return args


# ---------------------------------------------------------------------- environments


def env_options(args: Args) -> dict[str, Any]:
    """The zonoenv options of every training (and held-out evaluation) env."""
    options: dict[str, Any] = {
        "start_noise": [args.start_noise, args.start_noise, 3.0 * args.start_noise],
        "start_time_jitter": args.start_time_jitter,
        "progress_reward": args.progress_reward,
        "goal_reward": args.goal_reward,
        "collision_penalty": args.collision_penalty,
        "time_penalty": args.time_penalty,
    }
    if args.max_cycles:
        options["max_cycles"] = args.max_cycles
    return options


def training_specs(args: Args) -> list[str]:
    """Every training entry: one per family and robot count, then ``--scenarios``."""
    return [*train_specs(args.families, args.robots), *args.scenarios]


def make_vec_env(args: Args) -> Any:
    """The training batch: ``args.copies`` copies of every entry of :func:`training_specs`.

    One :func:`zonoenv.vector_env` steps every copy in one compiled call per
    phase; :class:`~controllers.baselines.sb3_vector.VectorVecEnv` gives each
    robot a slot. A generator entry (no ``seed``) draws a new layout every
    episode, its seed in ``TRAIN_SEEDS`` (:func:`~controllers.baselines.ppo_split.
    draw_layouts_from`); copy ``c``'s stream is seeded ``args.seed + c``.
    """
    import zonoenv
    from controllers.baselines.ppo import ObservationFeatures
    from controllers.baselines.sb3_vector import VectorVecEnv

    specs = [name for name in training_specs(args) for _ in range(args.copies)]
    batch = zonoenv.vector_env(specs, len(specs), autoreset_mode="disabled", **env_options(args))
    draw_layouts_from(batch.layouts, TRAIN_SEEDS)
    features = ObservationFeatures.for_env(batch)
    return VectorVecEnv(batch, features=features, seed=args.seed)


def heldout_specs(args: Args) -> list[str]:
    """The fixed held-out layouts: training families and held-out families, seeds in EVAL."""
    fams = [f for f in (*args.families, *args.held_out)]
    return eval_specs(fams, args.eval_robots, args.eval_layouts)


# ---------------------------------------------------------------------- main


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Train, save the checkpoint, the curves and the run record; return the record."""
    args = parse_args(argv)
    import torch

    torch.set_num_threads(args.threads)
    fast_torch()
    import stable_baselines3
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    from controllers.baselines.ppo import actor_from_sb3, export_actor
    from controllers.progress import Progress

    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = out / args.exp_name

    venv = make_vec_env(args)
    features = venv.features
    episodes: list[tuple[int, float, float]] = []
    evals: list[list[float]] = []
    eval_s = [0.0]
    ev_specs = heldout_specs(args)
    ev_options = env_options(args)
    clock = [time.perf_counter()]
    stopped = [False]

    def evaluate_now(step: int, model: Any) -> None:
        t = time.perf_counter()
        scores = evaluate(actor_from_sb3(model), features, ev_specs, ev_options, seed=args.seed)
        inside = pooled(scores, args.families)
        outside = pooled(scores, args.held_out)
        evals.append(
            [
                step,
                t - clock[0] - eval_s[0],
                inside["robot_success"],
                outside["robot_success"],
                inside["success"],
                outside["success"],
            ]
        )
        eval_s[0] += time.perf_counter() - t
        write_heldout_csv(evals, Path(str(stem) + "_heldout.csv"))
        print(
            f"train_ppo: held-out at {step} steps: robot success {inside['robot_success']:.3f} "
            f"(training families, held-out seeds), {outside['robot_success']:.3f} "
            f"(held-out families); {time.perf_counter() - t:.1f} s",
            file=sys.stderr,
            flush=True,
        )

    class Record(BaseCallback):
        """Collects per-robot episodes, evaluates on held-out layouts, drives the bar."""

        def __init__(self) -> None:
            super().__init__()
            self.bar = Progress(args.total_timesteps, "train_ppo", "steps", enabled=args.progress)
            self.next_eval = args.eval_every

        def _on_training_start(self) -> None:
            evaluate_now(0, self.model)

        def _collect(self) -> None:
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

        def _on_rollout_end(self) -> None:
            # between rollouts the weights are those of the last update: evaluate them
            if self.num_timesteps >= self.next_eval:
                evaluate_now(self.num_timesteps, self.model)
                while self.next_eval <= self.num_timesteps:
                    self.next_eval += args.eval_every
            if args.time_limit_s and time.perf_counter() - clock[0] >= args.time_limit_s:
                stopped[0] = True

        def _on_step(self) -> bool:
            self._collect()
            return not stopped[0]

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
    clock[0] = t0
    model.learn(total_timesteps=args.total_timesteps, callback=Record())
    if not evals or evals[-1][0] != model.num_timesteps:
        evaluate_now(int(model.num_timesteps), model)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - cpu0  # robust to other processes taking the cores
    venv.close()
    train_wall = wall - eval_s[0]

    rows = np.array(episodes, dtype=np.float64).reshape(-1, 3)
    tail = rows[-args.curve_window :]
    final_return = float(tail[:, 1].mean()) if len(tail) else float("nan")
    final_success = float(tail[:, 2].mean()) if len(tail) else float("nan")
    last = evals[-1]
    command = "python examples/train_ppo.py " + shlex.join(sys.argv[1:] if argv is None else argv)
    split = split_record(args.families, args.held_out, args.robots, args.eval_robots)
    split["train_scenarios"] = list(args.scenarios)
    split["eval_layouts_per_pair"] = args.eval_layouts
    record = {
        "command": command.strip(),
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "seed": args.seed,
        "args": {k: list(v) if isinstance(v, tuple) else v for k, v in vars(args).items()},
        "split": split,
        "timesteps": int(model.num_timesteps),
        "stopped_by_time_limit": stopped[0],
        "episodes": len(rows),
        "wall_time_s": round(wall, 1),
        "train_wall_time_s": round(train_wall, 1),
        "eval_wall_time_s": round(eval_s[0], 1),
        "cpu_time_s": round(cpu, 1),
        "robot_steps_per_s": round(model.num_timesteps / max(train_wall, 1e-9), 1),
        "final_mean_return": round(final_return, 3),
        "final_success_rate": round(final_success, 3),
        "final_window_episodes": len(tail),
        "final_heldout": {
            "timestep": int(last[0]),
            "train_family_robot_success": round(last[2], 4),
            "held_out_family_robot_success": round(last[3], 4),
            "train_family_success": round(last[4], 4),
            "held_out_family_success": round(last[5], 4),
            "episodes": len(ev_specs),
        },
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
    # every file through zonoenv.fileio's atomic write: a killed run leaves whole files
    with atomic_writer(str(stem) + ".zip") as fh:
        model.save(fh)
    export_actor(model, str(stem) + ".npz", features, meta=record)
    curve = learning_curve(rows, args.curve_window)
    write_train_csv(curve, Path(str(stem) + "_curve.csv"))
    fams = ", ".join(args.families)
    title = (
        f"PPO shared by all robots, trained on {fams} ({len(args.robots)} robot counts), "
        f"seed {args.seed}\nheld out: {', '.join(args.held_out)}; "
        f"{args.eval_layouts * len(args.eval_robots)} layouts per family"
    )
    plot_curves(curve, np.asarray(evals), Path(str(stem) + "_curve.png"), args.curve_window, title)
    atomic_write(str(stem) + ".json", json.dumps(record, indent=2) + "\n")
    print(
        f"train_ppo: {record['timesteps']} steps in {train_wall:.0f} s of training "
        f"({record['robot_steps_per_s']:.0f} robot-steps/s) + {eval_s[0]:.0f} s of held-out "
        f"evaluation (CPU {cpu:.0f} s); held-out robot success {last[2]:.3f} (training "
        f"families), {last[3]:.3f} (held-out families); training success {final_success:.2f}; "
        f"wrote {stem}.{{zip,npz,json}}, {stem}_curve.{{png,csv}}, {stem}_heldout.csv"
    )
    return record


if __name__ == "__main__":
    main()
