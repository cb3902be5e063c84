"""``zonoenv synth PROBLEM.toml --out CONTROLLER``: one reach-avoid problem, SCOTS's job.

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
from controllers.errors import ProblemError


def build_parser(prog: str = "zonoenv synth") -> argparse.ArgumentParser:
    """The command's argument parser."""
    p = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    p.add_argument("problem", help="PROBLEM.toml")
    p.add_argument("--out", required=True, help="controller file to write")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    return p


def main(args: argparse.Namespace) -> int:
    """Run the command; returns the exit status (2 for a bad problem or output path).

    Before any work: temp files that an earlier, killed run left beside ``--out``
    are removed, and the problem's memory estimate is checked against the limit
    (``ZONOENV_MEMORY_LIMIT``); a problem over it, or with posts too wide for the
    solver, is refused with one line naming the key.
    """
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
    return 0
