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
CPU) and MPE2 ``simple_spread`` (3 agents) are timed in the same run, each in
its own venv (mpe2's ``pygame-ce`` clashes with ``pygame``), when present::

    python3 -m venv /tmp/vmas_venv && /tmp/vmas_venv/bin/pip install vmas torch==2.13.0
    python3 -m venv /tmp/mpe_venv && /tmp/mpe_venv/bin/pip install mpe2

(``--vmas-python`` / ``--mpe-python`` name other interpreters.)

Usage: ``python benchmarks/env_throughput.py [--seconds 5] [--out PATH] [--skip-parallel]``.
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

VECTOR_CASES = [("paper", 1), ("paper", 64), ("paper", 1024), ("random:n_robots=10", 64)]
VMAS_CASES = [64, 1024]
TARGET_VECTOR = 250_000  # [robot-steps/s] paper at num_envs=1024, one core

_RSS = """
def rss_mb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
"""

VMAS_WORKER = (
    "import json, os, sys, time\n"
    + _RSS
    + """
import torch
torch.set_num_threads(1)
import vmas
num_envs, seconds = int(sys.argv[1]), float(sys.argv[2])
base = rss_mb()
env = vmas.make_env("navigation", num_envs=num_envs, device="cpu", continuous_actions=True,
                    n_agents=3, max_steps=100, seed=0)
env.reset()
g = torch.Generator().manual_seed(0)
acts = [torch.rand((8, num_envs, 2), generator=g) * 2 - 1 for _ in env.agents]
steps = 0
cpu0, t0 = time.process_time(), time.perf_counter()
while True:
    _, _, dones, _ = env.step([a[steps % 8] for a in acts])
    steps += 1
    if dones.all():  # navigation's episodes end together at max_steps with random actions
        env.reset()
    elif dones.any():
        for i in torch.nonzero(dones).flatten().tolist():
            env.reset_at(i)
    if steps % 16 == 0 and time.perf_counter() - t0 > seconds:
        break
dt = time.perf_counter() - t0
n = len(env.agents)
print(json.dumps({"num_envs": num_envs, "agents": n, "env_steps_per_s": steps * num_envs / dt,
    "robot_steps_per_s": steps * num_envs * n / dt, "calls_per_s": steps / dt,
    "cpu_share": (time.process_time() - cpu0) / dt,
    "robot_steps_per_cpu_s": steps * num_envs * n / (time.process_time() - cpu0),
    "rss_mb": rss_mb() - base,
    "vmas": vmas.__version__, "torch": torch.__version__}))
"""
)

MPE_WORKER = (
    "import json, os, sys, time\n"
    + _RSS
    + """
import numpy as np
try:
    from mpe2 import simple_spread_v4 as spread
except ImportError:
    from mpe2 import simple_spread_v3 as spread
n_agents, seconds = int(sys.argv[1]), float(sys.argv[2])
env = spread.parallel_env(N=n_agents, continuous_actions=True, max_cycles=25)
env.reset(seed=0)
agents = list(env.possible_agents)
low = np.array([env.action_space(a).low for a in agents], dtype=np.float32)
high = np.array([env.action_space(a).high for a in agents], dtype=np.float32)
block = np.random.default_rng(0).uniform(low, high, (4096, *low.shape)).astype(np.float32)
steps = live = 0
cpu0, t0 = time.process_time(), time.perf_counter()
while True:
    if not env.agents:
        env.reset()
    row = block[steps % 4096]
    acts = {a: row[i] for i, a in enumerate(agents) if a in env.agents}
    live += len(acts)
    env.step(acts)
    steps += 1
    if steps % 64 == 0 and time.perf_counter() - t0 > seconds:
        break
dt = time.perf_counter() - t0
print(json.dumps({"agents": n_agents, "env": spread.__name__, "env_steps_per_s": steps / dt,
    "robot_steps_per_s": live / dt, "cpu_share": (time.process_time() - cpu0) / dt,
    "robot_steps_per_cpu_s": live / (time.process_time() - cpu0)}))
"""
)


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


def run_batched(seconds: float, vmas_python: str, mpe_python: str) -> dict[str, dict]:
    """The vector env, VMAS and MPE2, each case in a pinned one-core subprocess."""
    out: dict[str, dict] = {}
    me = str(Path(__file__).resolve())
    for scenario, num_envs in VECTOR_CASES:
        cmd = [sys.executable, me, "--worker", scenario, str(num_envs), str(seconds)]
        r = _run_pinned(cmd, timeout=120 + 10 * seconds)
        if r is not None:
            out[f"vector_{scenario.split(':')[0]}_{num_envs}"] = r
            print(
                f"  vector {scenario:<20} num_envs={num_envs:<5} "
                f"{r['robot_steps_per_s']:>12,.0f} robot-steps/s "
                f"({r['live_robot_steps_per_s']:,.0f} live), RSS +{r['rss_mb']:.1f} MB",
                flush=True,
            )
    if Path(vmas_python).exists():
        for num_envs in VMAS_CASES:
            cmd = [vmas_python, "-c", VMAS_WORKER, str(num_envs), str(seconds)]
            r = _run_pinned(cmd, timeout=300 + 10 * seconds)
            if r is not None:
                out[f"vmas_navigation_{num_envs}"] = r
                print(
                    f"  VMAS navigation        num_envs={num_envs:<5} "
                    f"{r['robot_steps_per_s']:>12,.0f} robot-steps/s, RSS +{r['rss_mb']:.1f} MB",
                    flush=True,
                )
    if Path(mpe_python).exists():
        cmd = [mpe_python, "-c", MPE_WORKER, "3", str(seconds)]
        r = _run_pinned(cmd, timeout=120 + 10 * seconds)
        if r is not None:
            out["mpe2_simple_spread_3_one_core"] = r
            print(f"  MPE2 simple_spread 3   {r['robot_steps_per_s']:>12,.0f} robot-steps/s")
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
    parser.add_argument("--vmas-python", default="/tmp/vmas_venv/bin/python")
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
    batched = run_batched(args.seconds, args.vmas_python, args.mpe_python)
    _print_batched(batched)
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
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=2) + "\n")
    print(f"\nload average before/after: {load_before[0]:.2f} / {os.getloadavg()[0]:.2f}")
    print(f"wrote {args.out}")
    return 0


def _print_batched(batched: dict[str, dict]) -> None:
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
    best = batched.get("vector_paper_1024")
    vmas = batched.get("vmas_navigation_64")
    if best and vmas:
        ratio = best["robot_steps_per_s"] / vmas["robot_steps_per_s"]
        print(f"vector paper 1024 / VMAS navigation 64: {ratio:.1f}x")
        best["ratio_vs_vmas_64"] = ratio


if __name__ == "__main__":
    raise SystemExit(main())
