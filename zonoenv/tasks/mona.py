"""Formula to automaton: ``ltlf2dfa`` writes the formula as a MONA program, MONA builds
the minimal DFA, and this module reads MONA's printed automaton into a
:class:`~zonoenv.tasks.automaton.TaskAutomaton`.

``ltlf2dfa.to_dfa`` is not used: it writes its MONA file into its own package
folder (two processes would overwrite each other's, and an installed package may
not be writable), runs MONA through a shell and returns Graphviz text with
guards simplified by sympy. Here the program text comes from
``ltlf2dfa.base.MonaProgram`` (the library's translation of LTLf into MONA's
logic), MONA runs on a private temporary file without a shell, and its
transition lines (``State 3: X10 -> state 5``: one character per free variable,
``X`` for either value) are expanded into the full table with numpy.

MONA's automaton has an extra state 0 that every letter leaves for state 1 (the
state before the first position); it is dropped, so state ``k`` here is MONA's
``k + 1``. An unsatisfiable formula comes back as MONA's one-state automaton with no
accepting state, which is read as such.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile

import numpy as np

from zonoenv.errors import DependencyNotInstalled, ZonoEnvError
from zonoenv.tasks.automaton import TaskAutomaton
from zonoenv.tasks.formula import INSTALL_HINT, ParsedFormula

MONA_TIMEOUT = 120.0
"""[s] a guard against a hung MONA process only (the task formulas MONA gets are bounded
in size, :data:`~zonoenv.tasks.formula.MAX_ATOMS` and
:data:`~zonoenv.tasks.formula.MAX_FORMULA_CHARS`, and take tens of milliseconds): past it
the translation fails with :class:`TaskTranslationError`, it never returns another result."""

_FREE = re.compile(r"^DFA for formula with free variables:(.*)$", re.MULTILINE)
_ACCEPTING = re.compile(r"^Accepting states:(.*)$", re.MULTILINE)
_INITIAL = re.compile(r"^Initial state:\s*(\d+)\s*$", re.MULTILINE)
_TRANSITION = re.compile(r"^State (\d+):\s*([01X]*)\s*->\s*state (\d+)\s*$", re.MULTILINE)


class TaskTranslationError(ZonoEnvError, RuntimeError):
    """MONA failed or printed something this module cannot read."""


def mona_path() -> str:
    """The MONA executable on ``PATH``.

    Raises:
        DependencyNotInstalled: MONA is not installed.
    """
    path = shutil.which("mona")
    if path is None:
        raise DependencyNotInstalled(f"LTLf tasks need the MONA tool on PATH: {INSTALL_HINT}")
    return path


def mona_program(parsed: ParsedFormula) -> str:
    """The MONA program of ``parsed`` (``ltlf2dfa``'s translation)."""
    from ltlf2dfa.base import MonaProgram

    return MonaProgram(parsed.tree).mona_program()


def run_mona(program: str) -> str:
    """MONA's printed automaton of ``program`` (``mona -q -u -w``, as ``ltlf2dfa`` runs it)."""
    exe = mona_path()
    with tempfile.TemporaryDirectory(prefix="zonoenv-mona-") as folder:
        path = os.path.join(folder, "task.mona")
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(program)
        try:
            done = subprocess.run(
                [exe, "-q", "-u", "-w", path],
                capture_output=True,
                text=True,
                timeout=MONA_TIMEOUT,
                check=False,
            )
        except subprocess.TimeoutExpired:
            raise TaskTranslationError(f"MONA did not finish within {MONA_TIMEOUT:g} s") from None
    if done.returncode != 0:
        raise TaskTranslationError(
            f"MONA exited with status {done.returncode}: {done.stderr.strip()[:500]}"
        )
    return done.stdout


def read_mona(output: str, atoms: tuple[str, ...], formula: str) -> TaskAutomaton:
    """The automaton MONA printed, over letters of ``atoms`` (bit ``j`` is ``atoms[j]``).

    Raises:
        TaskTranslationError: the text is not a MONA automaton of these atoms.
    """
    free = _FREE.search(output)
    accepting = _ACCEPTING.search(output)
    initial = _INITIAL.search(output)
    if free is None or accepting is None or initial is None or int(initial.group(1)) != 0:
        raise TaskTranslationError(f"cannot read MONA's output for {formula!r}")
    names = [v.lower() for v in free.group(1).split()]
    unknown = sorted(set(names) - set(atoms))
    if unknown:
        raise TaskTranslationError(f"MONA names variables {unknown} not in the atoms {atoms}")
    bit = [atoms.index(v) for v in names]
    lines = [(int(a), g, int(b)) for a, g, b in _TRANSITION.findall(output)]
    accepted = [int(s) for s in accepting.group(1).split()]
    n_mona = 1 + max([max(a, b) for a, _, b in lines] + accepted, default=0)
    accept = np.zeros(n_mona, dtype=bool)
    accept[accepted] = True
    letters = np.arange(1 << len(atoms), dtype=np.int64)
    table = np.full((n_mona, len(letters)), -1, dtype=np.int32)
    for src, guard, dst in lines:
        if len(guard) != len(names):
            raise TaskTranslationError(f"MONA guard {guard!r} does not match {names}")
        care = sum(1 << bit[p] for p, ch in enumerate(guard) if ch != "X")
        value = sum(1 << bit[p] for p, ch in enumerate(guard) if ch == "1")
        table[src, (letters & care) == value] = dst
    if (table < 0).any():
        raise TaskTranslationError(f"MONA's automaton of {formula!r} is not complete")
    if n_mona == 1:  # unsatisfiable: one rejecting state
        delta = np.zeros((1, len(letters)), dtype=np.int32)
        return TaskAutomaton(formula, atoms, delta, 0, np.zeros(1, dtype=bool))
    if not (table[0] == 1).all():
        raise TaskTranslationError(f"MONA's state 0 of {formula!r} does not lead to state 1")
    delta = np.ascontiguousarray(table[1:] - 1, dtype=np.int32)
    return TaskAutomaton(formula, atoms, delta, 0, accept[1:].copy())


def translate(parsed: ParsedFormula) -> TaskAutomaton:
    """The DFA of a parsed formula (``ltlf2dfa`` then MONA), uncached."""
    out = read_mona(run_mona(mona_program(parsed)), parsed.atoms, parsed.text)
    return TaskAutomaton(
        parsed.text, out.atoms, out.delta, out.initial, out.accepting, parsed.conjuncts
    )


__all__ = [
    "MONA_TIMEOUT",
    "TaskTranslationError",
    "mona_path",
    "mona_program",
    "read_mona",
    "run_mona",
    "translate",
]
