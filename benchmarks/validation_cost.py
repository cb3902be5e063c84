"""What validating a hostile scenario costs: the cases of issue 23, timed one per process.

Each case is a scenario file inside the documented limits built to make the
validator work hard; each is loaded with ``zonoenv.scenario.loads`` in a fresh
process (so one that never ends can be stopped at ``--timeout``) and timed:

=================  ====================================================================
``radii_800``      800 robots with distinct radii among 800 triangles (a 134 KB file)
``star_16k``       one 16,000-vertex star polygon (jagged: alternating radii)
``star_40k``       one 40,000-vertex star polygon
``boxes_25k_r1``   25,000 boxes (the 100,000-vertex limit), robots of one radius
``boxes_25k_r2``   the same, robots of two radii (the difference: cost per radius)
``comb_file``      ``tests/data/scenarios/hostile_comb_obstacles.toml``: eleven stars of
                   thin spikes that all meet (up to 2,135 vertices), 26 robots
``stars64_1500``   1,500 stars of 64 vertices (radii 5 and 1 cm), one robot of 0.3 m
=================  ====================================================================

Prints a table (wall and CPU seconds of the load, the outcome: ``ok`` or the
error's first words, and the validator's counted work where it reports it; on a
shared machine the CPU seconds are the figure to compare) and writes JSON to
``benchmarks/results/validation_cost.json`` (``--json``). Run it against
another tree with ``--tree that/tree`` (the "before" figures).

Usage::

    python benchmarks/validation_cost.py [--cases radii_800,star_16k] [--timeout 300]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
HEAD = 'name = "hostile"\ntau = 0.3\nmax_time = 60.0\nsensing_radius = 1.0\n'


def _robot(x: float, y: float, gx: float, gy: float, radius: float | None = None) -> str:
    rad = "" if radius is None else f"radius = {radius!r}\n"
    goal = f"goal = {{ box = [{gx - 0.3:.4f}, {gx + 0.3:.4f}, {gy - 0.3:.4f}, {gy + 0.3:.4f}] }}"
    return f"[[robots]]\nstart = [{x:.4f}, {y:.4f}, 0.0]\n{goal}\n{rad}"


def radii_800(n: int = 800) -> str:
    """``n`` triangles on a grid of 2 m cells and ``n`` robots with distinct radii.

    Cell ``(i, j)`` holds a small triangle in its lower left; a robot starts in the
    upper right of cell ``k`` and its goal is in the upper right of cell ``k + 1``.
    """
    cols = math.ceil(math.sqrt(n))
    side = 2.0 * cols
    parts = [HEAD, f"[workspace]\nbounds = [[0.0, {side}], [0.0, {side}]]\n"]
    for k in range(n):
        x, y = 2.0 * (k % cols), 2.0 * (k // cols)
        tri = f"[[{x + 0.2:.3f}, {y + 0.2:.3f}], [{x + 0.8:.3f}, {y + 0.2:.3f}], "
        tri += f"[{x + 0.5:.3f}, {y + 0.7:.3f}]]"
        parts.append(f"[[obstacles]]\npolygon = {tri}\n")
    for k in range(n):
        x, y = 2.0 * (k % cols) + 1.5, 2.0 * (k // cols) + 1.5
        g = (k + 1) % n
        gx, gy = 2.0 * (g % cols) + 1.5, 2.0 * (g // cols) + 1.5
        parts.append(_robot(x, y, gx, gy, radius=round(0.1 + 1e-4 * k, 6)))
    return "\n".join(parts)


def star(vertices: int) -> str:
    """One star polygon of ``vertices`` vertices (radii 3 and 2.5 m alternating) in a
    20 x 20 m workspace, and two robots that must go around it."""
    pts = []
    for k in range(vertices):
        t = 2 * math.pi * k / vertices
        r = 3.0 if k % 2 == 0 else 2.5
        pts.append(f"[{10 + r * math.cos(t):.6f}, {10 + r * math.sin(t):.6f}]")
    parts = [HEAD, "[workspace]\nbounds = [[0.0, 20.0], [0.0, 20.0]]\n"]
    parts.append(f"[[obstacles]]\npolygon = [{', '.join(pts)}]\n")
    parts.append(_robot(2.0, 10.0, 18.0, 10.0))
    parts.append(_robot(10.0, 2.0, 10.0, 18.0, radius=0.15))
    return "\n".join(parts)


def boxes(n_boxes: int = 25_000, radii: int = 1) -> str:
    """``n_boxes`` 0.2 m boxes on a 1 m lattice, and 8 robots of ``radii`` distinct radii."""
    cols = math.ceil(math.sqrt(n_boxes))
    side = float(cols + 2)
    parts = [HEAD, f"[workspace]\nbounds = [[0.0, {side}], [0.0, {side}]]\n"]
    for k in range(n_boxes):
        x, y = 1.0 + k % cols, 1.0 + k // cols
        parts.append(f"[[obstacles]]\nbox = [{x:.1f}, {x + 0.2:.1f}, {y:.1f}, {y + 0.2:.1f}]\n")
    for k in range(8):
        x, y = 1.6 + 3 * k, 1.6
        parts.append(_robot(x, y, x, side - 1.4, radius=0.1 + 0.01 * (k % radii)))
    return "\n".join(parts)


def small_stars(n: int = 1_500) -> str:
    """``n`` stars of 64 vertices (radii 5 and 1 cm) 1 m apart, and one robot of 0.3 m:
    each is buffered as it is in the fast check (at most 64 vertices), and all its edges
    come within the radius of each other."""
    cols = math.ceil(math.sqrt(n))
    parts = [HEAD, f"[workspace]\nbounds = [[0.0, {cols + 1.0}], [0.0, {cols + 2.0}]]\n"]
    for k in range(n):
        cx, cy = 0.5 + k % cols, 1.5 + k // cols
        pts = []
        for i in range(64):
            r, t = (0.05 if i % 2 else 0.01), 2 * math.pi * i / 64
            pts.append(f"[{cx + r * math.cos(t):.5f}, {cy + r * math.sin(t):.5f}]")
        parts.append(f"[[obstacles]]\npolygon = [{', '.join(pts)}]\n")
    parts.append(_robot(1.0, 0.5, cols, 0.5, radius=0.3))
    return "\n".join(parts)


CASES: dict[str, Callable[[], str]] = {
    "radii_800": radii_800,
    "star_16k": lambda: star(16_000),
    "star_40k": lambda: star(40_000),
    "boxes_25k_r1": lambda: boxes(25_000, 1),
    "boxes_25k_r2": lambda: boxes(25_000, 2),
    "comb_file": lambda: (ROOT / "tests/data/scenarios/hostile_comb_obstacles.toml").read_text(),
    "stars64_1500": small_stars,
}

_CHILD = """
import sys, time
from zonoenv.scenario import loads
text = sys.stdin.read()
t0, c0 = time.perf_counter(), time.process_time()
try:
    s = loads(text)
    outcome = "ok"
except Exception as err:
    outcome = f"{type(err).__name__}: {str(err)[:160]}"
wall, cpu = time.perf_counter() - t0, time.process_time() - c0
try:
    from zonoenv.scenario.validate import last_work
    work = last_work()
except ImportError:
    work = None
import json
print(json.dumps({"seconds": wall, "cpu_seconds": cpu, "outcome": outcome, "work": work}))
"""


def run_case(name: str, timeout: float, tree: Path) -> dict:
    """Load case ``name`` in a fresh process importing zonoenv from ``tree``; its seconds,
    outcome and counted work."""
    text = CASES[name]()
    row = {"case": name, "file_bytes": len(text.encode())}
    try:
        run = subprocess.run(
            [sys.executable, "-c", _CHILD],
            input=text,
            capture_output=True,
            text=True,
            timeout=timeout,
            cwd=tempfile.gettempdir(),  # not a tree: ``-c`` puts the working folder first
            env={**os.environ, "PYTHONPATH": str(tree)},
        )
    except subprocess.TimeoutExpired:
        return {
            **row,
            "seconds": None,
            "cpu_seconds": None,
            "outcome": f"no answer in {timeout:g} s",
            "work": None,
        }
    if run.returncode != 0:
        out = run.stderr.strip()[-200:]
        return {**row, "seconds": None, "cpu_seconds": None, "outcome": out, "work": None}
    return {**row, **json.loads(run.stdout.strip().splitlines()[-1])}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", default=",".join(CASES), help="comma-separated case names")
    parser.add_argument("--timeout", type=float, default=300.0, help="[s] per case")
    parser.add_argument("--json", type=Path, default=RESULTS / "validation_cost.json")
    parser.add_argument("--label", default="", help="a name for this tree (before/after)")
    parser.add_argument("--tree", type=Path, default=ROOT, help="the tree whose zonoenv loads")
    args = parser.parse_args(argv)
    rows = []
    print(f"{'case':<14} {'bytes':>9} {'wall s':>8} {'CPU s':>8}  work        outcome")
    for name in args.cases.split(","):
        row = run_case(name.strip(), args.timeout, args.tree.resolve())
        rows.append(row)
        sec = "-" if row["seconds"] is None else f"{row['seconds']:.2f}"
        cpu = "-" if row["cpu_seconds"] is None else f"{row['cpu_seconds']:.2f}"
        work = "-" if row["work"] is None else str(row["work"])
        print(
            f"{name:<14} {row['file_bytes']:>9} {sec:>8} {cpu:>8}  {work:<11} {row['outcome'][:80]}"
        )
    from zonoenv.fileio import atomic_write

    record = {
        "command": " ".join(["python", "benchmarks/validation_cost.py", *(argv or sys.argv[1:])]),
        "label": args.label,
        "tree": str(args.tree),
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs",
        "python": platform.python_version(),
        "load_1min": os.getloadavg()[0],
        "time": time.time(),
        "rows": rows,
    }
    atomic_write(args.json, json.dumps(record, indent=2) + "\n")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
