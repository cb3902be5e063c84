"""The CBF filter's QPs: the batched exact enumeration against a per-robot ``quadprog`` loop.

Issue 24 measured ``controllers.baselines.qp``'s enumeration (every QP of the batch at
once, ``1 + m + m (m - 1) / 2`` candidates each) against ``quadprog.solve_qp`` called once
per robot: 1.27 ms vs 0.24 ms a call at 10 robots, 6.6 vs 0.50 ms at 20. This script
records the QPs the CBF filter really solves (``CBFController`` on ``circle_swap``,
``random`` and ``packed`` with N robots, every call of its solver, the relaxed re-solves
included), then solves each recorded
batch with both methods, interleaved, and prints the median CPU milliseconds per batch and
the largest difference between the two answers, and the total over every batch (what
the filter's ``act`` spends).
Writes ``benchmarks/results/qp_solvers.json``.

Usage::

    python benchmarks/qp_solvers.py [--robots 10,20] [--episodes 2] [--repeats 5]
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
sys.path.insert(0, str(ROOT))
RESULTS = ROOT / "benchmarks" / "results"


def record(scenario: str, episodes: int) -> list[tuple[np.ndarray, ...]]:
    """The ``(target, a, c, weight)`` of every QP batch the CBF filter solves."""
    import controllers.baselines.cbf as cbf
    import zonoenv
    from controllers.base import run_episode

    calls: list[tuple[np.ndarray, ...]] = []
    real = cbf.solve_qp2

    def recorder(target, a, c, weight=(1.0, 1.0)):
        calls.append(tuple(np.array(x, dtype=np.float64) for x in (target, a, c, weight)))
        return real(target, a, c, weight)

    cbf.solve_qp2 = recorder
    try:
        for seed in range(episodes):
            env = zonoenv.parallel_env(scenario)
            run_episode(env, cbf.CBFController(), seed=seed)
    finally:
        cbf.solve_qp2 = real
    return calls


def _median_ms(fn, args, repeats: int) -> float:
    times = []
    for _ in range(repeats):  # CPU time: the machine's other load does not enter
        t = time.process_time()
        fn(*args)
        times.append(time.process_time() - t)
    return 1e3 * float(np.median(times))


def main(argv: list[str] | None = None) -> int:
    from controllers.baselines.qp import solve_qp2, solve_qp2_enumerate

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--robots", default="10,20", help="fleet sizes, comma-separated")
    p.add_argument(
        "--scenarios",
        default="circle_swap:n={n};random:n_robots={n};packed:n_robots={n}",
        help="scenario specs separated by ';', {n} the fleet size",
    )
    p.add_argument("--episodes", type=int, default=2)
    p.add_argument("--repeats", type=int, default=7, help="timings per batch (median)")
    p.add_argument("--out", default=str(RESULTS / "qp_solvers.json"))
    args = p.parse_args(argv)
    rows = []
    print(
        f"{'scenario':<22} batches  robots/batch  m  enumerate [ms]  quadprog loop [ms]  "
        "(median; total)  max |du|"
    )
    cases = [
        (n, spec.format(n=n))
        for n in (int(x) for x in args.robots.split(","))
        for spec in args.scenarios.split(";")
    ]
    for n, scenario in cases:
        calls = record(scenario, args.episodes)
        ours, loop, diff, agree = [], [], 0.0, True
        for target, a, c, w in calls:  # interleaved: load affects both sides alike
            ours.append(_median_ms(solve_qp2_enumerate, (target, a, c, w), args.repeats))
            loop.append(_median_ms(solve_qp2, (target, a, c, w), args.repeats))
            u1, ok1 = solve_qp2_enumerate(target, a, c, w)
            u2, ok2 = solve_qp2(target, a, c, w)
            agree &= bool(np.array_equal(ok1, ok2))
            both = ok1 & ok2
            if both.any():
                diff = max(diff, float(np.abs(u1[both] - u2[both]).max()))
        m = int(np.median([a.shape[1] for _, a, _, _ in calls]))
        row = {
            "scenario": scenario,
            "robots": n,
            "batches": len(calls),
            "median_constraints": m,
            "enumerate_ms": float(np.median(ours)),
            "quadprog_loop_ms": float(np.median(loop)),
            "enumerate_total_ms": float(np.sum(ours)),
            "quadprog_loop_total_ms": float(np.sum(loop)),
            "median_batch": int(np.median([len(t) for t, _, _, _ in calls])),
            "max_abs_difference": diff,
            "feasibility_agrees": agree,
        }
        rows.append(row)
        print(
            f"{scenario:<22} {len(calls):>7}  {row['median_batch']:>12}  {m:>2}  "
            f"{row['enumerate_ms']:.3f}; {row['enumerate_total_ms']:.0f}  "
            f"{row['quadprog_loop_ms']:.3f}; {row['quadprog_loop_total_ms']:.0f}  {diff:.1e}"
            + ("" if agree else "  (feasibility differs)")
        )
    out = {
        "benchmark": "qp_solvers",
        "command": "python benchmarks/qp_solvers.py " + " ".join(argv or sys.argv[1:]),
        "date_utc": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M"),
        "machine": f"{platform.machine()} {platform.processor()}".strip(),
        "python": platform.python_version(),
        "rows": rows,
    }
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
