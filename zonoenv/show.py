"""The ``zonoenv show`` and ``zonoenv scenarios`` subcommands.

``zonoenv show SCENARIO --out FILE.png`` draws a scenario's map (workspace,
obstacles, starts, goals) with matplotlib and prints the file's path. Without
``--out`` (or with ``--out`` naming a folder) the file goes into that folder
(``out`` by default) under a name made safe from the scenario's name
(:func:`zonoenv.files.safe_stem`): a name from a file never chooses the folder.
``zonoenv scenarios`` lists the names that load without a path.
"""

from __future__ import annotations

import argparse
import io
import textwrap
from pathlib import Path

from zonoenv.errors import DependencyNotInstalled, ZonoEnvError
from zonoenv.fileio import atomic_write
from zonoenv.files import output_path
from zonoenv.scenario import Scenario, available, load


def build_parser(prog: str) -> argparse.ArgumentParser:
    """The parser of ``zonoenv show`` (or of ``zonoenv scenarios`` when ``prog`` ends so)."""
    if prog.endswith("scenarios"):
        parser = argparse.ArgumentParser(
            prog=prog, description="List the scenarios that load by name."
        )
        return parser
    parser = argparse.ArgumentParser(
        prog=prog,
        description="Draw a scenario's map, obstacles, starts and goals to a PNG.",
    )
    parser.add_argument(
        "scenario",
        help="a name (see 'zonoenv scenarios'; generators take inline parameters, "
        "e.g. circle_swap:n=6) or a path to a .toml file",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output PNG, or a folder for NAME.png (default: the folder out)",
    )
    parser.add_argument("--dpi", type=int, default=150, help="resolution (default 150)")
    parser.add_argument("--no-labels", action="store_true", help="omit robot and obstacle labels")
    return parser


def main(args: argparse.Namespace) -> int:
    """Run ``show`` or ``scenarios`` (``args.command``); returns the exit status."""
    if getattr(args, "command", "show") == "scenarios":
        return _list()
    try:
        scenario = load(args.scenario)
    except ZonoEnvError as err:
        print(f"zonoenv show: {err}")
        return 2
    out = map_path(scenario, args.out)
    path = save_map(scenario, out, dpi=args.dpi, labels=not args.no_labels)
    print(path)
    return 0


def map_path(scenario: Scenario, out: Path | None) -> Path:
    """Where ``show`` writes: ``out`` if it names a ``.png`` file, else a safe
    ``NAME.png`` inside the folder ``out`` (default ``out``)."""
    if out is not None and out.suffix.lower() == ".png" and not out.is_dir():
        return out
    return output_path(out if out is not None else Path("out"), scenario.name, ".png")


def save_map(scenario: Scenario, out: Path, *, dpi: int = 150, labels: bool = True) -> Path:
    """Draw ``scenario`` to the PNG ``out`` (parent folders are made); returns the path."""
    from zonoenv.plotting import draw_scenario, new_figure

    fig, ax = new_figure(scenario)
    draw_scenario(ax, scenario, labels=labels)
    ax.set_title(f"{scenario.name}: {scenario.n_robots} robot(s)")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return atomic_write(out, buf.getvalue())


def _list() -> int:
    for name in available():
        try:
            s = load(name)
        except DependencyNotInstalled as err:  # a task scenario without zonoenv[tasks]
            print(f"{name:<16} (needs an optional dependency: {err})")
            continue
        except ZonoEnvError as err:  # pragma: no cover - shipped scenarios are valid
            print(f"{name:<16} (invalid: {err})")
            continue
        first = s.description.split(". ")[0].strip().rstrip(".")
        short = textwrap.shorten(first, 68, placeholder=" ...")  # whole words only
        print(f"{name:<16} {s.n_robots:>3} robot(s)  {short}")
    return 0


__all__ = ["build_parser", "main", "map_path", "save_map"]
