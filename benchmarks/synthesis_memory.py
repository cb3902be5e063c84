"""The synthesis memory estimate against the measured peak, on grids of several sizes.

For each grid, a fresh process builds the reach-avoid problem of
``benchmarks/synthesis.py`` (the SCOTS unicycle problem) on a square of side
``size`` [m] with steps ``eta = (0.05, 0.05, eta_theta)``, reads its resident and
virtual memory, solves it with ``controllers.abstraction.synthesize``, and
reads the peaks (``VmHWM``, ``VmPeak`` of ``/proc/self/status``). The figures:

- ``estimate``: :func:`controllers.abstraction.limits.synthesis_bytes`, what the
  limit is compared with;
- ``rss_added``: peak resident memory minus the resident memory before the
  synthesis (what the synthesis took);
- ``vm_added``: the same for the address space (what ``RLIMIT_AS`` sees).

The estimate must be at least ``vm_added`` and ``rss_added`` (it is an upper
bound); ``tests/controllers/abstraction/test_memory_estimate.py`` checks that on
three small grids. Linux only (``/proc``).

Usage::

    python benchmarks/synthesis_memory.py [--grids 1:0.05,3:0.05,8.35:0.01]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"

CHILD = r"""
import json, math, sys
from controllers.abstraction.limits import synthesis_bytes
from controllers.abstraction.problem import problem_from_dict, synthesize

def status():
    out = {}
    for line in open("/proc/self/status"):
        key, _, value = line.partition(":")
        if key in ("VmRSS", "VmHWM", "VmSize", "VmPeak"):
            out[key] = int(value.split()[0]) * 1024
    return out

size, eta_t = float(sys.argv[1]), float(sys.argv[2])
s = size
problem = problem_from_dict({
    "grid": {"lower": [0.0, 0.0, -math.pi], "upper": [s, s, math.pi],
             "eta": [0.05, 0.05, eta_t], "periodic": [False, False, False]},
    "inputs": {"lower": [0.0, -1.5], "upper": [1.0, 1.5], "eta": [0.1, 0.1]},
    "dynamics": {"model": "unicycle", "tau": 0.3},
    "spec": {"obstacles": [[0.4 * s, 0.6 * s, 0.3 * s, 0.7 * s]],
             "target": [0.8 * s, 0.95 * s, 0.8 * s, 0.95 * s]},
})
estimate = synthesis_bytes(problem.grid.shape, problem.inputs.size)
before = status()
ctrl = synthesize(problem, progress=False)
after = status()
print(json.dumps({
    "shape": list(problem.grid.shape), "inputs": int(problem.inputs.size),
    "estimate": int(estimate),
    "rss_before": before["VmRSS"], "rss_added": after["VmHWM"] - before["VmRSS"],
    "vm_before": before["VmSize"], "vm_added": after["VmPeak"] - before["VmSize"],
}))
"""


def measure(size: float, eta_theta: float, tree: Path = ROOT, timeout: float = 1800) -> dict:
    """Estimate and measured peaks of one synthesis (a fresh process importing ``tree``)."""
    run = subprocess.run(
        [sys.executable, "-c", CHILD, repr(size), repr(eta_theta)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=tempfile.gettempdir(),
        env={**os.environ, "PYTHONPATH": str(tree), "ZONOENV_PROGRESS": "0"},
    )
    if run.returncode != 0:
        raise RuntimeError(run.stderr[-2000:])
    return {"size": size, "eta_theta": eta_theta, **json.loads(run.stdout.splitlines()[-1])}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--grids", default="1:0.05,3:0.05,8.35:0.01", help="size:eta_theta,...")
    parser.add_argument("--tree", type=Path, default=ROOT, help="the tree whose code runs")
    parser.add_argument("--json", type=Path, default=RESULTS / "synthesis_memory.json")
    args = parser.parse_args(argv)
    rows = []
    mib = 2**20
    print(f"{'shape':<18} {'estimate':>10} {'rss added':>10} {'vm added':>10}  [MiB]")
    for item in args.grids.split(","):
        size, eta_t = (float(x) for x in item.split(":"))
        row = measure(size, eta_t, args.tree.resolve())
        rows.append(row)
        shape = "x".join(str(n) for n in row["shape"])
        print(
            f"{shape:<18} {row['estimate'] / mib:>10.0f} {row['rss_added'] / mib:>10.0f} "
            f"{row['vm_added'] / mib:>10.0f}"
        )
    from zonoenv.fileio import atomic_write

    record = {
        "command": " ".join(["python", "benchmarks/synthesis_memory.py", *(argv or sys.argv[1:])]),
        "tree": str(args.tree),
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs",
        "rows": rows,
    }
    atomic_write(args.json, json.dumps(record, indent=2) + "\n")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
