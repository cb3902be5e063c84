"""Offline stage against map area and robot count (issue 21), one core and all cores.

Every measurement is a fresh process with an empty controller cache: it builds
the map, then times ``OfflinePlanner(scenario)`` (covering, graph) and
``plan_all()`` (every robot's route and local controllers), the cold offline
stage a user waits for before the first action. It also counts the work: the
local syntheses solved and their *cell-levels* (window cells times fixed-point
levels, what one synthesis costs), so that the cost per unit of work shows
whether the cost grows with the work or faster.

The maps (:func:`scale_map`): a ``W x H`` m workspace with the paper's density
of obstacles (one 2 x 3-4 m box per 40 m^2, at random positions and
orientations, 1.5 m or more apart and from the walls unless touching them, so
the free space is connected), ``n`` robots with random starts and 1 x 1 m goals
at least ``min(W, H) / 2`` m from their starts, and the covering's ``M`` chosen
as ``random_scenario`` and the families choose it (about 2.5 m^2 a cell, the
paper's 64 on 16 x 10 m). Seeded: the same arguments give the same map.
``--fixed-m`` adds maps of 3 robots with ``M = 64`` whatever their size (the
default of a scenario file without ``zonotopes``) beside the same maps with the
area rule: with M fixed the cells, and each local synthesis, grow with the map.

Series: area (16 x 10 up to 64 x 40 m at 12 robots), robots (3 to 40 on 40 x 25 m),
and the shipped ``paper``; each on one core (``workers=1``) and on all cores, the
maps in order of their expected cost (robots times half the perimeter), so that a
sweep cut short has the small end of both series.
The headline ratio is the 40 x 25 m / 12-robot map over ``paper`` on one core,
the medians of ``--repeat`` interleaved runs of the pair (wall and CPU time), so
that load on the machine weighs on both alike.

Usage::

    python benchmarks/offline_scale.py            # the full sweep (tens of minutes)
    python benchmarks/offline_scale.py --quick    # paper and 40 x 25 / 12 only
    python benchmarks/offline_scale.py --fixed-m  # and the fixed-M comparison
    python benchmarks/offline_scale.py --no-sweep --repeat 5  # the headline ratio only
    python benchmarks/offline_scale.py --replot   # table and figure of the last JSON

Prints a table, writes ``benchmarks/results/offline_scale.json`` (after every
measurement, with ``"complete": false`` until the sweep ends, so a run cut short
keeps what it measured) and, with matplotlib, ``benchmarks/results/offline_scale.png``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import shapely

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
AREAS = ((16, 10), (24, 15), (32, 20), (40, 25), (48, 30), (64, 40))
ROBOTS = (3, 6, 12, 24, 40)
HEADLINE = (40, 25, 12)
GAP = 1.5  # [m] least distance between obstacles, and between an obstacle and a wall


def scale_map(
    width: float, height: float, n_robots: int, seed: int = 0, zonotopes: int | None = None
):
    """The benchmark's map family (see the module docstring).

    Args:
        width, height: the workspace [m].
        n_robots: robots.
        seed: the random seed.
        zonotopes: the covering's M (default: about 2.5 m^2 a cell).

    Raises:
        ValueError: the robots do not fit (the message says which).
    """
    from zonoenv.scenario import AbstractionParams, Region, RobotSpec, Scenario

    rng = np.random.default_rng(seed)
    area = width * height
    boxes: list[shapely.Polygon] = []
    for _ in range(200 * max(1, round(area / 40))):
        if len(boxes) >= round(area / 40):
            break
        w, h = 2.0, float(rng.uniform(3.0, 4.0))
        if rng.random() < 0.5:
            w, h = h, w
        x0 = float(rng.uniform(0.0, width - w))
        y0 = float(rng.uniform(0.0, height - h))
        x0 = 0.0 if x0 < GAP else (width - w if width - x0 - w < GAP else x0)  # touch a wall
        y0 = 0.0 if y0 < GAP else (height - h if height - y0 - h < GAP else y0)
        b = shapely.box(round(x0, 3), round(y0, 3), round(x0 + w, 3), round(y0 + h, 3))
        if all(b.distance(o) >= GAP for o in boxes):
            boxes.append(b)
    ws = shapely.box(0.0, 0.0, width, height)
    union = shapely.union_all(boxes)
    free_start = ws.buffer(-0.6, join_style="mitre").difference(
        union.buffer(0.6, join_style="mitre")
    )
    free_goal = ws.buffer(-1.1, join_style="mitre").difference(
        union.buffer(1.1, join_style="mitre")
    )
    starts: list[np.ndarray] = []
    goals: list[np.ndarray] = []
    for i in range(n_robots):
        for _ in range(2000):
            s = rng.uniform((0.0, 0.0), (width, height))
            g = rng.uniform((0.0, 0.0), (width, height))
            ok = shapely.contains_xy(free_start, *s) and shapely.contains_xy(free_goal, *g)
            ok = ok and math.dist(s, g) >= min(width, height) / 2
            ok = ok and all(math.dist(s, p) >= 1.5 for p in starts)
            ok = ok and all(np.abs(g - q).max() >= 1.2 for q in goals + starts)
            ok = ok and all(np.abs(s - q).max() >= 1.2 for q in goals)
            if ok:
                starts.append(s)
                goals.append(g)
                break
        else:
            raise ValueError(
                f"scale_map: robot {i} of {n_robots} does not fit in {width} x {height} m"
            )
    thetas = rng.uniform(-math.pi, math.pi, n_robots)
    robots = tuple(
        RobotSpec(
            start=(round(s[0], 3), round(s[1], 3), round(t, 3)),
            goal=Region.box(
                *(round(v, 3) for v in (g[0] - 0.5, g[0] + 0.5, g[1] - 0.5, g[1] + 0.5))
            ),
            radius=0.1,
            v_range=(0.0, 1.0),
            omega_range=(-1.5, 1.5),
        )
        for s, g, t in zip(starts, goals, thetas, strict=True)
    )
    obstacles = tuple(Region.box(b.bounds[0], b.bounds[2], b.bounds[1], b.bounds[3]) for b in boxes)
    m = zonotopes if zonotopes is not None else max(9, round(area / 2.5))
    return Scenario(
        name=f"scale_{width:g}x{height:g}_{n_robots}r_s{seed}",
        description=f"benchmarks/offline_scale.py scale_map({width}, {height}, {n_robots}, {seed})",
        tau=0.3,
        max_time=float(6 * (width + height)),
        sensing_radius=1.5,
        bounds=((0.0, float(width)), (0.0, float(height))),
        robots=robots,
        obstacles=obstacles,
        abstraction=AbstractionParams(zonotopes=m),
    )


CHILD = r"""
import json, sys, time
sys.path.insert(0, sys.argv[1])
from offline_scale import scale_map
from zonoenv.scenario import load
from controllers.abstraction.planner import OfflinePlanner
spec = json.loads(sys.argv[2])
if spec["map"] == "paper":
    scenario = load("paper")
else:
    scenario = scale_map(spec["width"], spec["height"], spec["robots"], spec["seed"], spec["m"])
t0 = time.perf_counter()
planner = OfflinePlanner(scenario, progress=False, workers=spec["workers"])
t1 = time.perf_counter()
plans = planner.plan_all(strict=False)
t2 = time.perf_counter()
ctrls = {id(st.controller): st.controller for p in plans if p is not None for st in p.stages}
print(json.dumps({
    "covering_graph_s": t1 - t0, "plans_s": t2 - t1, "offline_s": t2 - t0,
    "cells": planner.covering.m, "stages": sum(len(p.stages) for p in plans if p is not None),
    "syntheses": len(ctrls), "unrealisable": sorted(planner.errors),
    "cell_levels": sum(c.value_tyx.size * c.meta.get("levels", 0) for c in ctrls.values()),
    "cells_synthesised": sum(c.value_tyx.size for c in ctrls.values()),
    "solve_s": sum(c.meta.get("seconds", 0.0) for c in ctrls.values()),
}))
"""


def measure(spec: dict) -> dict:
    """One cold offline stage in a fresh process (empty controller cache); with the CPU
    time [s] of that process and its workers (``process_cpu_s``, less sensitive than the wall
    time to what else runs on the machine)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    with tempfile.TemporaryDirectory(prefix="zonoenv-scale-") as tmp:
        env = {**os.environ, "ZONOENV_CACHE": tmp, "ZONOENV_PROGRESS": "0"}
        env.pop("ZONOENV_WORKERS", None)
        args = [sys.executable, "-c", CHILD, str(Path(__file__).parent), json.dumps(spec)]
        # (from the temp folder: ``python -c`` puts the working folder first on the path)
        out = subprocess.run(args, env=env, cwd=tmp, capture_output=True, text=True, check=False)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode != 0:
        raise RuntimeError(f"{spec}: failed\n{out.stderr[-3000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {**spec, **json.loads(out.stdout.strip().splitlines()[-1]), "process_cpu_s": cpu}


def specs(quick: bool, fixed_m: bool) -> list[dict]:
    """What to measure, in running order (one core and all cores side by side)."""
    maps = [("paper", 16, 10, 3, None)]
    if quick:
        maps.append(("scale", *HEADLINE, None))
    else:
        maps += [("scale", w, h, HEADLINE[2], None) for w, h in AREAS]
        maps += [("scale", *HEADLINE[:2], n, None) for n in ROBOTS if n != HEADLINE[2]]
        maps.sort(key=lambda m: m[3] * (m[1] + m[2]))  # cheapest first: a cut sweep keeps both
    fixed = []
    if fixed_m:  # 3 robots, one core: M = 64 against the area rule, up to 40 x 25 m
        for w, h in (a for a in AREAS if a[0] * a[1] <= 1000):
            fixed += [
                ("scale", w, h, 3, m) for m in (None, 64) if (w, h, 3, m) != (40, 25, 3, None)
            ]
    out = []
    for kind, w, h, n, m in maps + fixed:
        for workers in (1, None):
            if (kind, w, h, n, m) in fixed and workers is None:
                continue  # the fixed-M comparison on one core only
            out.append(
                {
                    "map": kind,
                    "width": w,
                    "height": h,
                    "robots": n,
                    "seed": 0,
                    "m": m,
                    "workers": workers,
                }
            )
    return out


def label(r: dict) -> str:
    """A row's map in words."""
    if r["map"] == "paper":
        return "paper"
    m = "" if r["m"] is None else f", M={r['m']}"
    return f"{r['width']}x{r['height']} m, {r['robots']} robots{m}"


def key_of(r: dict) -> tuple:
    """A row's map (without the workers)."""
    return (r["map"], r["width"], r["height"], r["robots"], r["m"])


def headline(repeat: int) -> dict:
    """``paper`` and the 40 x 25 m / 12-robot map on one core, interleaved ``repeat`` times."""
    runs: dict[str, list[dict]] = {"paper": [], "40x25/12": []}
    for k in range(repeat):
        for name, spec in (
            ("paper", {"map": "paper", "width": 16, "height": 10, "robots": 3}),
            ("40x25/12", {"map": "scale", "width": 40, "height": 25, "robots": 12}),
        ):
            runs[name].append(measure({**spec, "seed": 0, "m": None, "workers": 1}))
            print(
                f"headline {k + 1}/{repeat} {name:9s} {runs[name][-1]['offline_s']:7.1f} s "
                f"(cpu {runs[name][-1]['process_cpu_s']:.1f} s)",
                file=sys.stderr,
                flush=True,
            )
    med = {
        n: {q: statistics.median(r[q] for r in rs) for q in ("offline_s", "process_cpu_s")}
        for n, rs in runs.items()
    }
    return {
        "runs": runs,
        "medians": med,
        "ratio_wall": med["40x25/12"]["offline_s"] / med["paper"]["offline_s"],
        "ratio_cpu": med["40x25/12"]["process_cpu_s"] / med["paper"]["process_cpu_s"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="paper and the 40 x 25 m / 12-robot map")
    ap.add_argument("--fixed-m", action="store_true", help="add the M = 64 series (slow)")
    ap.add_argument(
        "--repeat", type=int, default=3, help="interleaved runs of the headline pair (default 3)"
    )
    ap.add_argument("--no-sweep", action="store_true", help="the headline pair only")
    ap.add_argument(
        "--replot", action="store_true", help="table and figure of the --out JSON, measure nothing"
    )
    ap.add_argument("--out", default=str(RESULTS / "offline_scale.json"))
    args = ap.parse_args()
    out = Path(args.out)
    if args.replot:
        result = json.loads(out.read_text())
        report(result["headline"], result["rows"])
        if result["rows"]:
            plot(result["rows"], out.with_suffix(".png"))
        return
    command = "python benchmarks/offline_scale.py" + " ".join(
        f" {a}" for a in sys.argv[1:] if not a.startswith("--out")
    )
    result = {
        "headline": None,
        "rows": [],
        "complete": False,
        "machine": {
            "platform": platform.platform(),
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
            "load_average_before": os.getloadavg(),
        },
        "date_utc": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M"),
        "command": command,
    }
    out.parent.mkdir(parents=True, exist_ok=True)

    def save() -> None:  # after every measurement: a sweep cut short keeps what it measured
        result["machine"]["load_average_after"] = os.getloadavg()
        out.write_text(json.dumps(result, indent=1) + "\n")

    if args.repeat > 0:
        result["headline"] = headline(args.repeat)
        save()
    rows = result["rows"]
    for spec in [] if args.no_sweep else specs(args.quick, args.fixed_m):
        rows.append(measure(spec))
        save()
        cores = "1 core" if spec["workers"] == 1 else "all cores"
        print(
            f"{label(spec):32s} {cores:9s} {rows[-1]['offline_s']:8.1f} s",
            file=sys.stderr,
            flush=True,
        )
    result["complete"] = True
    save()
    report(result["headline"], rows)
    print(f"wrote {out}")
    if rows:
        plot(rows, out.with_suffix(".png"))


def report(head: dict | None, rows: list[dict]) -> None:
    """The sweep's table and the headline ratio."""
    if rows:
        print_table(rows)
    if head is not None:
        med, n = head["medians"], len(head["runs"]["paper"])
        big, paper = med["40x25/12"]["offline_s"], med["paper"]["offline_s"]
        print(
            f"\n40 x 25 m / 12 robots over paper, one core, medians of {n} interleaved runs: "
            f"{big:.1f} s / {paper:.1f} s = {head['ratio_wall']:.2f}x wall, "
            f"{head['ratio_cpu']:.2f}x CPU (target <= 8x)"
        )


def print_table(rows: list[dict]) -> None:
    """One line per map: the work (syntheses, cells synthesised) and the cost."""
    paper = next((r for r in rows if r["map"] == "paper" and r["workers"] == 1), None)
    print("\ncold offline stage [s] (covering, graph and every robot's controllers; empty cache)")
    print(
        f"{'map':32s} {'area m2':>7s} {'cells':>5s} {'synth':>5s} {'Mcells':>7s} "
        f"{'1 core':>7s} {'cpu':>6s} {'all':>7s} {'cpu':>6s} {'speedup':>7s} {'vs paper':>8s} "
        f"{'s/synth':>7s}"
    )
    done = []
    for r in rows:
        if key_of(r) in done:
            continue
        done.append(key_of(r))
        same = [x for x in rows if key_of(x) == key_of(r)]
        one = next((x for x in same if x["workers"] == 1), None)
        allc = next((x for x in same if x["workers"] is None), None)
        if one is None:
            continue
        wall1 = one["offline_s"]
        walla = allc["offline_s"] if allc else float("nan")
        cpua = allc["process_cpu_s"] if allc else float("nan")
        print(
            f"{label(r):32s} {r['width'] * r['height']:7d} {one['cells']:5d} "
            f"{one['syntheses']:5d} {one['cells_synthesised'] / 1e6:7.1f} {wall1:7.1f} "
            f"{one['process_cpu_s']:6.1f} {walla:7.1f} {cpua:6.1f} {wall1 / walla:7.2f} "
            f"{(wall1 / paper['offline_s'] if paper else float('nan')):8.2f} "
            f"{wall1 / max(one['syntheses'], 1):7.2f}"
        )


def plot(rows: list[dict], path: Path) -> None:
    """Cost against area (12 robots) and against robots (40 x 25 m), one core and all."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:  # pragma: no cover - matplotlib is in the dev extra
        return
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    for workers, style in ((1, "o-"), (None, "s--")):
        name = "1 core" if workers == 1 else "all cores"
        area = sorted(
            (r["width"] * r["height"], r["offline_s"])
            for r in rows
            if r["map"] == "scale"
            and r["robots"] == HEADLINE[2]
            and r["m"] is None
            and r["workers"] == workers
        )
        robots = sorted(
            (r["robots"], r["offline_s"])
            for r in rows
            if r["map"] == "scale"
            and (r["width"], r["height"]) == HEADLINE[:2]
            and r["m"] is None
            and r["workers"] == workers
        )
        if area:
            a.plot(*zip(*area, strict=True), style, label=name)
        if robots:
            b.plot(*zip(*robots, strict=True), style, label=name)
    fixed = sorted((r["width"] * r["height"], r["offline_s"]) for r in rows if r["m"] == 64)
    if fixed:
        a.plot(*zip(*fixed, strict=True), "x:", label="1 core, M = 64")
    a.set(
        xlabel="map area [m^2] (12 robots)", ylabel="cold offline stage [s]", title="against area"
    )
    b.set(xlabel="robots (40 x 25 m)", ylabel="cold offline stage [s]", title="against robots")
    for ax in (a, b):
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
