"""Online latency: the whole-fleet ``act`` of the abstraction controller against CBF's,
and the REG / DET split of its per-robot decisions.

For each scenario the offline stage is built first (and cached), then ``--episodes``
episodes are run with the abstraction controller and with CBF on the same episode
seeds, the two interleaved episode by episode (so that the load of a shared machine
falls on both alike). Every call of ``act`` is timed as a whole, wall time
(``perf_counter``) and CPU time of the calling thread (``thread_time``): for the
abstraction controller that is everything it does in a step (predictions, messages,
detection, the local searches, the arrival layer and its re-plans), not only REG/DET.
Per scenario it reports, for both policies, the median, p99 and max of the fleet's
``act`` and the median per robot-step (``act`` over the live robots of that step), and
the ratio of the two medians per robot-step.

Targets (issue 20, on ``circle_swap:n=16``): the abstraction controller's ``act`` CPU
max below tau / 2 (150 ms at tau = 0.3 s) and its median per robot-step at most 5x CBF's.
The REG / DET table is the per-robot decision split of the policy's own log (REG: a
step without search; DET: a step with a search, the complete fallback included).
Prints the tables and writes benchmarks/results/online_latency.json (or ``--out``).

Usage::

    python benchmarks/online_latency.py [--episodes 3] [--scenarios circle_swap:n=16]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
SCENARIOS = ("paper", "crossing", "circle_swap:n=8", "circle_swap:n=16")
ENV_OPTIONS: dict[str, Any] = {"start_noise": (0.02, 0.02, 0.02), "start_time_jitter": 0.5}


class Timed:
    """A policy wrapper that times every ``act``: wall [s], thread CPU [s], live robots."""

    def __init__(self, policy: Any):
        self.policy = policy
        self.wall: list[float] = []
        self.cpu: list[float] = []
        self.live: list[int] = []

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Reset the wrapped policy (not timed)."""
        self.policy.reset(env, seed=seed)

    def act(self, observations: dict, infos: dict) -> dict:
        """The wrapped policy's ``act``, timed."""
        w0, c0 = time.perf_counter(), time.thread_time()
        out = self.policy.act(observations, infos)
        self.cpu.append(time.thread_time() - c0)
        self.wall.append(time.perf_counter() - w0)
        self.live.append(len(observations))
        return out


def _fleet_row(t: Timed) -> dict[str, float]:
    """Medians, p99 and max [ms] of one policy's ``act`` and its median per robot-step."""
    wall = np.asarray(t.wall) * 1e3
    cpu = np.asarray(t.cpu) * 1e3
    per = cpu / np.maximum(np.asarray(t.live), 1)
    return {
        "steps": len(cpu),
        "wall_median_ms": float(np.median(wall)),
        "wall_p99_ms": float(np.percentile(wall, 99)),
        "wall_max_ms": float(wall.max()),
        "cpu_median_ms": float(np.median(cpu)),
        "cpu_p99_ms": float(np.percentile(cpu, 99)),
        "cpu_max_ms": float(cpu.max()),
        "cpu_per_robot_step_median_ms": float(np.median(per)),
    }


def main() -> int:
    """Run the benchmark; returns the exit status."""
    import zonoenv
    from controllers import AbstractionController, run_episode
    from controllers.baselines import CBFController
    from controllers.coordination.expand import warm_up as search_warm_up

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=3, help="episodes per scenario (seeds 0..)")
    parser.add_argument("--scenarios", default=",".join(SCENARIOS))
    parser.add_argument("--out", default=str(RESULTS / "online_latency.json"))
    args = parser.parse_args()
    rows = []
    for name in args.scenarios.split(","):
        policy = Timed(AbstractionController(progress=False))
        cbf = Timed(CBFController())
        env = zonoenv.parallel_env(name, **ENV_OPTIONS)
        tau = float(env.scenario.tau)
        run_episode(env, policy.policy, seed=0, max_steps=1)  # build / load the offline stage
        search_warm_up(wait=True)  # the search's kernels, compiled beside the first steps
        reg: list[float] = []
        det: list[float] = []
        arrived = [0, 0]
        for ep in range(args.episodes):
            for k, pol in enumerate((policy, cbf)):
                rec = run_episode(env, pol, seed=ep)
                arrived[k] += all(f.get("reached") for f in rec["final"].values())
            reg.extend(policy.policy.log.timing("REG"))
            det.extend(policy.policy.log.timing("DET"))
        r, d = np.asarray(reg) * 1e3, np.asarray(det) * 1e3
        mine, theirs = _fleet_row(policy), _fleet_row(cbf)
        ratio = mine["cpu_per_robot_step_median_ms"] / max(
            theirs["cpu_per_robot_step_median_ms"], 1e-12
        )
        rows.append(
            {
                "scenario": name,
                "episodes": args.episodes,
                "tau_ms": tau * 1e3,
                "abstraction": mine,
                "cbf": theirs,
                "per_robot_step_ratio": float(ratio),
                "all_arrived": {"abstraction": arrived[0], "cbf": arrived[1]},
                "reg_n": len(r),
                "reg_median_ms": float(np.median(r)) if len(r) else None,
                "reg_p99_ms": float(np.percentile(r, 99)) if len(r) else None,
                "det_n": len(d),
                "det_median_ms": float(np.median(d)) if len(d) else None,
                "det_p99_ms": float(np.percentile(d, 99)) if len(d) else None,
                "det_max_ms": float(d.max()) if len(d) else None,
            }
        )
    _print(rows)
    meta = {
        "machine": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "load_1min": os.getloadavg()[0],
        "python": platform.python_version(),
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "command": " ".join(sys.argv),
        "env_options": {k: list(v) if isinstance(v, tuple) else v for k, v in ENV_OPTIONS.items()},
        "targets": {"cpu_max_below_tau_over_2": True, "per_robot_step_ratio_max": 5.0},
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2))
    print(f"wrote {out}")
    return 0


def _print(rows: list[dict]) -> None:
    print("whole-fleet act, CPU [ms] (per robot-step: median of act / live robots)")
    print(
        f"{'scenario':<17} {'policy':<12} {'steps':>6} {'median':>8} {'p99':>8} {'max':>8} "
        f"{'wall max':>9} {'per robot':>10} {'ratio':>6} {'arrived':>8}"
    )
    for row in rows:
        for pol in ("abstraction", "cbf"):
            f = row[pol]
            ratio = f"{row['per_robot_step_ratio']:>6.2f}" if pol == "abstraction" else " " * 6
            print(
                f"{row['scenario']:<17} {pol:<12} {f['steps']:>6} {f['cpu_median_ms']:>8.3f} "
                f"{f['cpu_p99_ms']:>8.2f} {f['cpu_max_ms']:>8.2f} {f['wall_max_ms']:>9.2f} "
                f"{f['cpu_per_robot_step_median_ms']:>10.4f} {ratio} "
                f"{row['all_arrived'][pol]:>4}/{row['episodes']}"
            )
    print("\nper-robot decisions of the abstraction controller, wall [ms]")
    head = f"{'scenario':<17} {'REG n':>7} {'median':>8} {'p99':>7}"
    print(f"{head}   {'DET n':>6} {'p99':>7} {'max':>7}")
    for row in rows:
        det = (
            f"{row['det_n']:>6} {row['det_p99_ms']:>7.2f} {row['det_max_ms']:>7.2f}"
            if row["det_n"]
            else f"{0:>6} {'-':>7} {'-':>7}"
        )
        print(
            f"{row['scenario']:<17} {row['reg_n']:>7} {row['reg_median_ms']:>8.3f} "
            f"{row['reg_p99_ms']:>7.2f}   {det}"
        )


if __name__ == "__main__":
    sys.exit(main())
