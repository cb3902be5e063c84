"""What buffering one polygon costs, against what the validator's work counter charges.

The goal-reachability check of the loader (:mod:`zonoenv.scenario.connectivity`)
buffers every obstacle polygon by a robot's radius, and charges a count of work for it
before it does (``zonoenv.limits max_validation_work``). This script times
``shapely.buffer`` (GEOS, ``quad_segs`` 16 as the exact check) on families of polygons
and prints, per case, the vertices ``V``, the reflex vertices ``R``, the count charged
(:func:`zonoenv.scenario.connectivity.polygon_work`) and the CPU microseconds per unit
charged: a cost model is an upper bound where that figure stays near or below the one
of the shapes charged per vertex (boxes and convex polygons, about 5 us per unit with
parsing and the rest of the load).

=================  ====================================================================
``boxes``          25,000 boxes 0.2 m wide (4 vertices each), buffered together
``convex``         a regular ``V``-gon of radius 3 m (no reflex vertex)
``star``           alternating radii 3 and 0.01 m: thin spikes that all meet in the
                   centre, the comb-like case of ``hostile_comb_obstacles.toml``
``tiny_star``      alternating radii 0.05 and 0.02 m, all of it within the radius
``comb``           a real comb: teeth 2 m long, 0.02 m wide, 0.05 m apart
``jagged``         the star of ``test_validation_cost.py``: radii 3 and 2.5 m
``random``         a random radial polygon (radius 0.01 to 3 m per vertex, seeded)
``comb_file``      the obstacles of ``tests/data/scenarios/hostile_comb_obstacles.toml``
``stars64``        ``--many`` 64-vertex stars (radii 0.05 and 0.01 m) 1 m apart, buffered
                   together (each within 64 vertices: not a hull in the fast check)
=================  ====================================================================

Writes JSON to ``benchmarks/results/buffer_cost.json`` (``--json``). A case is skipped
when its count passes ``--max-work`` (the slowest case
kept by default, 2,000 spikes, takes about 25 s).

Usage::

    python benchmarks/buffer_cost.py [--families star,comb_file] [--max-work 3e7]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from collections.abc import Iterator
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import shapely

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from zonoenv.scenario.connectivity import QUAD_SEGS, polygon_work, reflex_counts  # noqa: E402
from zonoenv.scenario.toml_read import tomllib  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results"
COMB_FILE = ROOT / "tests" / "data" / "scenarios" / "hostile_comb_obstacles.toml"


def radial(radii: np.ndarray) -> shapely.Polygon:
    """The polygon of vertex ``k`` at angle ``2 pi k / V`` and distance ``radii[k]``."""
    t = 2 * np.pi * np.arange(len(radii)) / len(radii)
    return shapely.Polygon(np.c_[radii * np.cos(t), radii * np.sin(t)])


def star(n: int, outer: float, inner: float) -> shapely.Polygon:
    return radial(np.where(np.arange(n) % 2, outer, inner))


def comb(teeth: int, spacing: float = 0.05, length: float = 2.0, width: float = 0.02):
    top = []
    for i in range(teeth):
        x = i * spacing
        top += [(x, 0.0), (x, length), (x + width, length), (x + width, 0.0)]
    right = (teeth - 1) * spacing + width
    return shapely.Polygon([(0.0, -0.1), (right, -0.1), *top[::-1]])


def cases(many: int) -> Iterator[tuple[str, str, list, float]]:
    """``(family, label, polygons, radius)``."""
    boxes = shapely.box(*np.c_[np.arange(25_000), np.zeros(25_000)].T, np.arange(25_000) + 0.2, 0.2)
    yield "boxes", "25,000 boxes", list(boxes), 0.3
    for n in (4, 64, 1_000, 10_000, 100_000):
        yield "convex", f"V={n}", [star(n, 3.0, 3.0)], 0.3
    for n in (64, 250, 500, 1_000, 1_500, 2_000):
        yield "star", f"V={n}", [star(n, 3.0, 0.01)], 0.3
    for n in (64, 500, 1_000, 2_000):
        yield "tiny_star", f"V={n}", [star(n, 0.05, 0.02)], 0.3
    for t in (100, 500):
        yield "comb", f"teeth={t}", [comb(t)], 0.3
    for n in (1_000, 4_000):
        for r in (1e-5, 0.1):
            yield "jagged", f"V={n} r={r:g}", [star(n, 3.0, 2.5)], r
    rng = np.random.default_rng(0)
    for n in (200, 1_000):
        for seed in range(2):
            yield "random", f"V={n} #{seed}", [radial(rng.uniform(0.01, 3.0, n))], 0.3
    doc = tomllib.loads(COMB_FILE.read_text())
    polys = [shapely.Polygon(o["polygon"]) for o in doc["obstacles"]]
    for r in (0.01, 0.1, 1 / 3, 0.5):
        for k, p in enumerate(polys):
            yield "comb_file", f"obstacles[{k}] r={r:.3g}", [p], r
    small = star(64, 0.05, 0.01)
    cols = int(np.ceil(np.sqrt(many)))
    shift = np.c_[np.arange(many) % cols, np.arange(many) // cols].astype(float)  # [m]
    grid = [shapely.transform(small, lambda xy, d=d: xy + d) for d in shift]
    yield "stars64", f"{many} x V=64", grid, 0.3


def measure(polys: list, radius: float) -> dict:
    """Count the work of buffering ``polys`` by ``radius``, then buffer them; both timed."""
    arr = np.asarray(polys, dtype=object)
    t0 = time.process_time()
    work = polygon_work(arr, radius).work
    count_cpu = time.process_time() - t0
    t0 = time.process_time()
    shapely.buffer(arr, radius, quad_segs=QUAD_SEGS)
    cpu = time.process_time() - t0
    return {
        "vertices": int((shapely.get_num_coordinates(arr) - 1).sum()),
        "reflex": int(reflex_counts(arr).sum()),
        "work": work,
        "count_cpu_seconds": count_cpu,
        "cpu_seconds": cpu,
        "us_per_work": 1e6 * cpu / work,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--families", default="", help="comma-separated (default: all)")
    parser.add_argument("--max-work", type=float, default=3e7, help="skip a case counted more")
    parser.add_argument("--many", type=int, default=1_500, help="polygons of stars64")
    parser.add_argument("--json", type=Path, default=RESULTS / "buffer_cost.json")
    args = parser.parse_args(argv)
    wanted = set(filter(None, args.families.split(",")))
    rows = []
    print(
        f"{'family':<10} {'case':<22} {'V':>7} {'R':>6} {'work':>11} {'count s':>8} "
        f"{'buffer s':>8} {'us/work':>8}"
    )
    for family, label, polys, radius in cases(args.many):
        if wanted and family not in wanted:
            continue
        work = polygon_work(np.asarray(polys, dtype=object), radius).work
        if work > args.max_work:
            print(f"{family:<10} {label:<22} skipped: work {work} > --max-work")
            continue
        row = {"family": family, "case": label, "radius": radius, **measure(polys, radius)}
        rows.append(row)
        print(
            f"{family:<10} {label:<22} {row['vertices']:>7} {row['reflex']:>6} "
            f"{row['work']:>11} {row['count_cpu_seconds']:>8.3f} {row['cpu_seconds']:>8.3f} "
            f"{row['us_per_work']:>8.3f}",
            flush=True,
        )
    from zonoenv.fileio import atomic_write

    record = {
        "command": " ".join(["python", "benchmarks/buffer_cost.py", *(argv or sys.argv[1:])]),
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs",
        "python": platform.python_version(),
        "shapely": shapely.__version__,
        "geos": shapely.geos_version_string,
        "load_1min": os.getloadavg()[0],
        "rows": rows,
    }
    atomic_write(args.json, json.dumps(record, indent=2) + "\n")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
