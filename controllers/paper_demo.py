"""``zonoenv demo``: the paper's example in one command, writing its Fig. 1.

Runs the scenario twice in the environment: every robot under its offline
controller alone (``OfflineController``; collisions are only reported, so
the dotted curves show where each robot would have gone), then the fleet under
the online REG/DET controller (``AbstractionController``). Prints what
happened and writes ``OUT/<scenario>_fig1.png`` (and, with ``--gif``, an
animation of the online run), always inside the folder ``OUT``: the scenario's
name is made safe for a file name (:func:`zonoenv.files.safe_stem`). The first
run synthesises the offline controllers (about ten seconds for ``paper``, with
a progress bar); later runs load them from the cache.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from controllers.base import run_episode
from controllers.figures import animate, figure1
from controllers.policies import AbstractionController, OfflineController
from zonoenv.files import output_path
from zonoenv.scenario import load

if TYPE_CHECKING:
    from controllers.coordination.messages import EventLog


def build_parser(prog: str = "zonoenv demo") -> argparse.ArgumentParser:
    """The command's argument parser."""
    p = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="paper", help="scenario name or path (default: paper)")
    p.add_argument("--out", default="out", help="output folder (default: out)")
    p.add_argument("--seed", type=int, default=0, help="episode seed (default: 0)")
    p.add_argument("--gif", action="store_true", help="also write an animation of the online run")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    return p


def _outcome(rec: dict) -> tuple[int, int, dict[str, float]]:
    final = rec["final"]
    reached = {a: round(float(i["time"]), 1) for a, i in final.items() if i.get("reached")}
    robots = {frozenset((c["agent"], c["other"])) for c in rec["collisions"]}
    return len(reached), len(robots), reached


def timeline(log: EventLog) -> list[str]:
    """The online run's detections and DET spells as printable lines: per robot, each
    ``detect`` event's time [s] and neighbour, and the intervals [s] it spent in DET mode
    (the paper's Fig. 1 reports the detection times: 8.4 s and 15 s)."""
    detections: dict[str, list[str]] = {}
    for e in log.events:
        if e["kind"] == "detect":
            with_ = f" ({e['neighbour']})" if e["neighbour"] else ""
            detections.setdefault(e["robot"], []).append(f"{e['time']:.1f}{with_}")
    spells: dict[str, list[tuple[float, float]]] = {}
    robots = sorted({r for modes in log.modes for r in modes})
    for robot in robots:
        start = last = None
        for time_s, modes in zip(log.times, log.modes, strict=True):
            if modes.get(robot) == "DET":
                start = time_s if start is None else start
                last = time_s
            elif start is not None:
                spells.setdefault(robot, []).append((start, last))
                start = None
        if start is not None:
            spells.setdefault(robot, []).append((start, last))
    det = {r: ", ".join(f"{a:.1f}-{b:.1f}" for a, b in v) for r, v in spells.items()}
    found = "; ".join(f"{r} at {', '.join(v)}" for r, v in sorted(detections.items()))
    spent = "; ".join(f"{r} {v}" for r, v in sorted(det.items()))
    return [f"  detections [s]: {found or 'none'}", f"  DET mode [s]: {spent or 'none'}"]


def main(args: argparse.Namespace) -> int:
    """Run the demo; returns the exit status."""
    import zonoenv

    scenario = load(args.scenario)
    progress = None if not args.quiet else False
    t0 = time.perf_counter()
    offline_env = zonoenv.parallel_env(scenario, terminate_on_collision=False)
    offline = OfflineController(progress=progress)
    rec_off = run_episode(offline_env, offline, seed=args.seed)
    online_env = zonoenv.parallel_env(scenario)
    online = AbstractionController(offline=offline)
    rec_on = run_episode(online_env, online, seed=args.seed)
    n = scenario.n_robots
    r_off, c_off, _ = _outcome(rec_off)
    r_on, c_on, arrive = _outcome(rec_on)
    log = online.log
    out = Path(args.out)
    path = figure1(
        scenario,
        online.planner.covering.polygons,
        rec_off,
        rec_on,
        log.events,
        output_path(out, f"{scenario.name}_fig1", ".png"),
    )
    print(f"{scenario.name}: {n} robots, {online.planner.covering.m} zonotopes")
    print(f"  offline controllers alone: {r_off}/{n} reach their goals, {c_off} colliding pair(s)")
    print(
        f"  online REG/DET controller: {r_on}/{n} reach their goals, {c_on} collision(s); "
        f"{log.count('detect')} detections, {log.count('resolve')} DET resolutions, "
        f"{log.count('stop')} stops, {log.count('deadlock')} deadlocks"
    )
    print(f"  arrival times [s]: {arrive}")
    for line in timeline(log):
        print(line)
    print(f"  ({time.perf_counter() - t0:.1f} s)")
    if args.gif:
        gif = animate(scenario, rec_on, output_path(out, f"{scenario.name}_online", ".gif"))
        print(f"wrote {gif}")
    print(f"wrote {path}")
    return 0 if (r_on == n and c_on == 0) else 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main(build_parser().parse_args()))
