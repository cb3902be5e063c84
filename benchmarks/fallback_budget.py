"""What the complete fallback search of problem (11) costs per flow, and what its budget buys.

The fallback's budget is a count of flows (:data:`controllers.coordination.search.
FALLBACK_EXPANSIONS`), so that a seed drives the same way on any machine. This script
runs episodes with an unbounded budget, records every fallback run's flows and CPU
time (``time.process_time``, the search's own cost), and prints per scenario: how
many runs, their flows (median, p99, max), the CPU time per million flows, how many
runs a budget would cut, and the CPU time a run at the budget takes (the rate times
the budget, and the largest measured run at or under it). Writes
``benchmarks/results/fallback_budget.json``.

Usage::

    python benchmarks/fallback_budget.py [--episodes 2] [--scenarios crossing,...]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
SCENARIOS = ("crossing", "circle_swap:n=8", "circle_swap:n=16", "doorways:n_robots=10")
BUDGETS = (100_000, 200_000, 500_000, 1_000_000)
UNBOUNDED = 10**12


def main() -> int:
    """Run the benchmark; returns the exit status."""
    import zonoenv
    from controllers import AbstractionController, run_episode
    from controllers.coordination.search import FALLBACK_EXPANSIONS

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=2, help="episodes per scenario (seeds 0..)")
    parser.add_argument("--scenarios", default=",".join(SCENARIOS))
    args = parser.parse_args()
    rows = []
    for name in args.scenarios.split(","):
        policy = AbstractionController(progress=False, fallback_expansions=UNBOUNDED)
        env = zonoenv.parallel_env(name, start_noise=(0.02, 0.02, 0.02), start_time_jitter=0.5)
        flows: list[int] = []
        cpu: list[float] = []
        for ep in range(args.episodes):
            run_episode(env, policy, seed=ep)
            for ag in policy.agents.values():
                flows.extend(ag.search.fallback_flows)
                cpu.extend(ag.search.fallback_cpu_seconds)
        f = np.asarray(flows, dtype=np.float64)
        c = np.asarray(cpu)
        big = f >= 10_000  # the rate from runs long enough to time
        rate = float(c[big].sum() / f[big].sum() * 1e6) if big.any() else None  # [s / 1e6 flows]
        row = {
            "scenario": name,
            "episodes": args.episodes,
            "runs": len(f),
            "flows_median": float(np.median(f)) if len(f) else None,
            "flows_p99": float(np.percentile(f, 99)) if len(f) else None,
            "flows_max": float(f.max()) if len(f) else None,
            "cpu_ms_per_million_flows": None if rate is None else rate * 1e3,
            "cpu_max_ms": float(c.max() * 1e3) if len(c) else None,
            "cut": {str(b): int((f > b).sum()) for b in BUDGETS},
            "cpu_ms_at_budget": {str(b): None if rate is None else rate * b / 1e3 for b in BUDGETS},
            "cpu_ms_max_within": {
                str(b): float(c[f <= b].max() * 1e3) if (f <= b).any() else None for b in BUDGETS
            },
        }
        rows.append(row)
        print(
            f"{name:<22} runs {row['runs']:>4}  flows median {row['flows_median'] or 0:>9.0f} "
            f"p99 {row['flows_p99'] or 0:>9.0f} max {row['flows_max'] or 0:>9.0f}  "
            f"cpu {row['cpu_ms_per_million_flows'] or 0:>6.1f} ms/1e6 flows  "
            f"max {row['cpu_max_ms'] or 0:>6.1f} ms  cut "
            + " ".join(
                f"{b // 1000}k:{n}" for b, n in zip(BUDGETS, row["cut"].values(), strict=True)
            )
        )
    RESULTS.mkdir(parents=True, exist_ok=True)
    meta = {
        "machine": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "load": os.getloadavg()[0],
        "python": platform.python_version(),
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "default_budget": FALLBACK_EXPANSIONS,
        "note": "CPU time is time.process_time of each fallback run (the search's own cost)",
    }
    path = RESULTS / "fallback_budget.json"
    path.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
