"""Sweep throughput of ``zonoenv bench``: episodes/min, process pool at 1 and 2 workers, Ray at 2.

What is timed: :func:`controllers.evaluation.sweep.run_episodes` (what ``zonoenv
bench`` does before it writes the report): starting the pool or the local Ray,
running every episode, storing each record, stopping the workers. Each timed
run writes to a fresh output folder, so it runs every episode.

The sweep: the README's scenarios and policies (``paper``, ``crossing``,
``corridor_swap``, ``circle_swap:n=8``, ``random:n_robots=10`` x ``abstraction``,
``offline``, ``gotogoal``, ``cbf``, ``ppo``) with ``--episodes`` each (default 20,
the README sweep; every random episode is a new layout). Policies that do not
import are left out and named in the output.

The controller cache: a first, untimed-for-the-ratio run at 2 workers fills a
private cache folder (``ZONOENV_CACHE``) with the offline controllers of every
layout (its time is reported as the cold run); the timed runs then all start
from the same warm cache, as a rerun of the README command does. Parallel
efficiency is ``throughput(2) / (2 throughput(1))`` (target >= 0.8).

Usage: ``python benchmarks/bench_throughput.py [--episodes 20] [--skip-ray] [--cache DIR]
[--keep] [--out PATH]`` (``--cache``: reuse a controller cache folder, for a warm first run;
``--keep``: keep the temporary work folder with every run's episode files).
Writes JSON to ``benchmarks/results/bench_throughput.json`` by default.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from dataclasses import replace
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from controllers.evaluation import BenchError, SweepConfig
from controllers.evaluation.cli import DEFAULT_SCENARIOS
from controllers.evaluation.config import split_names
from controllers.evaluation.metrics import TIMING_COLUMNS
from controllers.evaluation.policies import POLICIES, policy_factory
from controllers.evaluation.store import EpisodeStore
from controllers.evaluation.sweep import run_episodes
from controllers.evaluation.tables import episode_rows
from zonoenv.fileio import atomic_write

TARGET_EFFICIENCY = 0.8


def _available(policies: tuple[str, ...]) -> tuple[tuple[str, ...], dict[str, str]]:
    ok, missing = [], {}
    for name in policies:
        try:
            policy_factory(name)
            ok.append(name)
        except BenchError as err:
            missing[name] = str(err)
    return tuple(ok), missing


def _timed(config: SweepConfig, out: Path) -> dict:
    load_before = os.getloadavg()[0]
    computed, seconds = run_episodes(config, out, progress=True)
    records = EpisodeStore(out).load(config.specs())
    return {
        "backend": config.backend,
        "workers": config.workers,
        "episodes": computed,
        "errors": sum(r.get("status") != "ok" for r in records),
        "seconds": seconds,
        "episodes_per_min": 60.0 * computed / seconds,
        "episode_seconds_sum": float(
            sum((r.get("timing") or {}).get("episode_s") or 0.0 for r in records)
        ),
        "load_avg_1min_before": load_before,
        "load_avg_1min_after": os.getloadavg()[0],
    }


def _rows(config: SweepConfig, out: Path) -> list[dict]:
    rows = episode_rows(EpisodeStore(out).load(config.specs()))
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark, print the table, write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", default=DEFAULT_SCENARIOS, help="comma-separated labels")
    parser.add_argument("--policies", default=",".join(POLICIES), help="comma-separated names")
    parser.add_argument("--episodes", type=int, default=20, help="episodes per scenario and policy")
    parser.add_argument("--seed", type=int, default=0, help="sweep seed")
    parser.add_argument("--skip-ray", action="store_true", help="do not time the Ray backend")
    parser.add_argument(
        "--cache", type=Path, default=None, help="controller cache folder (default: a fresh one)"
    )
    parser.add_argument("--keep", action="store_true", help="keep the work folder (episode files)")
    parser.add_argument(
        "--out",
        type=Path,
        default=Path(__file__).parent / "results" / "bench_throughput.json",
        help="JSON output path",
    )
    args = parser.parse_args(argv)
    policies, missing = _available(split_names(args.policies))
    for name, why in missing.items():
        print(f"left out {name}: {why}")
    base = SweepConfig(
        scenarios=split_names(args.scenarios),
        policies=policies,
        episodes=args.episodes,
        seed=args.seed,
        trajectories=0,
    )
    base.validate()
    work = Path(tempfile.mkdtemp(prefix="zonoenv_bench_throughput_"))
    os.environ["ZONOENV_CACHE"] = str(args.cache or work / "cache")
    n = len(base.specs())
    print(
        f"sweep: {len(base.scenarios)} scenarios x {len(policies)} policies x {args.episodes} = {n}"
    )
    print(f"work folder: {work}")

    runs = {}
    plan = [
        ("cold cache, process, 2 workers", replace(base, backend="process", workers=2)),
        ("process, 1 worker", replace(base, backend="process", workers=1)),
        ("process, 2 workers", replace(base, backend="process", workers=2)),
    ]
    if not args.skip_ray:
        plan.append(("ray, 2 CPUs", replace(base, backend="ray", workers=2)))
    for k, (label, config) in enumerate(plan):
        print(f"\n== {label}", flush=True)
        runs[label] = _timed(config, work / f"run{k}")
        runs[label]["out"] = str(work / f"run{k}")
        r = runs[label]
        print(f"   {r['episodes_per_min']:.1f} episodes/min ({r['seconds']:.1f} s)", flush=True)

    reference = _rows(base, Path(runs["process, 1 worker"]["out"]))
    for r in runs.values():
        r["same_rows_as_1_worker"] = _rows(base, Path(r["out"])) == reference
    one = runs["process, 1 worker"]["episodes_per_min"]
    for r in runs.values():
        r["efficiency_vs_1_worker"] = r["episodes_per_min"] / (r["workers"] * one)

    print()
    print(f"{'run':<32} {'episodes/min':>12} {'seconds':>8} {'efficiency':>10} {'same rows':>9}")
    for label, r in runs.items():
        print(
            f"{label:<32} {r['episodes_per_min']:>12.1f} {r['seconds']:>8.1f} "
            f"{r['efficiency_vs_1_worker']:>10.2f} {r['same_rows_as_1_worker']!s:>9}"
        )
    efficiency = runs["process, 2 workers"]["efficiency_vs_1_worker"]
    verdict = "meets" if efficiency >= TARGET_EFFICIENCY else "misses"
    print(
        f"\nparallel efficiency at 2 workers: {efficiency:.2f} ({verdict} >= {TARGET_EFFICIENCY})"
    )
    record = {
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": {
            "platform": platform.platform(),
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
            "numpy": np.__version__,
        },
        "sweep": {
            "scenarios": list(base.scenarios),
            "policies": list(policies),
            "left_out": missing,
            "episodes_per_scenario_and_policy": args.episodes,
            "episodes": n,
            "seed": args.seed,
        },
        "target_efficiency": TARGET_EFFICIENCY,
        "efficiency_2_workers": efficiency,
        "runs": runs,
        "command": " ".join([Path(sys.argv[0]).as_posix(), *sys.argv[1:]]),
    }
    if not args.keep:
        for r in runs.values():
            r.pop("out")
    atomic_write(args.out, json.dumps(record, indent=2) + "\n")
    print(f"wrote {args.out}")
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    start = time.perf_counter()
    code = main()
    print(f"total {time.perf_counter() - start:.0f} s")
    raise SystemExit(code)
