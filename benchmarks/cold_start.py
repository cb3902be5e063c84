"""Cold start (issue 21): a whole process, from nothing to the first action, abstraction vs CBF.

Each run is a fresh ``python`` process with an empty controller cache
(``ZONOENV_CACHE``) and an empty numba cache (``NUMBA_CACHE_DIR``): it imports
zonoenv, makes the env, resets it, builds the policy, calls ``policy.reset`` and
one ``policy.act``, and reports the time of each part. The policies run
interleaved (CBF, abstraction, abstraction on one core, CBF, ...), so that load
on the machine affects every side alike; the table has the medians.

Rows:

* ``cbf``: ``CBFController`` (the reference: the same process with another policy);
* ``abstraction``: ``AbstractionController()`` with its defaults (synthesis on
  every core);
* ``abstraction_1core``: the same with ``workers=1`` (everything in one process).

``--warm-numba`` keeps one numba cache for all runs (compiled once, as after a
first run), to show what compilation costs.

``--baseline DIR`` runs every policy a second time with the code of the checkout
``DIR`` (another tree: a commit exported with ``git archive``), interleaved with this
one's runs, for a before / after in the same load; its rows are suffixed ``@base``.
Each child also reports ``cpu_first``, the CPU time of its own threads up to the
first action (``time.process_time``; the workers' is in ``process_cpu``).

Usage::

    python benchmarks/cold_start.py                  # paper, 5 runs of each
    python benchmarks/cold_start.py --runs 9 --scenario paper
    python benchmarks/cold_start.py --runs 3 --baseline /tmp/before --out OUT.json

Prints a table and writes ``benchmarks/results/cold_start.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"

CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
import zonoenv
t1 = time.perf_counter()
env = zonoenv.parallel_env(sys.argv[1])
obs, infos = env.reset(seed=0)
t2 = time.perf_counter()
if sys.argv[2] == "cbf":
    from controllers.baselines import CBFController
    policy = CBFController()
else:
    from controllers import AbstractionController
    policy = AbstractionController(workers=None if sys.argv[2] == "abstraction" else 1)
t3 = time.perf_counter()
policy.reset(env, seed=0)
t4 = time.perf_counter()
actions = policy.act(obs, infos)
t5 = time.perf_counter()
c5 = time.process_time()
assert set(actions) == set(env.agents)
print(json.dumps({"import": t1 - t0, "env": t2 - t1, "policy_import": t3 - t2,
                  "reset": t4 - t3, "act": t5 - t4, "to_first_action": t5 - t0,
                  "cpu_first": c5}))
"""

POLICIES = ("cbf", "abstraction", "abstraction_1core")


def one_run(
    scenario: str, policy: str, numba_dir: str | None, tree: Path = ROOT
) -> dict[str, float]:
    """One whole process with the code of checkout ``tree``; its parts [s], its wall
    time from start to exit (``process``) and the CPU time of it and its workers
    (``process_cpu``, less sensitive to load)."""
    with tempfile.TemporaryDirectory(prefix="zonoenv-cold-") as tmp:
        env = {
            **os.environ,
            "ZONOENV_CACHE": str(Path(tmp) / "controllers"),
            "NUMBA_CACHE_DIR": numba_dir or str(Path(tmp) / "numba"),
            "ZONOENV_PROGRESS": "0",
            "SDL_VIDEODRIVER": "dummy",
            "PYTHONPATH": os.pathsep.join(
                [str(tree)] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else [])
            ),
        }
        env.pop("ZONOENV_WORKERS", None)
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        out = subprocess.run(
            [sys.executable, "-c", CHILD, scenario, policy],
            env=env,
            cwd=str(tree),
            capture_output=True,
            text=True,
            check=False,
        )
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode != 0:
        raise RuntimeError(f"{policy} on {scenario} ({tree}) failed:\n{out.stderr[-3000:]}")
    parts = json.loads(out.stdout.strip().splitlines()[-1])
    parts["process"] = wall
    parts["process_cpu"] = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return parts


def _shown_args() -> list[str]:
    """The command line's arguments without ``--out`` and its value (a local path)."""
    args, skip = [], False
    for a in sys.argv[1:]:
        if skip:
            skip = False
        elif a == "--out":
            skip = True
        elif not a.startswith("--out="):
            args.append(a)
    return args


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="paper")
    ap.add_argument("--runs", type=int, default=5, help="runs of each policy (default 5)")
    ap.add_argument("--warm-numba", action="store_true", help="one numba cache for all runs")
    ap.add_argument("--baseline", help="another checkout, run interleaved (rows NAME@base)")
    ap.add_argument("--out", default=str(RESULTS / "cold_start.json"))
    args = ap.parse_args()
    trees = {"": ROOT}
    if args.baseline:
        base = Path(args.baseline).resolve()
        if not (base / "controllers").is_dir() or not (base / "zonoenv").is_dir():
            ap.error(f"--baseline: {base} is not a checkout (no controllers/, zonoenv/)")
        trees["@base"] = base
    rows = [p + t for p in POLICIES for t in trees]
    load_before = os.getloadavg()
    numba_dir = tempfile.mkdtemp(prefix="zonoenv-numba-") if args.warm_numba else None
    if numba_dir:  # compile once, untimed
        for policy in ("cbf", "abstraction_1core"):
            one_run(args.scenario, policy, numba_dir)
    runs: dict[str, list[dict[str, float]]] = {r: [] for r in rows}
    for k in range(args.runs):
        for policy in POLICIES:
            for suffix, tree in trees.items():
                row = policy + suffix
                runs[row].append(one_run(args.scenario, policy, numba_dir, tree))
                print(
                    f"run {k + 1}/{args.runs} {row:23s} process {runs[row][-1]['process']:.2f} s",
                    file=sys.stderr,
                    flush=True,
                )
    keys = ("import", "env", "policy_import", "reset", "act", "to_first_action", "process")
    keys += ("process_cpu", "cpu_first")
    medians = {
        r: {k: statistics.median(x.get(k, 0.0) for x in runs[r]) for k in keys} for r in rows
    }

    def cbf_of(row: str) -> str:
        return "cbf" + row[row.index("@") :] if "@" in row else "cbf"

    def ratio(key: str) -> dict[str, float]:
        return {
            r: medians[r][key] / medians[cbf_of(r)][key] for r in rows if not r.startswith("cbf")
        }

    ratios, cpu_ratios = ratio("process"), ratio("process_cpu")
    first_ratios = ratio("to_first_action")
    print(f"\ncold start, {args.scenario}, medians of {args.runs} interleaved runs [s]")
    heads = "".join(f"{k:>16s}" for k in keys)
    print(f"{'policy':23s}{heads}{'vs cbf':>10s}{'cpu vs cbf':>11s}")
    for r in rows:
        line = "".join(f"{medians[r][k]:16.2f}" for k in keys)
        print(f"{r:23s}{line}{ratios.get(r, 1.0):10.2f}{cpu_ratios.get(r, 1.0):11.2f}")
    print("(target: process within 1.5x of cbf)")
    result = {
        "scenario": args.scenario,
        "runs": args.runs,
        "numba_cache": "one warm cache" if numba_dir else "empty per run",
        "medians_s": medians,
        "process_ratio_vs_cbf": ratios,
        "process_cpu_ratio_vs_cbf": cpu_ratios,
        "to_first_action_ratio_vs_cbf": first_ratios,
        "baseline": str(trees["@base"]) if "@base" in trees else None,
        "all_runs": runs,
        "machine": {
            "platform": platform.platform(),
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
            "load_average_before": load_before,
            "load_average_after": os.getloadavg(),
        },
        "command": "python benchmarks/cold_start.py" + "".join(f" {a}" for a in _shown_args()),
        "date_utc": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M"),
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
