"""``zonoenv bench``: benchmark policies on scenarios, resumably, on a process pool or Ray.

Example::

    zonoenv bench --scenarios paper,crossing,circle_swap:n=8,random:n_robots=10 \\
        --policies abstraction,offline,gotogoal,cbf,ppo --episodes 20 --seed 0 \\
        --workers 2 --backend process --out bench_results

Rerunning the same command after an interruption runs only the missing
episodes. A rerun into the same ``--out`` with other scenarios, policies or
``-k`` (same seed and env options) merges: the tables, summary and plots
cover every episode stored there. Exit status: 0 when every episode ran, 1
when some failed (they are listed in the summary), 2 for bad options or a
folder in use, 130 when interrupted.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import warnings
from pathlib import Path

from controllers.evaluation.config import (
    DEFAULT_START_NOISE,
    DEFAULT_START_TIME_JITTER,
    SweepConfig,
    split_names,
)
from controllers.evaluation.errors import BenchError
from controllers.evaluation.policies import POLICIES, POLICY_PATH_ENV
from controllers.evaluation.store import BenchWarning

DEFAULT_SCENARIOS = "paper,crossing,corridor_swap,circle_swap:n=8,random:n_robots=10"


def _floats(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected numbers separated by commas, got {text!r}"
        ) from None
    if len(values) == 1:
        values = values * 3
    return values


def build_parser(prog: str) -> argparse.ArgumentParser:
    """The parser of ``zonoenv bench``."""
    parser = argparse.ArgumentParser(
        prog=prog,
        description="Benchmark policies on scenarios: per-episode and per-robot CSV tables, a "
        "Markdown summary with 95% intervals, and plots, under --out. Resumable: rerun the "
        "same command to finish an interrupted sweep. A rerun into the same --out with other "
        "--scenarios, --policies or --episodes MERGES: it runs only what is missing, and the "
        "tables, summary and plots cover every episode stored in the folder (nothing is "
        "dropped; delete the folder or give another --out to start afresh). A rerun with "
        "another --seed or other env options (--start-noise, --start-time-jitter, "
        "--max-cycles, --collisions, --clip-actions, --stall-steps) is refused. One bench at a "
        "time per --out (a lock file names the PID using it). Stored episode files that do "
        "not match their episode (copied, edited, corrupt) are computed again, with a warning. "
        "Exit status: 0 all episodes ran, 1 some failed (listed in the summary), 2 bad options "
        "or a folder in use, 130 interrupted.",
    )
    parser.add_argument(
        "--scenarios",
        action="append",
        help="comma-separated scenario names, inline forms (circle_swap:n=8, "
        "random:n_robots=10: a new layout per episode unless seed= is given) or .toml paths "
        f"(default {DEFAULT_SCENARIOS})",
    )
    parser.add_argument(
        "--policies",
        action="append",
        help=f"comma-separated policy specs: {', '.join(POLICIES)}, a name with keyword "
        "arguments (cbf:gamma=2.0,margin=0.05), package.module:Factory or "
        "path/to/file.py:Factory (optionally :key=value,...), or a name registered in the "
        f"entry-point group zonoenv.policies (default {','.join(POLICIES)})",
    )
    parser.add_argument(
        "--policy-path",
        action="append",
        default=None,
        metavar="PATH",
        help="a folder (or a .py file, for its folder) where --policies modules are "
        "imported from, in the driver and every worker (no PYTHONPATH needed); repeatable",
    )
    parser.add_argument(
        "--episodes",
        "-k",
        type=int,
        default=20,
        help="episodes K per scenario and policy (default 20)",
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="sweep seed S; episode seeds derive from it (default 0)"
    )
    parser.add_argument(
        "--workers",
        "-w",
        type=int,
        default=None,
        help="worker processes / Ray CPUs (default: all CPUs)",
    )
    parser.add_argument("--backend", default="process", help="process (default) or ray")
    parser.add_argument(
        "--synth-workers",
        default=None,
        metavar="SPEC",
        help="where an episode's offline stage synthesises its local controllers: 1 (default: "
        "in the episode's own worker), N worker processes, auto (every core), ray or "
        "ray:ADDRESS (sets ZONOENV_WORKERS for the workers)",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="Ray cluster address, e.g. ray://head:10001 or auto; its workers need zonoenv "
        "installed (default: start a local Ray with --workers CPUs)",
    )
    parser.add_argument(
        "--out", default="bench_results", help="output folder (default bench_results)"
    )
    parser.add_argument(
        "--start-noise",
        type=_floats,
        default=DEFAULT_START_NOISE,
        help="start-pose noise std: x,y,theta [m,m,rad], or one number for all "
        "(default 0.02,0.02,0.02)",
    )
    parser.add_argument(
        "--start-time-jitter",
        type=float,
        default=DEFAULT_START_TIME_JITTER,
        help="[s] start times move by up to this either way (default 0.5)",
    )
    parser.add_argument(
        "--max-cycles", type=int, default=None, help="truncate episodes after this many steps"
    )
    parser.add_argument(
        "--collisions",
        default="stop",
        help="stop (default): a robot that collides stops there and fails, as the env does; "
        "continue: it goes on and every new contact counts",
    )
    parser.add_argument(
        "--trajectories",
        type=int,
        default=1,
        help="store the trajectories of the first N episodes, for the figures (default 1)",
    )
    parser.add_argument(
        "--stall-steps",
        type=int,
        default=10,
        help="steps without motion that make a timed-out robot stalled (default 10)",
    )
    parser.add_argument(
        "--clip-actions",
        action="store_true",
        help="the env clips out-of-bound actions instead of raising ActionError (its "
        "clip_actions option; an env option: a folder made without it is refused)",
    )
    parser.add_argument(
        "--retry-errors", action="store_true", help="rerun episodes that failed before"
    )
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")
    parser.add_argument(
        "--quiet", "-q", action="store_true", help="no progress bar, no printed summary"
    )
    return parser


def config_from_args(args: argparse.Namespace) -> SweepConfig:
    """The :class:`SweepConfig` of parsed arguments (not yet validated)."""
    return SweepConfig(
        scenarios=split_names(args.scenarios or DEFAULT_SCENARIOS),
        policies=split_names(args.policies or ",".join(POLICIES)),
        episodes=args.episodes,
        seed=args.seed,
        workers=args.workers,
        backend=args.backend,
        address=args.address,
        start_noise=tuple(args.start_noise),
        start_time_jitter=args.start_time_jitter,
        max_cycles=args.max_cycles,
        collisions=args.collisions,
        trajectories=args.trajectories,
        stall_steps=args.stall_steps,
        retry_errors=args.retry_errors,
        clip_actions=bool(getattr(args, "clip_actions", False)),
    )


def set_policy_path(paths: list[str] | None) -> None:
    """Add the ``--policy-path`` folders to ``ZONOENV_POLICY_PATH`` (the workers inherit it).

    Raises:
        BenchError: a path that is neither a folder nor a ``.py`` file.
    """
    folders = []
    for text in paths or ():
        path = Path(text).expanduser().resolve()
        if path.is_file() and path.suffix == ".py":
            path = path.parent
        elif not path.is_dir():
            raise BenchError(f"--policy-path {text!r}: not a folder or a .py file")
        folders.append(str(path))
    if folders:
        old = [p for p in os.environ.get(POLICY_PATH_ENV, "").split(os.pathsep) if p]
        os.environ[POLICY_PATH_ENV] = os.pathsep.join(dict.fromkeys([*folders, *old]))


def set_synth_workers(spec: str | None) -> None:
    """Check ``--synth-workers`` and pass it to the workers as ``ZONOENV_WORKERS``.

    Raises:
        BenchError: a spec that :meth:`~controllers.abstraction.workers.Workers.parse`
            refuses (the message names the option and the value).
    """
    if spec is None:
        return
    from controllers.abstraction.workers import ENV_VAR, Workers
    from controllers.errors import ControllerError

    try:
        Workers.parse(spec, source="--synth-workers")
    except ControllerError as err:
        raise BenchError(str(err)) from None
    os.environ[ENV_VAR] = spec.strip()


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Bench warnings as one line on stderr, without the source location."""
    if issubclass(category, BenchWarning):
        print(f"zonoenv bench: warning: {message}", file=file or sys.stderr)
    else:
        _default_showwarning(message, category, filename, lineno, file, line)


_default_showwarning = warnings.showwarning


def main(args: argparse.Namespace) -> int:
    """Run ``zonoenv bench``; returns the exit status."""
    from controllers.evaluation.sweep import run_sweep

    config = config_from_args(args)
    command = (
        "zonoenv bench " + " ".join(shlex.quote(a) for a in sys.argv[2:])
        if len(sys.argv) > 2
        else None
    )
    warnings.showwarning = _show_warning
    try:
        set_policy_path(getattr(args, "policy_path", None))
        set_synth_workers(getattr(args, "synth_workers", None))
        result = run_sweep(
            config,
            args.out,
            progress=False if args.quiet else None,
            plots=not args.no_plots,
            command=command,
            stream=None if args.quiet else sys.stdout,
        )
    except BenchError as err:
        print(f"zonoenv bench: {err}", file=sys.stderr)
        return 2
    except MemoryError:
        print(
            f"zonoenv bench: out of memory (the process's address-space or memory limit is "
            f"too small for this sweep); finished episodes are stored under {args.out}: rerun "
            "with more memory, fewer --workers or --no-plots",
            file=sys.stderr,
        )
        return 2
    except KeyboardInterrupt:
        print(
            f"\nzonoenv bench: interrupted; finished episodes are stored under {args.out}. "
            "Run the same command again to finish the sweep.",
            file=sys.stderr,
        )
        return 130
    finally:
        warnings.showwarning = _default_showwarning
    print(
        f"zonoenv bench: {len(result.records)} episode(s) ({result.computed} run now, "
        f"{result.errors} failed) in {result.wall_s:.1f} s; summary in {args.out}/summary.md",
        file=sys.stderr,
    )
    return 1 if result.errors else 0


__all__ = [
    "DEFAULT_SCENARIOS",
    "build_parser",
    "config_from_args",
    "main",
    "set_policy_path",
    "set_synth_workers",
]
