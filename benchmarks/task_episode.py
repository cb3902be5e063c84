"""One episode of the abstraction controller on an LTLf task scenario, drawn and timed.

Runs ``AbstractionController`` on ``--scenario`` (default ``depot``) with the bench's
start noise and jitter, prints each robot's visits (the steps at which its automaton
moved, with the regions it was in), writes the figure (regions, trajectories, the
numbered order of visits; ``docs/tasks_depot.png`` by default) and a JSON summary to
``benchmarks/results/task_episode.json``.

    python benchmarks/task_episode.py --scenario depot --seed 0 --out docs/tasks_depot.png
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import zonoenv  # noqa: E402
from controllers import AbstractionController  # noqa: E402
from controllers.base import rollout  # noqa: E402
from zonoenv.fileio import atomic_write  # noqa: E402
from zonoenv.plotting import (  # noqa: E402
    draw_scenario,
    draw_trajectories,
    draw_visits,
    new_figure,
    robot_colors,
)
from zonoenv.tasks import RegionSet  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="depot")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=ROOT / "docs" / "tasks_depot.png")
    p.add_argument(
        "--json", type=Path, default=ROOT / "benchmarks" / "results" / "task_episode.json"
    )
    args = p.parse_args(argv)
    env = zonoenv.parallel_env(args.scenario, start_noise=0.02, start_time_jitter=0.5)
    s = env.scenario
    regions = RegionSet.build(s.regions)
    policy = AbstractionController(progress=False)
    t0 = time.perf_counter()
    poses, states, visits, last = [], {}, [], {}
    for step in rollout(env, policy, args.seed, None):
        poses.append(env.poses.copy())
        for a, info in step.infos.items():
            i = env.possible_agents.index(a)
            q = info.get("task_state", -1)
            if step.number > 0 and q >= 0 and q != states.get(a):
                held = regions.holding(env.poses[i : i + 1, :2])[0]
                names = [n for n, on in zip(regions.names, held, strict=True) if on]
                visits.append({"step": step.number, "robot": a, "state": int(q), "in": names})
            states[a] = q
            last[a] = dict(info)
    wall = time.perf_counter() - t0
    poses = np.array(poses)
    fig, ax = new_figure(s)
    colors = robot_colors(s.n_robots)
    draw_scenario(ax, s, colors=colors)
    draw_trajectories(ax, poses, colors=colors, radii=[r.radius for r in s.robots])
    draw_visits(
        ax,
        poses,
        [(v["step"], env.possible_agents.index(v["robot"])) for v in visits],
        colors=colors,
    )
    ax.set_title(f"{s.name}: AbstractionController, seed {args.seed} (numbers: order of visits)")
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=130)
    for v in visits:
        print(f"step {v['step']:4d}  {v['robot']}  automaton state {v['state']}  in {v['in']}")
    done = {a: bool(info.get("reached")) for a, info in last.items()}
    print(f"done: {done}; steps {len(poses) - 1}; wall {wall:.1f} s; figure {args.out}")
    summary = {
        "command": " ".join(sys.argv),
        "date_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": platform.node(),
        "scenario": args.scenario,
        "seed": args.seed,
        "visits": visits,
        "done": done,
        "steps": len(poses) - 1,
        "wall_s": round(wall, 2),
    }
    atomic_write(args.json, json.dumps(summary, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
