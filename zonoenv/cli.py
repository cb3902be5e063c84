"""The ``zonoenv`` command.

Each subcommand lives in its own module, imported only when it runs, so that
``zonoenv --help`` is instant and the environment package does not import the
controllers package at import time. A subcommand module provides
``build_parser(prog) -> argparse.ArgumentParser`` and ``main(args) -> int``.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence

# name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("controllers.paper_demo", "run the paper's example and write its figure (Fig. 1)"),
    "show": ("zonoenv.show", "draw a scenario's map, obstacles, starts and goals to a PNG"),
    "scenarios": ("zonoenv.show", "list the scenarios that load by name"),
    "synth": ("controllers.abstraction.synth_cli", "synthesise a reach-avoid controller"),
    "bench": ("controllers.evaluation.cli", "benchmark policies on scenarios"),
}


def _usage() -> str:
    width = max(len(n) for n in COMMANDS)
    lines = ["usage: zonoenv COMMAND [options]", "", "commands:"]
    lines += [f"  {n.ljust(width)}  {h}" for n, (_, h) in COMMANDS.items()]
    lines += ["", "Run 'zonoenv COMMAND --help' for a command's options."]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"zonoenv: unknown command {name!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    module = importlib.import_module(COMMANDS[name][0])
    parser = module.build_parser(f"zonoenv {name}")
    args = parser.parse_args(rest)
    args.command = name
    return int(module.main(args) or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
