"""Synthesis benchmark (issue 3): time and peak memory of the offline half, vs SCOTS.

Cases, each run in a fresh subprocess so that its peak RSS is its own:

* ``synth_1x1``: ``zonoenv synth`` on the reference problem (tests/data/reference);
* ``synth_2x2``: the same problem scaled to 2 x 2 m (same relative obstacle and
  target boxes);
* ``paper_offline``: the whole offline stage of ``paper`` (covering, graph, all
  local controllers of the three robots) from a cold cache;
* ``global_paper`` (stretch, ``--global``): one controller for the whole
  16 x 10 m workspace at the paper's grid (8.1 million cells x 341 inputs).

SCOTS v0.2 on this 2-core machine (tests/data/reference/README.md and the issue):
1 x 1 m 4.7 s / 1.0 GB; 2 x 2 m 30.4 s / 4.3 GB; the global controller would
need about 170 GB. Prints a table and writes benchmarks/results/synthesis.json.

Usage::

    python benchmarks/synthesis.py            # the three main cases
    python benchmarks/synthesis.py --global   # and the 16 x 10 m stretch
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
SCOTS = {"synth_1x1": (4.7, 1.04), "synth_2x2": (30.4, 4.3), "global_paper": (None, 170.0)}


def problem_toml(size: float) -> str:
    """The reference reach-avoid problem scaled to ``size`` x ``size`` m."""
    s = size
    return f"""[grid]
lower = [0.0, 0.0, {-math.pi!r}]
upper = [{s!r}, {s!r}, {math.pi!r}]
eta = [0.05, 0.05, 0.05]
periodic = [false, false, false]
[inputs]
lower = [0.0, -1.5]
upper = [1.0, 1.5]
eta = [0.1, 0.1]
[dynamics]
model = "unicycle"
tau = 0.3
[spec]
obstacles = [[{0.4 * s!r}, {0.6 * s!r}, {0.3 * s!r}, {0.7 * s!r}]]
target = [{0.8 * s!r}, {0.95 * s!r}, {0.8 * s!r}, {0.95 * s!r}]
"""


_PAPER = """
import time, zonoenv
from controllers.abstraction.planner import OfflinePlanner
from controllers.abstraction.store import ControllerCache
t = time.perf_counter()
cache = ControllerCache(enabled=False)
planner = OfflinePlanner(zonoenv.load("paper"), cache=cache, progress=False)
plans = planner.plan_all()
print("SECONDS", time.perf_counter() - t)
print("CELLS", sum(len(p.stages) for p in plans))
"""

_GLOBAL = """
import math, time, numpy as np, zonoenv
from controllers.abstraction import input_grid, state_grid, unicycle_posts, solve_reach_avoid
from controllers.abstraction.regions import avoid_mask, inner, lift
from controllers.progress import Progress
s = zonoenv.load("paper")
t = time.perf_counter()
g = state_grid((0, 0, -math.pi), (16, 10, math.pi), (0.05, 0.05, 0.05))
posts = unicycle_posts(g, input_grid((0, -1.5), (1, 1.5), (0.1, 0.1)), 0.3, exact_rest=True)
r = s.robots[0]
avoid = avoid_mask(g, s.obstacle_union, s.workspace, r.radius + 0.2)
target = inner(g, r.goal.polygon) & ~avoid
bar = Progress(None, desc="global synthesis", unit="levels")
res = solve_reach_avoid(posts, lift(target, g.shape[2]), lift(avoid, g.shape[2]),
                        progress=lambda l, w, n: bar.set(l, postfix=f"{w}/{n} cells"))
bar.close()
print("SECONDS", time.perf_counter() - t)
print("CELLS", g.size)
print("WON", int((res.value_tyx >= 0).sum()))
print("LEVELS", res.levels)
"""


_PEAK = """
import atexit, resource, sys
atexit.register(lambda: print("PEAK_KB", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss))
"""


def run(code: str, env: dict | None = None) -> tuple[float, float, str]:
    """Run Python ``code`` in a fresh interpreter; (wall [s], its own peak RSS [GB], stdout)."""
    t0 = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", _PEAK + code], capture_output=True, text=True, env=env, check=True
    )
    wall = time.perf_counter() - t0
    peak_kb = int(out.stdout.split("PEAK_KB")[-1].split()[0])
    return wall, peak_kb / 1024 / 1024, out.stdout


def _stats(out: str) -> dict[str, str]:
    return dict(line.split()[:2] for line in out.splitlines() if line[:1].isupper())


def main() -> int:
    """Run the benchmark; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--global", dest="stretch", action="store_true", help="also the 16 x 10 m case"
    )
    args = parser.parse_args()
    rows = []
    env = {**os.environ, "ZONOENV_PROGRESS": "0", "OMP_NUM_THREADS": "1"}
    with tempfile.TemporaryDirectory() as tmp:
        for name, size in (("synth_1x1", 1.0), ("synth_2x2", 2.0)):
            prob = Path(tmp) / f"{name}.toml"
            prob.write_text(problem_toml(size))
            out = Path(tmp) / f"{name}.zctl"
            code = (
                "from zonoenv.cli import main\n"
                f"main(['synth', {str(prob)!r}, '--out', {str(out)!r}, '--quiet'])\n"
            )
            wall, peak, _ = run(code, env)
            rows.append({"case": name, "seconds": wall, "peak_gb": peak})
        wall, peak, out = run(_PAPER, {**env, "ZONOENV_CACHE": tmp})
        stats = _stats(out)
        rows.append(
            {
                "case": "paper_offline",
                "seconds": float(stats["SECONDS"]),
                "peak_gb": peak,
                "process_seconds": wall,
                "local_controllers": int(stats["CELLS"]),
            }
        )
        if args.stretch:
            wall, peak, out = run(_GLOBAL, {**env, "ZONOENV_PROGRESS": "1"})
            stats = _stats(out)
            rows.append(
                {
                    "case": "global_paper",
                    "seconds": float(stats["SECONDS"]),
                    "peak_gb": peak,
                    "cells": int(stats["CELLS"]),
                    "levels": int(stats["LEVELS"]),
                    "won": int(stats["WON"]),
                }
            )
    print(
        f"{'case':<15} {'seconds':>9} {'peak GB':>9} {'SCOTS s':>9} {'SCOTS GB':>9} {'speed-up':>9}"
    )
    for r in rows:
        scots_s, scots_gb = SCOTS.get(r["case"], (None, None))
        speed = f"{scots_s / r['seconds']:.0f}x" if scots_s else "-"
        print(
            f"{r['case']:<15} {r['seconds']:>9.2f} {r['peak_gb']:>9.3f} "
            f"{scots_s if scots_s else '-':>9} {scots_gb if scots_gb else '-':>9} {speed:>9}"
        )
    RESULTS.mkdir(parents=True, exist_ok=True)
    meta = {
        "machine": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "date": time.strftime("%Y-%m-%d"),
    }
    (RESULTS / "synthesis.json").write_text(json.dumps({"meta": meta, "rows": rows}, indent=2))
    print(f"wrote {RESULTS / 'synthesis.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
