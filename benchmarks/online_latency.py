"""Online decision latency (issue 4): REG per robot-step and DET per resolution.

For each scenario the offline stage is built first (and cached), then
``--episodes`` episodes are run with the online controller, and every decision
of every robot is timed: its prediction, message handling, detection and, for
DET, the local search of problem (11). REG is "a step without search", DET "a
step with a search" (the complete fallback search included, when the beam found
nothing). The fallback's own runs are reported apart: how many, how many found a
plan and how many spent their flow budget, their p99 and max wall time, and their p99
CPU time (the search's own cost, without the waits of a shared machine).
Targets: REG median <= 0.2 ms per robot; DET p99 <= 30 ms and max below tau
(300 ms), fallback included. Prints a table and writes
benchmarks/results/online_latency.json.

Usage::

    python benchmarks/online_latency.py [--episodes 3]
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
SCENARIOS = ("paper", "crossing", "circle_swap:n=8")


def main() -> int:
    """Run the benchmark; returns the exit status."""
    import zonoenv
    from controllers import AbstractionController, run_episode

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=3, help="episodes per scenario (seeds 0..)")
    parser.add_argument("--scenarios", default=",".join(SCENARIOS))
    args = parser.parse_args()
    rows = []
    for name in args.scenarios.split(","):
        policy = AbstractionController(progress=False)
        env = zonoenv.parallel_env(name, start_noise=(0.02, 0.02, 0.02), start_time_jitter=0.3)
        run_episode(env, policy, seed=0, max_steps=1)  # build / load the offline stage
        reg: list[float] = []
        det: list[float] = []
        fallback: list[float] = []
        fallback_cpu: list[float] = []
        found = rejected = timeouts = 0
        steps = 0
        for ep in range(args.episodes):
            rec = run_episode(env, policy, seed=ep)
            steps += rec["steps"]
            reg.extend(policy.log.timing("REG"))
            det.extend(policy.log.timing("DET"))
            fallback.extend(policy.log.timing("FALLBACK"))
            found += sum(ag.search.fallback_found for ag in policy.agents.values())
            for ag in policy.agents.values():
                fallback_cpu.extend(ag.search.fallback_cpu_seconds)
            rejected += sum(ag.search.rejected for ag in policy.agents.values())
            timeouts += sum(ag.search.fallback_exhausted for ag in policy.agents.values())
        r = np.asarray(reg) * 1e3
        d = np.asarray(det) * 1e3
        f = np.asarray(fallback) * 1e3
        fc = np.asarray(fallback_cpu) * 1e3
        row = {
            "scenario": name,
            "episodes": args.episodes,
            "steps": steps,
            "reg_n": len(r),
            "reg_median_ms": float(np.median(r)),
            "reg_p99_ms": float(np.percentile(r, 99)),
            "reg_max_ms": float(r.max()),
            "det_n": len(d),
            "det_median_ms": float(np.median(d)) if len(d) else None,
            "det_p99_ms": float(np.percentile(d, 99)) if len(d) else None,
            "det_max_ms": float(d.max()) if len(d) else None,
            "fallback_n": len(f),
            "fallback_found": found,
            "fallback_exhausted": timeouts,
            "fallback_p99_ms": float(np.percentile(f, 99)) if len(f) else None,
            "fallback_max_ms": float(f.max()) if len(f) else None,
            "fallback_cpu_p99_ms": float(np.percentile(fc, 99)) if len(fc) else None,
            "fallback_cpu_max_ms": float(fc.max()) if len(fc) else None,
            "rejected_plans": rejected,
        }
        rows.append(row)
    print(
        f"{'scenario':<17} {'REG n':>7} {'median':>8} {'p99':>7} {'max':>7}   "
        f"{'DET n':>6} {'median':>8} {'p99':>7} {'max':>7}   "
        f"{'fb n':>5} {'found':>5} {'t/o':>4} {'p99':>7} {'max':>7} {'cpu p99':>8}   [ms]"
    )
    for r in rows:
        if r["det_n"]:
            det = f"{r['det_n']:>6} {r['det_median_ms']:>8.2f} "
            det += f"{r['det_p99_ms']:>7.2f} {r['det_max_ms']:>7.2f}"
        else:
            det = f"{0:>6} {'-':>8} {'-':>7} {'-':>7}"
        reg = f"{r['reg_n']:>7} {r['reg_median_ms']:>8.3f} "
        reg += f"{r['reg_p99_ms']:>7.2f} {r['reg_max_ms']:>7.2f}"
        fb = f"{r['fallback_n']:>5} {r['fallback_found']:>5} {r['fallback_exhausted']:>4} "
        if r["fallback_n"]:
            fb += f"{r['fallback_p99_ms']:>7.2f} {r['fallback_max_ms']:>7.2f} "
            fb += f"{r['fallback_cpu_p99_ms']:>8.2f}"
        else:
            fb += f"{'-':>7} {'-':>7} {'-':>8}"
        print(f"{r['scenario']:<17} {reg}   {det}   {fb}")
    RESULTS.mkdir(parents=True, exist_ok=True)
    meta = {
        "machine": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "date": time.strftime("%Y-%m-%d"),
        "targets": {"reg_median_ms": 0.2, "det_p99_ms": 30.0, "det_max_ms": 300.0},
        "note": "DET includes the complete fallback search; fallback_* are its own runs",
    }
    (RESULTS / "online_latency.json").write_text(json.dumps({"meta": meta, "rows": rows}, indent=2))
    print(f"wrote {RESULTS / 'online_latency.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
