"""Synthesis benchmark: the reference unicycle problem at 1, 2 and 3 m square against SCOTS v0.2.

Cases (the problem of tests/data/reference/README.md, scaled to ``s x s`` m with
the obstacle and target boxes at the same relative positions):

* ``synth_1x1``, ``synth_2x2``, ``synth_3x3``: per case and repetition,
  (1) SCOTS v0.2 on the same problem when ``--scots DIR`` is given (its own
  abstraction + synthesis time, and its process), then (2) ours in a fresh
  interpreter: ``synthesize`` once (the first call, which loads the compiled
  kernels from numba's cache) and then warm (the median of three calls), and
  (3) the whole ``zonoenv synth`` process. The repetitions interleave the
  two tools, so that machine load hits both; the table gives medians. With
  SCOTS the value functions are compared cell for cell.
* ``paper_offline``: the whole offline stage of ``paper`` (covering, graph, all
  local controllers of the three robots) from a cold controller cache.
* ``global_paper`` (``--global``): one controller for the whole 16 x 10 m
  workspace at the paper's grid (8.1 million cells x 341 inputs).

SCOTS is not shipped. ``--scots DIR`` names a checkout of SCOTS v0.2 (the
folder with ``src/UniformGrid.hh``); ``benchmarks/scots/unicycle_reach.cc`` is
compiled against it with ``g++ -O3 -DNDEBUG``. Without it the table quotes the
figures recorded on this machine kind (the issue's: 4.54 s, 28.9 s, 108 s).

Usage::

    python benchmarks/synthesis.py --scots ~/SCOTSv0.2 --repeats 3 --global
    python benchmarks/synthesis.py --sizes "" --global --skip-paper --out /tmp/global.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
DRIVER = ROOT / "benchmarks" / "scots" / "unicycle_reach.cc"
SIZES = {"synth_1x1": 1.0, "synth_2x2": 2.0, "synth_3x3": 3.0}
# SCOTS v0.2 seconds (abstraction + synthesis) recorded on this machine kind (issue 21)
SCOTS_RECORDED = {"synth_1x1": 4.54, "synth_2x2": 28.9, "synth_3x3": 108.0}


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


_OURS = """
import sys, time
import numpy as np
from controllers.abstraction.problem import load_problem, synthesize
problem = load_problem(sys.argv[1])
t = time.perf_counter(); ctrl = synthesize(problem, progress=False)
print("FIRST", time.perf_counter() - t)
warm = []
for _ in range(3):
    t = time.perf_counter(); ctrl = synthesize(problem, progress=False)
    warm.append(time.perf_counter() - t)
print("WARM", sorted(warm)[1])
np.save(sys.argv[2], ctrl.value_tyx)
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
s = zonoenv.load("paper")
t = time.perf_counter()
g = state_grid((0, 0, -math.pi), (16, 10, math.pi), (0.05, 0.05, 0.05))
posts = unicycle_posts(g, input_grid((0, -1.5), (1, 1.5), (0.1, 0.1)), 0.3, exact_rest=True)
r = s.robots[0]
avoid = avoid_mask(g, s.obstacle_union, s.workspace, r.radius + 0.2)
target = inner(g, r.goal.polygon) & ~avoid
res = solve_reach_avoid(posts, lift(target, g.shape[2]), lift(avoid, g.shape[2]))
print("SECONDS", time.perf_counter() - t)
print("CELLS", g.size)
print("WON", int((res.value_tyx >= 0).sum()))
print("LEVELS", res.levels)
"""

_PEAK = """
import atexit, resource, sys
atexit.register(lambda: print("PEAK_KB", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss))
"""


def run(argv: list[str], env: dict) -> tuple[float, dict[str, float]]:
    """Run ``argv``; (wall [s], the ``KEY value`` lines of its stdout)."""
    t0 = time.perf_counter()
    out = subprocess.run(argv, capture_output=True, text=True, env=env, check=True)
    wall = time.perf_counter() - t0
    stats = {}
    for line in out.stdout.splitlines():
        parts = line.split()
        if len(parts) == 2 and parts[0].isupper():
            stats[parts[0]] = float(parts[1])
    return wall, stats


def python(code: str, env: dict, *args: str) -> tuple[float, dict[str, float]]:
    """Run Python ``code`` in a fresh interpreter that reports its peak RSS."""
    return run([sys.executable, "-c", _PEAK + code, *args], env)


def build_scots(scots: Path, tmp: Path) -> Path:
    """Compile the SCOTS driver against ``scots/src``; the binary's path."""
    if not (scots / "src" / "UniformGrid.hh").is_file():
        raise SystemExit(f"--scots {scots}: no src/UniformGrid.hh (a SCOTS v0.2 checkout?)")
    exe = tmp / "unicycle_reach"
    flags = ["-O3", "-DNDEBUG", "-std=c++11", f"-I{scots / 'src'}"]
    subprocess.run(["g++", *flags, str(DRIVER), "-o", str(exe)], check=True)
    return exe


def synth_cases(args: argparse.Namespace, env: dict, tmp: Path) -> list[dict]:
    """The three synthesis cases, interleaved with SCOTS; one row per case."""
    exe = build_scots(Path(args.scots).expanduser(), tmp) if args.scots else None
    cases = {c: SIZES[c] for c in args.cases}
    samples: dict[str, dict[str, list[float]]] = {c: {} for c in cases}
    equal: dict[str, bool] = {}
    for name, size in cases.items():
        (tmp / f"{name}.toml").write_text(problem_toml(size))
    for rep in range(args.repeats):
        for name, size in cases.items():
            prob, s = tmp / f"{name}.toml", samples[name]
            if exe is not None:
                wall, st = run([str(exe), repr(size), str(tmp / f"{name}.scots.bin")], env)
                s.setdefault("scots_seconds", []).append(st["ABSTRACTION"] + st["SYNTHESIS"])
                s.setdefault("scots_process", []).append(wall)
                s.setdefault("scots_peak_gb", []).append(st["PEAK_KB"] / 2**20)
                s.setdefault("scots_transitions", []).append(st["TRANSITIONS"])
            wall, st = python(_OURS, env, str(prob), str(tmp / f"{name}.npy"))
            s.setdefault("first_call", []).append(st["FIRST"])
            s.setdefault("seconds", []).append(st["WARM"])
            out = tmp / f"{name}.zctl"
            argv = ["synth", str(prob), "--out", str(out), "--quiet"]
            wall, st = python(f"from zonoenv.cli import main\nmain({argv!r})\n", env)
            s.setdefault("process", []).append(wall)
            s.setdefault("peak_gb", []).append(st["PEAK_KB"] / 2**20)
            if exe is not None and rep == 0:
                ours = np.load(tmp / f"{name}.npy").astype(np.int64)
                theirs = np.fromfile(tmp / f"{name}.scots.bin", dtype=np.uint16).astype(np.int64)
                theirs[theirs == 65535] = -1
                equal[name] = bool(np.array_equal(ours.ravel(), theirs))
            print(f"  rep {rep + 1}/{args.repeats} {name} done", file=sys.stderr)
    rows = []
    for name, s in samples.items():
        row = {"case": name, "repeats": args.repeats}
        row.update({k: statistics.median(v) for k, v in s.items()})
        if exe is None:
            row["scots_seconds"] = SCOTS_RECORDED[name]
            row["scots_source"] = "recorded (issue 21, this machine kind)"
        else:
            row["scots_source"] = "measured in this run"
            row["value_equal_to_scots"] = equal[name]
        row["speedup_compute"] = row["scots_seconds"] / row["seconds"]
        row["speedup_first_call"] = row["scots_seconds"] / row["first_call"]
        if "scots_process" in row:
            row["speedup_process"] = row["scots_process"] / row["process"]
        rows.append(row)
    return rows


def main() -> int:
    """Run the benchmark; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scots", metavar="DIR", help="a SCOTS v0.2 checkout to run side by side")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved repetitions (median)")
    parser.add_argument(
        "--sizes", default=",".join(SIZES), help=f"synthesis cases to run (of {', '.join(SIZES)})"
    )
    parser.add_argument(
        "--global", dest="stretch", action="store_true", help="also the 16 x 10 m case"
    )
    parser.add_argument("--skip-paper", action="store_true", help="leave out paper_offline")
    parser.add_argument(
        "--out", type=Path, default=RESULTS / "synthesis.json", help="JSON output path"
    )
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error(f"--repeats must be at least 1, got {args.repeats}")
    args.cases = [c for c in args.sizes.split(",") if c]
    unknown = sorted(set(args.cases) - set(SIZES))
    if unknown or not (args.cases or args.stretch):
        parser.error(f"--sizes: unknown cases {unknown}, choose among {', '.join(SIZES)}")
    env = {**os.environ, "ZONOENV_PROGRESS": "0", "OMP_NUM_THREADS": "1"}
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        rows = synth_cases(args, env, tmp) if args.cases else []
        if not args.skip_paper:
            wall, st = python(_PAPER, {**env, "ZONOENV_CACHE": tmp_name})
            rows.append(
                {
                    "case": "paper_offline",
                    "seconds": st["SECONDS"],
                    "peak_gb": st["PEAK_KB"] / 2**20,
                    "process": wall,
                    "local_controllers": int(st["CELLS"]),
                }
            )
        if args.stretch:
            wall, st = python(_GLOBAL, env)
            rows.append(
                {
                    "case": "global_paper",
                    "seconds": st["SECONDS"],
                    "peak_gb": st["PEAK_KB"] / 2**20,
                    "process": wall,
                    "cells": int(st["CELLS"]),
                    "levels": int(st["LEVELS"]),
                    "won": int(st["WON"]),
                }
            )
    print(
        f"{'case':<14} {'warm s':>8} {'1st call':>9} {'process':>8} {'peak GB':>8} "
        f"{'SCOTS s':>8} {'SCOTS GB':>8} {'x warm':>7} {'x 1st':>6} {'x proc':>7} {'equal':>6}"
    )

    def fmt(row: dict, key: str, spec: str) -> str:
        return format(row[key], spec) if key in row else "-"

    for r in rows:
        print(
            f"{r['case']:<14} {fmt(r, 'seconds', '.3f'):>8} {fmt(r, 'first_call', '.3f'):>9} "
            f"{fmt(r, 'process', '.2f'):>8} {fmt(r, 'peak_gb', '.3f'):>8} "
            f"{fmt(r, 'scots_seconds', '.2f'):>8} {fmt(r, 'scots_peak_gb', '.2f'):>8} "
            f"{fmt(r, 'speedup_compute', '.0f'):>7} {fmt(r, 'speedup_first_call', '.0f'):>6} "
            f"{fmt(r, 'speedup_process', '.0f'):>7} {r.get('value_equal_to_scots', '-')!s:>6}"
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    meta = {
        "machine": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(),
        "command": " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]),
    }
    args.out.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
