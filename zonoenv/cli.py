"""The ``zonoenv`` command.

Each subcommand lives in its own module, imported only when it runs, so that
``zonoenv --help`` is instant and the environment package does not import the
controllers package at import time. A subcommand module provides
``build_parser(prog) -> argparse.ArgumentParser`` and ``main(args) -> int``.

Before a command does any work, the optional dependencies it needs (given its
options) are imported; a missing one prints one line naming the extra to
install (``pip install 'zonoenv[render]'``) and exits with status 2. Any other
error of the package (a bad scenario file, ...) also prints one line and exits 2.

Help texts are plain text: the reST markup that descriptions taken from
docstrings carry (````zonoenv synth````, ``:mod:`x```) is removed by
:func:`plain_text` before argparse prints them.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import sys
from collections.abc import Callable, Sequence

# name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("controllers.paper_demo", "run the paper's example and write its figure (Fig. 1)"),
    "show": ("zonoenv.show", "draw a scenario's map, obstacles, starts and goals to a PNG"),
    "scenarios": ("zonoenv.show", "list the scenarios that load by name"),
    "synth": ("controllers.abstraction.synth_cli", "synthesise a reach-avoid controller"),
    "bench": ("controllers.evaluation.cli", "benchmark policies on scenarios"),
}


# name -> the (module, extra) pairs it needs, given its parsed options
_Needs = Callable[[argparse.Namespace], list[tuple[str, str]]]
_MATPLOTLIB = ("matplotlib", "render")
EXTRAS: dict[str, _Needs] = {
    "demo": lambda args: [_MATPLOTLIB],
    "show": lambda args: [_MATPLOTLIB],
    "bench": lambda args: [] if getattr(args, "no_plots", False) else [_MATPLOTLIB],
}


def missing_extra(name: str, args: argparse.Namespace) -> str | None:
    """The one-line message for the first optional dependency of command ``name`` that
    does not import, or ``None`` when all do."""
    for module, extra in EXTRAS.get(name, lambda a: [])(args):
        try:
            importlib.import_module(module)
        except ImportError:
            hint = " (or run it with --no-plots)" if name == "bench" else ""
            return (
                f"zonoenv {name}: needs {module}, which is not installed; "
                f"install it with: pip install 'zonoenv[{extra}]'{hint}"
            )
    return None


_ROLE = re.compile(r":[a-z]+:`(~?)([^`]+)`")  # :mod:`a.b` -> a.b, :class:`~a.B` -> B
_LITERAL = re.compile(r"``([^`]+)``")  # ``x`` -> 'x'


def _role(match: re.Match[str]) -> str:
    short, name = match.groups()
    return name.rsplit(".", 1)[-1] if short else name


def plain_text(text: str | None) -> str | None:
    """``text`` without reST markup: roles become the bare name, literals 'quoted'."""
    if text is None:
        return None
    return _LITERAL.sub(r"'\1'", _ROLE.sub(_role, text))


def _plain_help(parser: argparse.ArgumentParser) -> None:
    """Make the parser's description, epilog and every option's help plain text."""
    parser.description = plain_text(parser.description)
    parser.epilog = plain_text(parser.epilog)
    for action in parser._actions:
        if isinstance(action.help, str):
            action.help = plain_text(action.help)


def _usage() -> str:
    width = max(len(n) for n in COMMANDS)
    lines = ["usage: zonoenv [--version] COMMAND [options]", "", "commands:"]
    lines += [f"  {n.ljust(width)}  {h}" for n, (_, h) in COMMANDS.items()]
    lines += ["", "Run 'zonoenv COMMAND --help' for a command's options."]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0 if argv else 2
    if argv[0] in ("-V", "--version"):
        from zonoenv import __version__

        print(f"zonoenv {__version__}")
        return 0
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"zonoenv: unknown command {name!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    from zonoenv.errors import DependencyNotInstalled, ZonoEnvError

    try:
        module = importlib.import_module(COMMANDS[name][0])
    except DependencyNotInstalled as err:
        print(f"zonoenv {name}: {err}", file=sys.stderr)
        return 2
    parser = module.build_parser(f"zonoenv {name}")
    _plain_help(parser)
    args = parser.parse_args(rest)
    args.command = name
    problem = missing_extra(name, args)
    if problem:
        print(problem, file=sys.stderr)
        return 2
    try:
        return int(module.main(args) or 0)
    except ZonoEnvError as err:  # bad input the command did not report itself
        print(f"zonoenv {name}: {err}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader went away (`zonoenv scenarios | head`): not an error
        # point stdout at devnull so the interpreter's final flush does not raise again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
