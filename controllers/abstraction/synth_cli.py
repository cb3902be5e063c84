"""``zonoenv synth PROBLEM.toml --out CONTROLLER``: one reach-avoid problem, SCOTS's job.

``zonoenv synth --scenario NAME`` synthesises a scenario's whole offline stage
(every robot's route and local controllers) into the controller cache, with
``--workers`` choosing where (``auto``: every core, ``N``, ``ray``, ``ray:ADDRESS``; see
:mod:`controllers.abstraction.workers`), so that a later run of the scenario loads it.

``zonoenv synth --example`` solves the packaged 1 x 1 m SCOTS
problem and checks the result against SCOTS v0.2's, cell for cell
(:mod:`controllers.abstraction.reference`); ``--check REFERENCE.npz`` does the
check for any problem. Without ``--out`` the controller goes to
``out/<problem file's stem>.zctl`` (the folder is made), and the path is printed.

Reads a problem file (see :mod:`controllers.abstraction.problem`), builds the
abstraction, solves the reach-avoid game and writes the controller file
(:mod:`controllers.abstraction.store`). Load it back with
``controllers.abstraction.load(CONTROLLER)``; its ``.value`` is the value
function ``(n_x, n_y, n_theta)``, -1 where the target cannot be reached.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from controllers.abstraction.fileio import clean_stale_temps
from controllers.abstraction.problem import load_problem, synthesize
from controllers.abstraction.store import save
from controllers.errors import ControllerError, ProblemError


def build_parser(prog: str = "zonoenv synth") -> argparse.ArgumentParser:
    """The command's argument parser."""
    p = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    p.add_argument("problem", nargs="?", help="PROBLEM.toml (or --example)")
    p.add_argument(
        "--example",
        action="store_true",
        help="solve the packaged 1 x 1 m SCOTS problem and check it against SCOTS's result",
    )
    p.add_argument("--check", metavar="REFERENCE.npz", help="compare with a SCOTS value file")
    p.add_argument(
        "--out",
        default=None,
        help="controller file to write (default: out/<problem file's stem>.zctl)",
    )
    p.add_argument(
        "--scenario",
        metavar="NAME",
        help="instead: synthesise the offline stage of a scenario (a name, an inline form such "
        "as random:n_robots=10,seed=3, or a .toml file) into the controller cache",
    )
    p.add_argument(
        "--workers",
        default=None,
        metavar="SPEC",
        help="with --scenario: where the local controllers are solved: auto (every core, the "
        "default), N worker processes, 1 (this process), ray or ray:ADDRESS",
    )
    p.add_argument(
        "--cache",
        default=None,
        metavar="DIR",
        help="with --scenario: the controller cache folder (default ZONOENV_CACHE, else the "
        "user cache folder)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress output")
    return p


def main(args: argparse.Namespace) -> int:
    """Run the command; returns the exit status (2 for a bad problem or output path).

    Before any work: temp files that an earlier, killed run left beside ``--out``
    are removed, and the problem's memory estimate is checked against the limit
    (``ZONOENV_MEMORY_LIMIT``); a problem over it, or with posts too wide for the
    solver, is refused with one line naming the key.
    """
    if args.scenario is not None:
        if args.problem is not None or args.example or args.out or args.check:
            print(
                "zonoenv synth: --scenario takes no PROBLEM.toml, --example, --out or --check",
                file=sys.stderr,
            )
            return 2
        return _scenario(args)
    if args.workers is not None or args.cache is not None:
        print("zonoenv synth: --workers and --cache go with --scenario", file=sys.stderr)
        return 2
    if (args.problem is None) == (not args.example):
        print("zonoenv synth: give PROBLEM.toml or --example (not both)", file=sys.stderr)
        return 2
    if args.example:
        from controllers.abstraction.reference import EXAMPLE_PROBLEM, EXAMPLE_REFERENCE

        args.problem = str(EXAMPLE_PROBLEM)
        args.check = args.check or str(EXAMPLE_REFERENCE)
    chosen = args.out is not None
    if not chosen:
        from zonoenv.files import output_path

        args.out = str(output_path("out", Path(args.problem).stem, ".zctl"))
        Path("out").mkdir(exist_ok=True)
    out = Path(args.out)
    clean_stale_temps(out.parent if str(out.parent) else Path("."), out.name)
    try:
        problem = load_problem(args.problem)
        t0 = time.perf_counter()
        ctrl = synthesize(problem, progress=not args.quiet)
    except ProblemError as err:
        where = "" if err.source else f"{args.problem}: "
        print(f"zonoenv synth: {where}{err}", file=sys.stderr)
        return 2
    except ControllerError as err:  # e.g. a ZONOENV_MEMORY_LIMIT that is not a size
        print(f"zonoenv synth: {err}", file=sys.stderr)
        return 2
    if out.is_dir():
        print(f"zonoenv synth: --out {out}: is a folder, expected a file name", file=sys.stderr)
        return 2
    try:
        save(ctrl, out, producer={"problem": problem.to_dict()})
    except OSError as err:
        print(f"zonoenv synth: --out {out}: cannot be written ({err})", file=sys.stderr)
        return 2
    nx, ny, nt = problem.grid.shape
    if not args.quiet:
        print(
            f"grid {nx} x {ny} x {nt} = {nx * ny * nt} cells, {problem.inputs.size} inputs; "
            f"{ctrl.n_winning} winning cells, max value {int(ctrl.value_tyx.max())}, "
            f"{ctrl.meta['levels']} levels, {time.perf_counter() - t0:.2f} s; wrote {args.out}"
        )
    if not chosen:
        print(out)  # a path the user did not give: say where it went
    if args.check:
        return _check(ctrl, args.check)
    return 0


def _scenario(args: argparse.Namespace) -> int:
    """``--scenario``: the offline stage into the cache; 0 if every robot got a plan, 1 if
    some task is not realisable (each named), 2 for a bad scenario or option."""
    from controllers.abstraction.planner import OfflinePlanner
    from controllers.abstraction.store import ControllerCache
    from controllers.abstraction.workers import Workers
    from zonoenv.errors import ScenarioError
    from zonoenv.scenario import load

    try:
        scenario = load(args.scenario)
        workers = Workers.parse(args.workers or "auto", source="--workers")
        cache = ControllerCache(args.cache)
        t0 = time.perf_counter()
        planner = OfflinePlanner(scenario, cache=cache, progress=not args.quiet, workers=workers)
        plans = planner.plan_all(strict=False)
    except (ScenarioError, ControllerError) as err:
        print(f"zonoenv synth: {err}", file=sys.stderr)
        return 2
    stages = sum(len(p.stages) for p in plans if p is not None)
    print(
        f"{scenario.name}: {scenario.n_robots - len(planner.errors)} of {scenario.n_robots} "
        f"robots planned, {stages} stages; {cache.misses} controllers synthesised, "
        f"{cache.hits} loaded, {time.perf_counter() - t0:.1f} s; cache {cache.directory}"
    )
    for robot, err in sorted(planner.errors.items()):
        print(f"zonoenv synth: robot {robot}: {err}", file=sys.stderr)
    return 1 if planner.errors else 0


def _check(ctrl: object, reference: str) -> int:
    """Print how the value function compares with ``reference``; 0 if equal, 1 if not."""
    from controllers.abstraction.reference import compare_with_reference

    try:
        check = compare_with_reference(ctrl, reference)
    except (OSError, ValueError) as err:
        print(f"zonoenv synth: --check {reference}: {err}", file=sys.stderr)
        return 2
    if check.ok:
        print(
            f"check: value function equals {reference} cell for cell "
            f"({check.cells} cells, {check.winning} winning)"
        )
        return 0
    print(
        f"check: {check.differ} of {check.cells} cells differ from {reference}, "
        f"first [theta, y, x]: {list(check.first)}",
        file=sys.stderr,
    )
    return 1
