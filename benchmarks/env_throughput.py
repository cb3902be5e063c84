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

The batched vector env (:func:`zonoenv.vector_env`) is timed on one core at
``num_envs`` = 1, 64, 1024 (each case a subprocess pinned to one CPU with
``NUMBA_NUM_THREADS=1``; random in-bounds actions, next-step autoresets
included), with its resident memory (RSS growth over the process before the
env was made). ``robot_steps_per_s`` counts every robot slot of every copy per
step (VMAS's convention: agents x envs); ``live_robot_steps_per_s`` only the
robots still live (random actions end many episodes early by collisions).
VMAS ``navigation`` (3 agents, ``num_envs`` = 64 and 1024, one torch thread,
CPU; from this interpreter when it has vmas, else ``/tmp/vmas_venv``) and MPE2
``simple_spread`` (3 agents, its own venv: mpe2's ``pygame-ce`` clashes with
``pygame``) are timed in the same run when present; ``--vmas-python`` /
``--mpe-python`` name other interpreters. The table ends with live robot-steps/s
over VMAS's at the same ``num_envs`` (issue 21's targets: 4x on ``paper`` and 3x
on ``random:n_robots=10`` at 1024). ``--repeats R`` interleaves R rounds of all
batched cases and keeps each case's median; ``--big-only`` runs num_envs=1024 only.

Usage: ``python benchmarks/env_throughput.py [--seconds 5] [--out PATH] [--skip-parallel]
[--repeats 3] [--big-only]``.
Writes JSON to ``benchmarks/results/env_throughput.json`` by default.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

import zonoenv

sys.path.insert(0, str(Path(__file__).resolve().parent))
from throughput_workers import MPE_WORKER, VMAS_WORKER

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


# ---------------------------------------------------------------------- batched envs, one core

VECTOR_CASES = [
    ("paper", 1),
    ("paper", 64),
    ("paper", 1024),
    ("random:n_robots=10", 64),
    ("random:n_robots=10", 1024),
]
VMAS_CASES = [64, 1024]
TARGET_VECTOR = 250_000  # [robot-steps/s] paper at num_envs=1024, one core
# issue 21: live robot-steps/s over VMAS navigation (3 agents) at the same num_envs
TARGET_LIVE_VS_VMAS = {("paper", 1024): 4.0, ("random:n_robots=10", 1024): 3.0}


def _vector_worker(scenario: str, num_envs: int, seconds: float) -> dict:
    """Time ``zonoenv.vector_env(scenario, num_envs)`` in this process (random actions)."""

    def rss_mb() -> float:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20

    from zonoenv.vector import vector_env

    warm = vector_env(scenario, 1)  # loads the compiled kernels: not the env's memory
    warm.reset(seed=0)
    mid = 0.5 * (warm.action_space.low + warm.action_space.high)
    warm.step(mid)
    wrng = np.random.default_rng(1)  # random steps until the narrow phase and a reset ran,
    for _ in range(200):  # so that no kernel is loaded (or compiled) in the timed loop
        info = warm.step(wrng.uniform(warm.action_space.low, warm.action_space.high))[4]
        if info["autoreset"].any():
            break
    del warm
    base = rss_mb()
    venv = vector_env(scenario, num_envs)
    venv.reset(seed=0)
    low, high = venv.single_action_space.low, venv.single_action_space.high
    rng = np.random.default_rng(0)
    acts = rng.uniform(low, high, size=(8, num_envs, *low.shape)).astype(np.float32)
    for k in range(3):  # compile / warm up
        venv.step(acts[k])
    steps = live = resets = 0
    cpu0, t0 = time.process_time(), time.perf_counter()
    while True:
        info = venv.step(acts[steps % 8])[4]
        steps += 1
        live += int(np.count_nonzero(info["mask"] & ~info["autoreset"][:, None]))
        resets += int(np.count_nonzero(info["autoreset"]))
        if time.perf_counter() - t0 > seconds:
            break
    dt = time.perf_counter() - t0
    slots = num_envs * venv.max_robots
    return {
        "scenario": scenario,
        "num_envs": num_envs,
        "robots_per_copy": venv.max_robots,
        "calls_per_s": steps / dt,
        "env_steps_per_s": steps * num_envs / dt,
        "robot_steps_per_s": steps * slots / dt,
        "live_robot_steps_per_s": live / dt,
        "autoresets": resets,
        "cpu_share": (time.process_time() - cpu0) / dt,
        "robot_steps_per_cpu_s": steps * slots / (time.process_time() - cpu0),
        "rss_mb": rss_mb() - base,
    }


def _one_core_env() -> dict[str, str]:
    env = {**os.environ, "NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    return env


def _run_pinned(cmd: list[str], timeout: float) -> dict | None:
    """Run ``cmd`` on one CPU (taskset), return the JSON on its last stdout line."""
    cpu = str(min(os.sched_getaffinity(0)))
    try:
        done = subprocess.run(
            ["taskset", "-c", cpu, *cmd],
            capture_output=True,
            text=True,
            timeout=timeout,
            env=_one_core_env(),
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired) as err:
        print(f"  {cmd[0]}: {err}", flush=True)
        return None
    if done.returncode != 0:
        print(f"  failed: {' '.join(cmd[:3])}...: {done.stderr.strip()[-400:]}", flush=True)
        return None
    return json.loads(done.stdout.strip().splitlines()[-1])


def _default_vmas_python() -> str:
    """This interpreter if it has vmas (the main venv does), else ``/tmp/vmas_venv``."""
    import importlib.util

    return sys.executable if importlib.util.find_spec("vmas") else "/tmp/vmas_venv/bin/python"


def _median_case(runs: list[dict]) -> dict:
    """The run with the median live robot-steps/s (robot-steps/s for VMAS), and the spread."""
    key = "live_robot_steps_per_s" if "live_robot_steps_per_s" in runs[0] else "robot_steps_per_s"
    ranked = sorted(runs, key=lambda r: r[key])
    out = dict(ranked[(len(ranked) - 1) // 2])
    out["repeats"] = len(runs)
    out[f"{key}_all"] = [r[key] for r in runs]
    return out


def run_batched(
    seconds: float, vmas_python: str, mpe_python: str, repeats: int = 1, big_only: bool = False
) -> dict[str, dict]:
    """The vector env, VMAS and MPE2, each case in a pinned one-core subprocess.

    With ``repeats`` > 1 every repetition runs all cases in turn (so machine load hits
    both sides alike) and each case keeps its median run. ``big_only``: num_envs=1024.
    """
    me = str(Path(__file__).resolve())
    runs: dict[str, list[dict]] = {}
    have_vmas = Path(vmas_python).exists()
    for rep in range(repeats):
        for scenario, num_envs in VECTOR_CASES:
            if big_only and num_envs != 1024:
                continue
            cmd = [sys.executable, me, "--worker", scenario, str(num_envs), str(seconds)]
            r = _run_pinned(cmd, timeout=120 + 10 * seconds)
            if r is not None:
                runs.setdefault(f"vector_{scenario.split(':')[0]}_{num_envs}", []).append(r)
                print(
                    f"  [{rep}] vector {scenario:<20} num_envs={num_envs:<5} "
                    f"{r['robot_steps_per_s']:>12,.0f} robot-steps/s "
                    f"({r['live_robot_steps_per_s']:,.0f} live), RSS +{r['rss_mb']:.1f} MB",
                    flush=True,
                )
        for num_envs in VMAS_CASES if have_vmas else ():
            if big_only and num_envs != 1024:
                continue
            cmd = [vmas_python, "-c", VMAS_WORKER, str(num_envs), str(seconds)]
            r = _run_pinned(cmd, timeout=300 + 10 * seconds)
            if r is not None:
                runs.setdefault(f"vmas_navigation_{num_envs}", []).append(r)
                print(
                    f"  [{rep}] VMAS navigation        num_envs={num_envs:<5} "
                    f"{r['robot_steps_per_s']:>12,.0f} robot-steps/s, RSS +{r['rss_mb']:.1f} MB",
                    flush=True,
                )
    out = {name: _median_case(rs) for name, rs in runs.items()}
    if Path(mpe_python).exists():
        cmd = [mpe_python, "-c", MPE_WORKER, "3", str(seconds)]
        r = _run_pinned(cmd, timeout=120 + 10 * seconds)
        if r is not None:
            out["mpe2_simple_spread_3_one_core"] = r
            print(f"  MPE2 simple_spread 3   {r['robot_steps_per_s']:>12,.0f} robot-steps/s")
    return out


def live_vs_vmas(batched: dict[str, dict]) -> dict[str, dict]:
    """Live robot-steps/s of each vector case over VMAS navigation's at the same num_envs.

    VMAS steps every agent of every copy (its agents never finish), so all its
    robot-steps are live. Both per wall second and per CPU second of the process.
    """
    out = {}
    for scenario, num_envs in VECTOR_CASES:
        ours = batched.get(f"vector_{scenario.split(':')[0]}_{num_envs}")
        vmas = batched.get(f"vmas_navigation_{num_envs}")
        if not ours or not vmas:
            continue
        live_cpu = ours["live_robot_steps_per_s"] / ours["cpu_share"]
        out[f"{scenario}|{num_envs}"] = {
            "live_robot_steps_per_s": ours["live_robot_steps_per_s"],
            "vmas_robot_steps_per_s": vmas["robot_steps_per_s"],
            "ratio": ours["live_robot_steps_per_s"] / vmas["robot_steps_per_s"],
            "ratio_per_cpu_s": live_cpu / vmas["robot_steps_per_cpu_s"],
            "target": TARGET_LIVE_VS_VMAS.get((scenario, num_envs)),
        }
    return out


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
    parser.add_argument("--skip-parallel", action="store_true", help="time only the batched envs")
    parser.add_argument("--vmas-python", default=_default_vmas_python())
    parser.add_argument("--repeats", type=int, default=1, help="interleaved batched runs")
    parser.add_argument("--big-only", action="store_true", help="batched: num_envs=1024 only")
    parser.add_argument("--mpe-python", default="/tmp/mpe_venv/bin/python")
    parser.add_argument("--worker", nargs=3, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:  # one batched case, run by run_batched in a pinned subprocess
        scenario, num_envs, seconds = args.worker
        print(json.dumps(_vector_worker(scenario, int(num_envs), float(seconds))))
        return 0
    results: dict[str, dict] = {}
    load_before = os.getloadavg()
    cases = {} if args.skip_parallel else {**_zonoenv_cases(), **_mpe_cases()}
    for name, make in cases.items():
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
    print("\nbatched, one core each (taskset, NUMBA_NUM_THREADS=1, one torch thread):")
    batched = run_batched(
        args.seconds, args.vmas_python, args.mpe_python, args.repeats, args.big_only
    )
    ratios = live_vs_vmas(batched)
    _print_batched(batched, ratios)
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
        "batched_one_core": batched,
        "target_vector_paper_1024_robot_steps_per_s": TARGET_VECTOR,
        "live_vs_vmas_same_num_envs": ratios,
        "command": " ".join(["benchmarks/env_throughput.py", *(argv or sys.argv[1:])]),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=2) + "\n")
    print(f"\nload average before/after: {load_before[0]:.2f} / {os.getloadavg()[0]:.2f}")
    print(f"wrote {args.out}")
    return 0


def _print_batched(batched: dict[str, dict], ratios: dict[str, dict]) -> None:
    print(
        f"\n{'batched case':<28} {'robot-steps/s':>14} {'live':>12} {'RSS MB':>8} {'cpu':>5} "
        f"{'per CPU-s':>12}"
    )
    for name, r in batched.items():
        live = r.get("live_robot_steps_per_s")
        live_s = f"{live:>12,.0f}" if live is not None else f"{'':>12}"
        rss = r.get("rss_mb")
        rss_s = f"{rss:>8.1f}" if rss is not None else f"{'':>8}"
        print(
            f"{name:<28} {r['robot_steps_per_s']:>14,.0f} {live_s} {rss_s} {r['cpu_share']:>5.0%} "
            f"{r['robot_steps_per_cpu_s']:>12,.0f}"
        )
    print("\nlive robot-steps/s over VMAS navigation at the same num_envs (per wall s, per CPU s):")
    for key, q in ratios.items():
        target = f"  target >= {q['target']:.0f}x" if q["target"] else ""
        print(f"  {key:<26} {q['ratio']:5.2f}x  {q['ratio_per_cpu_s']:5.2f}x{target}")


if __name__ == "__main__":
    raise SystemExit(main())
