"""Wall and CPU time per robot-step of ``examples/train_ppo.py`` (issue 12's PPO figure).

Runs the training script (its defaults: the shipped recipe) for ``--total-timesteps``
robot-steps, ``--repeats`` times, in the source tree ``--tree`` (default: this one;
give an exported older commit, e.g. ``git archive HEAD~3 | tar -x -C /tmp/old``, to
time "before" and "after" one after the other), and prints the ``learn`` wall and CPU
time of each run (the run record's ``train_wall_time_s``, which leaves out the held-out
evaluations, or ``wall_time_s`` for older trees, and ``cpu_time_s``, which includes
them) per robot-step. For the shipped run's own figures and held-out curve see
``benchmarks/ppo_learning_curve.py``.

    python benchmarks/train_ppo_speed.py --repeats 2
    python benchmarks/train_ppo_speed.py --tree /tmp/old --repeats 2

On a shared machine the wall figure includes waits for a core; the CPU figure does not.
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


def run_once(tree: Path, steps: int, extra: list[str]) -> dict:
    """One training run in ``tree``; its run record (``wall_time_s``, ``cpu_time_s``, ...)."""
    with tempfile.TemporaryDirectory() as out:
        env = dict(os.environ, PYTHONPATH=str(tree), MPLBACKEND="Agg", SDL_VIDEODRIVER="dummy")
        cmd = [sys.executable, "examples/train_ppo.py", "--total-timesteps", str(steps)]
        cmd += ["--no-progress", "--out-dir", out, *extra]
        subprocess.run(cmd, cwd=tree, env=env, check=True, capture_output=True)
        return json.loads((Path(out) / "ppo_zonoenv.json").read_text(encoding="utf-8"))


def main(argv: list[str] | None = None) -> None:
    """Time the runs and print one line per run."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--tree", type=Path, default=HERE, help="source tree to run (default: this)")
    p.add_argument("--total-timesteps", type=int, default=200_000)
    p.add_argument("--repeats", type=int, default=1)
    p.add_argument("extra", nargs="*", help="more train_ppo.py options (after --)")
    a = p.parse_args(argv)
    for _ in range(a.repeats):
        r = run_once(a.tree.resolve(), a.total_timesteps, a.extra)
        n = r["timesteps"]
        wall = r.get("train_wall_time_s", r["wall_time_s"])  # without held-out evaluations
        print(
            f"{a.tree}: {n} robot-steps, learn wall {wall} s "
            f"({1e6 * wall / n:.0f} us/step), CPU {r['cpu_time_s']} s "
            f"({1e6 * r['cpu_time_s'] / n:.0f} us/step), final return {r['final_mean_return']}",
            flush=True,
        )


if __name__ == "__main__":
    main()
