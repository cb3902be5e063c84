"""``zonoenv bench`` over the scenario families: success, collisions, makespan, wall time.

One ``zonoenv bench`` command (a subprocess, exactly as a user types it) runs
every family (``maze``, ``doorways``, ``corridor``, ``junction``, ``packed``,
``staggered``) at each ``--n-robots`` for every ``--policies``, with the
benchmark's episode variation: start noise 0.02 m / 0.02 m / 0.02 rad and
start-time jitter 0.5 s (``--start-noise``, ``--start-time-jitter``, the bench's
defaults, passed explicitly here).

Layouts: ``zonoenv bench`` draws a new layout per episode only for ``random``
(``controllers.evaluation.episodes.SEEDED_GENERATORS``), so by default this
script gives each episode its own layout by naming it, ``maze:n_robots=10,seed=k``
for ``k < --episodes``, one episode each (every policy meets the same ones);
``--fixed-layout`` runs ``--episodes`` episodes of the ``seed=0`` layout instead.

Printed per family and robot count and policy: episodes, success rate (every
robot arrived without contact), robot success rate, collisions per episode
(robot-robot / obstacle), mean makespan over the successful episodes [s], mean
episode wall time [s]; and the bench's total wall time. The bench folder
(``--out``, default ``out/bench_families``) keeps the usual tables, summary and
plots; the figures here are also written as JSON (``--json``).

Usage::

    python benchmarks/families.py --policies abstraction,cbf --n-robots 10 --episodes 3
    python benchmarks/families.py                  # every policy, 20 episodes, n = 10 and 20
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import subprocess
import sys
import time
from collections import defaultdict
from datetime import datetime, timezone
from pathlib import Path

from zonoenv.fileio import atomic_write

FAMILIES = ("maze", "doorways", "corridor", "junction", "packed", "staggered")
ROOT = Path(__file__).resolve().parent.parent


def labels(families: list[str], counts: list[int], episodes: int, fixed: bool) -> list[str]:
    """The bench's scenario labels (one per layout)."""
    if fixed:
        return [f"{f}:n_robots={n},seed=0" for f in families for n in counts]
    return [f"{f}:n_robots={n},seed={k}" for f in families for n in counts for k in range(episodes)]


def summarise(rows: list[dict[str, str]]) -> list[dict]:
    """Per (family, n_robots, policy): the figures of the module docstring."""
    groups: dict[tuple[str, int, str], list[dict[str, str]]] = defaultdict(list)
    for row in rows:
        name, _, params = row["scenario"].partition(":")
        n = int(dict(p.split("=") for p in params.split(","))["n_robots"])
        groups[(name, n, row["policy"])].append(row)

    def num(row: dict[str, str], key: str) -> float | None:
        v = row.get(key, "")
        return float(v) if v not in ("", None) else None

    out = []
    for (family, n, policy), group in sorted(groups.items()):
        ok = [r for r in group if r["status"] == "ok"]
        spans = [m for r in ok if (m := num(r, "makespan")) is not None]
        success = [r.get("success") == "True" for r in ok]
        out.append(
            {
                "family": family,
                "n_robots": n,
                "policy": policy,
                "episodes": len(group),
                "errors": len(group) - len(ok),
                "success": sum(success) / len(ok) if ok else None,
                "robot_success": sum(num(r, "robot_success") or 0.0 for r in ok) / len(ok)
                if ok
                else None,
                "robot_collisions": sum(num(r, "robot_collisions") or 0.0 for r in ok) / len(ok)
                if ok
                else None,
                "obstacle_collisions": sum(num(r, "obstacle_collisions") or 0.0 for r in ok)
                / len(ok)
                if ok
                else None,
                "makespan": sum(spans) / len(spans) if spans else None,
                "episode_s": sum(num(r, "episode_s") or 0.0 for r in ok) / len(ok) if ok else None,
            }
        )
    return out


def fmt(v: float | None, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def main(argv: list[str] | None = None) -> int:
    """Run the bench over the families and print the table; returns the bench's exit status."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--policies", default="abstraction,offline,gotogoal,cbf,ppo")
    p.add_argument("--families", default=",".join(FAMILIES))
    p.add_argument("--n-robots", default="10,20", help="comma-separated robot counts")
    p.add_argument("--episodes", "-k", type=int, default=20, help="per family, count, policy")
    p.add_argument("--workers", "-w", type=int, default=None)
    p.add_argument("--fixed-layout", action="store_true", help="one layout (seed=0) per family")
    p.add_argument("--out", type=Path, default=Path("out/bench_families"))
    p.add_argument("--json", type=Path, default=ROOT / "benchmarks/results/families.json")
    args = p.parse_args(argv)
    families = [f.strip() for f in args.families.split(",") if f.strip()]
    unknown = sorted(set(families) - set(FAMILIES))
    if unknown:
        p.error(f"--families: unknown {unknown} (known: {list(FAMILIES)})")
    counts = [int(n) for n in args.n_robots.split(",")]
    scenarios = labels(families, counts, args.episodes, args.fixed_layout)
    cmd = [
        sys.executable, "-m", "zonoenv.cli", "bench",
        "--scenarios", ",".join(scenarios),
        "--policies", args.policies,
        "--episodes", str(args.episodes if args.fixed_layout else 1),
        "--start-noise", "0.02,0.02,0.02",
        "--start-time-jitter", "0.5",
        "--out", str(args.out),
        "--no-plots", "--quiet",
    ]  # fmt: skip
    if args.workers:
        cmd += ["--workers", str(args.workers)]
    shown = " ".join(["bench", "--scenarios", f"<{len(scenarios)} labels: {scenarios[0]},...>"])
    shown += " " + " ".join(cmd[6:])
    print(f"$ zonoenv {shown}", flush=True)
    t0 = time.perf_counter()
    rc = subprocess.run(cmd, cwd=ROOT, check=False).returncode
    wall = time.perf_counter() - t0
    with open(args.out / "episodes.csv", newline="", encoding="utf-8") as fh:
        table = summarise([r for r in csv.DictReader(fh) if r["scenario"] in set(scenarios)])
    head = f"{'family':<10} {'n':>3} {'policy':<12} {'eps':>4} {'success':>8} {'robots':>7}"
    print(f"\n{head} {'rr-coll':>8} {'obs-coll':>8} {'makespan':>9} {'episode_s':>9}")
    for r in table:
        print(
            f"{r['family']:<10} {r['n_robots']:>3} {r['policy']:<12} {r['episodes']:>4} "
            f"{fmt(r['success'], '.2f'):>8} {fmt(r['robot_success'], '.2f'):>7} "
            f"{fmt(r['robot_collisions'], '.2f'):>8} {fmt(r['obstacle_collisions'], '.2f'):>8} "
            f"{fmt(r['makespan'], '.1f'):>9} {fmt(r['episode_s'], '.1f'):>9}"
            + (f"  ({r['errors']} errors)" if r["errors"] else "")
        )
    print(f"\nbench wall time: {wall:.1f} s (exit status {rc})")
    result = {
        "command": " ".join(["python", "benchmarks/families.py", *(argv or sys.argv[1:])]),
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": f"{platform.machine()} {platform.processor() or ''} {os.cpu_count()} CPUs",
        "python": platform.python_version(),
        "wall_s": round(wall, 1),
        "exit_status": rc,
        "rows": table,
    }
    atomic_write(args.json, json.dumps(result, indent=2) + "\n")
    return rc


if __name__ == "__main__":
    raise SystemExit(main())
