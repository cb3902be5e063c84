"""What the graph layer's re-planning costs per episode (issue 9: "re-planning inside act").

Robots that re-route, take refuge or plan around parked robots synthesise new local
controllers inside ``act``; a robot sheltering with no way home used to ask for the
same failing plan every step. For each episode (bench label and episode seed, the
issue's start noise 0.02 m / 0.02 m / 0.02 rad and start-time jitter 0.5 s) this runs
the abstraction controller once to warm the controller cache, then again, timed:
CPU seconds of the whole of ``act``, of the arrival layer (``ArrivalLayer.decide``, its
re-plans included),
the number of :meth:`OfflinePlanner.plan` calls and how many of them searched and
synthesised (not served from the plan caches), and the slowest fleet step [s] (wall).
Prints a table and writes benchmarks/results/replan_cost.json.

Usage::

    python benchmarks/replan_cost.py [--episodes corridor:n_robots=20@1408596829,...]

Run it against another checkout (``PYTHONPATH=/path/to/checkout``) to compare.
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

from zonoenv.fileio import atomic_write

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
# a stranded robot (corridor, 19/20 arrive) and a doorway map with parked robots
EPISODES = ("corridor:n_robots=20@1408596829", "doorways:n_robots=10@53535937")


def _timed(obj, name: str, into: list) -> None:
    """Wrap the method ``obj.name`` to add its CPU seconds to ``into[0]`` (and count)."""
    real = getattr(obj, name)

    def wrapper(*args, **kwargs):
        t = time.process_time()
        try:
            return real(*args, **kwargs)
        finally:
            into[0] += time.process_time() - t
            into[1] += 1

    setattr(obj, name, wrapper)


def run(label: str, seed: int) -> dict:
    """One episode, timed (after a warm-up run of the same episode)."""
    import controllers.abstraction.planner as planner_module
    import zonoenv
    from controllers.arrival.layer import ArrivalLayer
    from controllers.evaluation.episodes import resolve_scenario
    from controllers.evaluation.runner import rollout
    from controllers.policies.abstraction import AbstractionController

    scenario = resolve_scenario(label, seed)
    env = zonoenv.parallel_env(
        scenario, start_noise=[0.02, 0.02, 0.02], start_time_jitter=0.5,
        terminate_on_collision=False,
    )  # fmt: skip
    rollout(env, AbstractionController(progress=False), seed)  # fills the controller cache
    act, resolver, plans, searched = [0.0, 0], [0.0, 0], [0.0, 0], [0.0, 0]
    policy = AbstractionController(progress=False)
    _timed(policy, "act", act)
    real_update = ArrivalLayer.decide
    real_plan = planner_module.OfflinePlanner.plan
    real_route = planner_module.OfflinePlanner.plan_route

    def update(self, *args, **kwargs):
        t = time.process_time()
        try:
            return real_update(self, *args, **kwargs)
        finally:
            resolver[0] += time.process_time() - t
            resolver[1] += 1

    def plan(self, *args, **kwargs):
        plans[1] += 1
        return real_plan(self, *args, **kwargs)

    def plan_route(self, *args, **kwargs):
        searched[1] += 1
        return real_route(self, *args, **kwargs)

    ArrivalLayer.decide = update
    planner_module.OfflinePlanner.plan = plan
    planner_module.OfflinePlanner.plan_route = plan_route
    try:
        trace, _ = rollout(env, policy, seed)
    finally:
        ArrivalLayer.decide = real_update
        planner_module.OfflinePlanner.plan = real_plan
        planner_module.OfflinePlanner.plan_route = real_route
    arrived = int((trace.reached_step >= 0).sum())
    return {
        "episode": f"{label}@{seed}",
        "arrived": f"{arrived}/{len(trace.names)}",
        "steps": len(trace.act_seconds),
        "contacts": len(trace.contacts),
        "act_cpu_s": round(act[0], 2),
        "graph_layer_cpu_s": round(resolver[0], 2),
        "plan_calls": plans[1],
        "syntheses_of_routes": searched[1],
        "max_fleet_step_s": round(float(np.max(trace.act_seconds)), 3),
    }


def main() -> int:
    """Run the benchmark; returns the exit status."""
    from controllers.evaluation.runner import limit_threads

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", default=",".join(EPISODES), help="LABEL@SEED,...")
    parser.add_argument("--out", default=str(RESULTS / "replan_cost.json"))
    args = parser.parse_args()
    limit_threads()
    rows = []
    for item in args.episodes.split(","):
        label, _, seed = item.rpartition("@")
        rows.append(run(label, int(seed)))
        print(json.dumps(rows[-1]), flush=True)
    import controllers

    out = {
        "command": "python benchmarks/replan_cost.py " + " ".join(sys.argv[1:]),
        "code": os.path.dirname(controllers.__file__),
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "machine": (
            f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}"
        ),
        "rows": rows,
    }
    keys = list(rows[0])
    print(" | ".join(keys))
    for r in rows:
        print(" | ".join(str(r[k]) for k in keys))
    atomic_write(args.out, json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
