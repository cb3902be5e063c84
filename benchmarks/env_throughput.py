"""Environment throughput: ParallelEnv steps per second, and PettingZoo MPE2 for scale.

What is timed: ``env.step`` of :func:`zonoenv.parallel_env` with random in-bounds
actions (drawn in bulk beforehand, so sampling is not timed), full observations
(lidar on), no rendering, and the resets of every episode that ends within the
time budget. Scenarios: ``paper`` (3 robots) and ``random_scenario`` with 10 and
100 robots. The table also shows the mean number of live robots per step
(random actions end episodes early by collisions). Each case also records
``cpu_share``, the process's CPU time over wall time, which flags runs where
other processes took the CPU; contention for shared cores and caches does not
show there, so compare with the MPE2 figures of the same run.

If ``mpe2`` is importable, PettingZoo MPE2 ``simple_spread`` (3 and 10 agents,
continuous actions) is timed the same way and the ratio printed. ``mpe2`` pulls
``pygame-ce``, which clashes with ``pygame`` in the main venv, so run the
comparison from a separate venv::

    python3 -m venv /tmp/mpe_venv
    /tmp/mpe_venv/bin/pip install mpe2 numpy gymnasium pettingzoo shapely networkx 'pymunk>=7,<8'
    /tmp/mpe_venv/bin/pip install --no-deps -e .
    /tmp/mpe_venv/bin/python benchmarks/env_throughput.py

Usage: ``python benchmarks/env_throughput.py [--seconds 5] [--out PATH]``. Writes
JSON to ``benchmarks/results/env_throughput.json`` by default.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Callable
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

import zonoenv

TARGETS = {"paper": 15_000, "random_10": 5_000, "random_100": 500}  # [steps/s] on 2 cores


def _time_env(make: Callable[[], object], seconds: float, seed: int = 0) -> dict:
    """Step ``make()``'s ParallelEnv with random in-bounds actions for ``seconds``."""
    env = make()
    agents = list(env.possible_agents)
    lows = np.array([env.action_space(a).low for a in agents], dtype=np.float32)
    highs = np.array([env.action_space(a).high for a in agents], dtype=np.float32)
    rng = np.random.default_rng(seed)
    block = 4096
    actions = rng.uniform(lows, highs, size=(block, len(agents), lows.shape[1])).astype(np.float32)
    index = {a: i for i, a in enumerate(agents)}
    env.reset(seed=seed)
    steps = episodes = live_sum = 0
    k = 0
    cpu_start = time.process_time()
    start = time.perf_counter()
    deadline = start + seconds
    while True:
        if not env.agents:
            env.reset()
            episodes += 1
            if time.perf_counter() > deadline:
                break
        row = actions[k % block]
        live = env.agents
        env.step({a: row[index[a]] for a in live})
        live_sum += len(live)
        steps += 1
        k += 1
        if steps % 64 == 0 and time.perf_counter() > deadline:
            break
    elapsed = time.perf_counter() - start
    cpu = time.process_time() - cpu_start
    env.close()
    return {
        "steps": steps,
        "episodes": episodes,
        "seconds": elapsed,
        "steps_per_s": steps / elapsed,
        "mean_live_agents": live_sum / max(steps, 1),
        "cpu_share": cpu / elapsed,  # < 1: other processes took the CPU
    }


def _zonoenv_cases() -> dict[str, Callable[[], object]]:
    return {
        "paper": lambda: zonoenv.parallel_env("paper"),
        "random_10": lambda: zonoenv.parallel_env(zonoenv.random_scenario(10, 8, seed=0)),
        "random_100": lambda: zonoenv.parallel_env(zonoenv.random_scenario(100, 20, seed=0)),
    }


def _mpe_cases() -> dict[str, Callable[[], object]]:
    try:
        from mpe2 import simple_spread_v3
    except ImportError:
        return {}
    return {
        f"mpe2_simple_spread_{n}": (
            lambda n=n: simple_spread_v3.parallel_env(N=n, continuous_actions=True, max_cycles=25)
        )
        for n in (3, 10)
    }


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark, print the table, write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="time budget per case [s]")
    parser.add_argument(
        "--out",
        type=Path,
        default=Path(__file__).parent / "results" / "env_throughput.json",
        help="JSON output path",
    )
    args = parser.parse_args(argv)
    results: dict[str, dict] = {}
    load_before = os.getloadavg()
    for name, make in {**_zonoenv_cases(), **_mpe_cases()}.items():
        results[name] = _time_env(make, args.seconds)
        r = results[name]
        print(
            f"  {name:<24} {r['steps_per_s']:>10,.0f} steps/s  "
            f"({r['steps']} steps, {r['episodes']} episodes)",
            flush=True,
        )
    print()
    print(f"{'case':<24} {'steps/s':>10} {'target':>8} {'live/step':>10} {'vs MPE2':>8} {'cpu':>5}")
    pairs = {"paper": "mpe2_simple_spread_3", "random_10": "mpe2_simple_spread_10"}
    for name, r in results.items():
        target = TARGETS.get(name)
        ratio = ""
        if name in pairs and pairs[name] in results:
            ratio = f"{r['steps_per_s'] / results[pairs[name]]['steps_per_s']:.1f}x"
            r["ratio_vs_mpe2"] = r["steps_per_s"] / results[pairs[name]]["steps_per_s"]
        print(
            f"{name:<24} {r['steps_per_s']:>10,.0f} {target or '':>8} "
            f"{r['mean_live_agents']:>10.1f} {ratio:>8} {r['cpu_share']:>5.0%}"
        )
    record = {
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": {
            "platform": platform.platform(),
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
            "numpy": np.__version__,
            "load_average_1_5_15min_before": [round(v, 2) for v in load_before],
            "load_average_1_5_15min_after": [round(v, 2) for v in os.getloadavg()],
        },
        "seconds_per_case": args.seconds,
        "targets_steps_per_s": TARGETS,
        "results": results,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=2) + "\n")
    print(f"\nload average before/after: {load_before[0]:.2f} / {os.getloadavg()[0]:.2f}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
