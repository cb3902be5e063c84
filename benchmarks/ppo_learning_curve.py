"""The shipped PPO run: training wall time, robot-steps per second and the held-out curve.

Reads the checkpoint's files (``<stem>.json`` and ``<stem>_heldout.csv``, written by
``examples/train_ppo.py``) and prints the exact command, date, wall and CPU time,
robot-steps per second (one torch thread), the split, and the held-out success rate
as a function of training robot-steps (robot success: fraction of robots that reached
their goal; episode success: every robot did), for the training families on held-out
seeds and for the held-out families.

    python benchmarks/ppo_learning_curve.py
    python benchmarks/ppo_learning_curve.py --stem runs/ppo/ppo_zonoenv
    python benchmarks/ppo_learning_curve.py --measure 300000   # also time a fresh run

``--measure N`` runs the training recipe for N robot-steps (held-out evaluation only
at the start and end) in a temporary folder and prints its robot-steps per second: on
a shared machine the wall figure includes waits for a core, the CPU figure does not.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(HERE))

from controllers.baselines.ppo_curve import read_heldout_csv  # noqa: E402

DEFAULT_STEM = HERE / "controllers" / "baselines" / "checkpoints" / "ppo_zonoenv"


def report(stem: Path) -> None:
    """Print the run record and the held-out curve of checkpoint ``stem``."""
    record = json.loads(Path(f"{stem}.json").read_text(encoding="utf-8"))
    split = record.get("split", {})
    print(f"checkpoint: {stem}.npz")
    print(f"command:    {record['command']}")
    print(f"date:       {record.get('date', '?')}   machine: {record.get('machine', '?')}")
    print(
        f"training:   {record['timesteps']} robot-steps, {record['episodes']} robot episodes; "
        f"wall {record['wall_time_s']} s (training {record.get('train_wall_time_s')} s + "
        f"held-out evaluation {record.get('eval_wall_time_s')} s), CPU {record['cpu_time_s']} s"
    )
    print(
        f"speed:      {record.get('robot_steps_per_s')} robot-steps/s of training wall time "
        f"({record['timesteps'] / max(record['cpu_time_s'], 1e-9):.0f} per CPU second, "
        f"evaluation included), {record['num_slots']} robot slots"
    )
    print(
        f"families:   trained {split.get('train_families')}, held out "
        f"{split.get('held_out_families')}; robots {split.get('train_robots')}"
    )
    print(f"seeds:      {split.get('seed_rule')}")
    print()
    rows = read_heldout_csv(Path(f"{stem}_heldout.csv"))
    print("held-out robot success (episode success) vs training robot-steps")
    print(f"{'robot-steps':>12} {'wall [s]':>9} {'train families':>16} {'held-out families':>18}")
    for step, wall, a, b, ea, eb in rows:
        print(f"{int(step):>12} {wall:>9.0f} {a:>9.3f} ({ea:.2f}) {b:>11.3f} ({eb:.2f})")
    fin = record.get("final_heldout", {})
    if fin:
        print(
            f"final: {fin['train_family_robot_success']:.3f} (training families, held-out "
            f"seeds), {fin['held_out_family_robot_success']:.3f} (held-out families), over "
            f"{fin['episodes']} fixed layouts"
        )


def measure(steps: int) -> None:
    """Run the recipe for ``steps`` robot-steps and print its speed."""
    with tempfile.TemporaryDirectory() as out:
        env = dict(os.environ, MPLBACKEND="Agg", SDL_VIDEODRIVER="dummy")
        cmd = [sys.executable, "examples/train_ppo.py", "--total-timesteps", str(steps)]
        cmd += ["--eval-every", str(10 * steps), "--no-progress", "--out-dir", out]
        subprocess.run(cmd, cwd=HERE, env=env, check=True, capture_output=True)
        r = json.loads((Path(out) / "ppo_zonoenv.json").read_text(encoding="utf-8"))
    print(
        f"measured: {r['timesteps']} robot-steps, training wall {r['train_wall_time_s']} s "
        f"-> {r['robot_steps_per_s']} robot-steps/s (one torch thread); CPU {r['cpu_time_s']} s "
        f"(evaluation included)"
    )


def main(argv: list[str] | None = None) -> None:
    """Print the shipped run's figures (and optionally time a fresh run)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--stem", type=Path, default=DEFAULT_STEM, help="checkpoint path without suffix")
    p.add_argument("--measure", type=int, default=0, help="also time a run of this many steps")
    a = p.parse_args(argv)
    report(a.stem)
    if a.measure:
        measure(a.measure)


if __name__ == "__main__":
    main()
