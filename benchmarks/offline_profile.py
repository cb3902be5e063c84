"""Where the cold offline stage's time goes (issue 21): a cProfile of one map, by part.

Profiles ``OfflinePlanner(scenario)`` and ``plan_all()`` on one core (an empty
controller cache, everything in this process) and sums the profile's own time
(``tottime``) of every function by the part of the offline stage it belongs to
(numpy, shapely and builtins are charged to the part that called them):
Alg. 1 (covering), Alg. 2 (graph, routes), local problems (region sets, masks),
synthesis (the reach-avoid solver), controllers (the stage controllers and their
chaining), files (the cache), other. ``--code DIR`` profiles another source tree
(e.g. a checkout of an older revision), so that before and after are one command.

Usage::

    python benchmarks/offline_profile.py --map 40x25:12       # benchmarks/offline_scale.py's map
    python benchmarks/offline_profile.py --map paper --top 25
    python benchmarks/offline_profile.py --map 40x25:12 --code /tmp/old --out before.json

Prints the table (and the top functions) and writes JSON to ``--out``
(default ``benchmarks/results/offline_profile.json``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"

PARTS = (  # (part, path fragments of its modules), first match wins
    ("synthesis", ("abstraction/synthesis.py", "abstraction/bitset.py")),
    ("local problems", ("abstraction/regions.py", "abstraction/local_problem.py")),
    ("graph (Alg. 2), routes", ("abstraction/graph/", "networkx/")),
    ("covering (Alg. 1)", ("abstraction/covering.py", "abstraction/zonotope.py")),
    ("controllers", ("abstraction/controller.py", "abstraction/plan.py", "abstraction/stages.py")),
    ("cache files", ("abstraction/store", "abstraction/fileio.py", "zipfile.py", "npyio")),
)

CHILD = r"""
import cProfile, json, pstats, sys, time
sys.path.insert(0, sys.argv[1])
from offline_scale import scale_map
from zonoenv.scenario import load
from controllers.abstraction.planner import OfflinePlanner
import inspect
name = sys.argv[2]
if name == "paper":
    scenario = load("paper")
else:
    size, n = name.split(":")
    w, h = (float(v) for v in size.split("x"))
    scenario = scale_map(w, h, int(n), 0)
kwargs = {"progress": False}
if "workers" in inspect.signature(OfflinePlanner).parameters:
    kwargs["workers"] = 1
prof = cProfile.Profile()
t0 = time.perf_counter()
prof.enable()
planner = OfflinePlanner(scenario, **kwargs)
planner.plan_all(strict=False)
prof.disable()
total = time.perf_counter() - t0
stats = pstats.Stats(prof)
# (file:function, own time, cumulative time, [(caller, own time charged to that caller)])
name = lambda k: f"{k[0]}:{k[2]}"
rows = [
    (name(k), v[2], v[3], [(name(c), cv[2]) for c, cv in v[4].items()])
    for k, v in stats.stats.items()
]
print(json.dumps({"total_s": total, "functions": rows}))
"""


def part_of(where: str) -> str | None:
    """The offline stage's part that a ``file:function`` belongs to, None if none."""
    for part, fragments in PARTS:
        if any(f in where for f in fragments):
            return part
    return None


def attribute(functions: list) -> dict[str, float]:
    """Own time [s] by part. A function of no part (numpy, shapely, builtins) is charged
    to its callers in proportion to the time each caller spent in it, up the call graph
    until a part's function (``other`` at the top, or around a cycle)."""
    callers = {where: calls for where, _, _, calls in functions}
    memo: dict[str, dict[str, float]] = {}

    def shares(where: str) -> dict[str, float]:
        """The fractions of ``where``'s time that belong to each part."""
        if where in memo:
            return memo[where]
        part = part_of(where)
        up = [(c, t) for c, t in callers.get(where, []) if t > 0]
        total = sum(t for _, t in up)
        if part is not None or total <= 0:
            memo[where] = {part or "other": 1.0}
            return memo[where]
        memo[where] = {"other": 1.0}  # a cycle back to here counts as other
        out: dict[str, float] = {}
        for caller, t in up:
            for p, f in shares(caller).items():
                out[p] = out.get(p, 0.0) + f * t / total
        memo[where] = out
        return out

    parts: dict[str, float] = {}
    for where, tottime, _, _ in functions:
        for p, f in shares(where).items():
            parts[p] = parts.get(p, 0.0) + f * tottime
    return parts


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--map", default="40x25:12", help="paper, or WxH:ROBOTS (default 40x25:12)")
    ap.add_argument("--code", default=None, help="source tree to profile (default: this one)")
    ap.add_argument("--top", type=int, default=15, help="functions listed (default 15)")
    ap.add_argument("--out", default=str(RESULTS / "offline_profile.json"))
    args = ap.parse_args()
    env = {**os.environ, "ZONOENV_PROGRESS": "0"}
    if args.code:
        env["PYTHONPATH"] = os.pathsep.join([args.code, env.get("PYTHONPATH", "")])
    with tempfile.TemporaryDirectory(prefix="zonoenv-profile-") as tmp:
        env["ZONOENV_CACHE"] = tmp
        cmd = [sys.executable, "-c", CHILD, str(Path(__file__).parent), args.map]
        # (run from the temp folder: ``python -c`` puts the working folder first on the path)
        out = subprocess.run(cmd, env=env, cwd=tmp, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        sys.exit(f"profile failed:\n{out.stderr[-3000:]}")
    data = json.loads(out.stdout.strip().splitlines()[-1])
    parts = attribute(data["functions"])
    profiled = sum(parts.values())
    print(f"cold offline stage of {args.map}, one core: {data['total_s']:.1f} s")
    print(f"{'part':28s} {'own time [s]':>12s} {'share':>7s}")
    for part, sec in sorted(parts.items(), key=lambda kv: -kv[1]):
        print(f"{part:28s} {sec:12.2f} {sec / profiled:7.1%}")
    print(f"\ntop {args.top} functions by own time")
    for where, tottime, cum, _ in sorted(data["functions"], key=lambda r: -r[1])[: args.top]:
        print(f"{tottime:8.2f} s  (cumulative {cum:7.2f} s)  {where[-90:]}")
    result = {
        "map": args.map,
        "code": args.code or str(ROOT),
        "total_s": data["total_s"],
        "parts_s": parts,
        "top": [r[:3] for r in sorted(data["functions"], key=lambda r: -r[1])[: args.top]],
        "load_average": os.getloadavg(),
        "date_utc": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M"),
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
