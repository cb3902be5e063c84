"""LTLf tasks: robots whose mission is a temporal-logic formula over named regions.

A scenario's ``[[regions]]`` name boxes and polygons; a robot with ``task =
"F(pickup & F dropoff) & G !hazard"`` must produce a trace of region labels (one
per step, its start included; a region holds when the robot's centre lies in it,
closed) that satisfies the formula under the finite-trace semantics of LTLf. The
user-facing page is ``docs/tasks.md``.

================  ================================================================
``formula``       parsing with ``ltlf2dfa``'s parser; region-name rules
``mona``          formula -> DFA: ``ltlf2dfa``'s MONA program, run through MONA
``automaton``     :class:`TaskAutomaton`: transition table, live states, distances
``cache``         :func:`automaton`: the DFA of a formula, cached on disk and in memory
``labels``        :class:`RegionSet`: which regions hold at points (vectorised)
``faces``         :class:`Faces`: the free space cut into faces of one label each
``product``       :class:`ProductGraph`: automaton x faces; the next target of a task
``check``         the task rules of scenario validation
``runtime``       :class:`TaskRuntime`: the env's automaton states, rewards, targets
================  ================================================================

Only ``zonoenv.tasks.cache.automaton`` needs ``ltlf2dfa`` and MONA (``pip install
'zonoenv[tasks]'`` and ``apt-get install mona``), and only for a formula that is not
in the cache yet.
"""

from __future__ import annotations

from zonoenv.tasks.automaton import TaskAutomaton
from zonoenv.tasks.cache import automaton
from zonoenv.tasks.faces import Faces
from zonoenv.tasks.formula import FormulaError, parse
from zonoenv.tasks.labels import RegionSet
from zonoenv.tasks.product import ProductGraph, Visit

__all__ = [
    "Faces",
    "FormulaError",
    "ProductGraph",
    "RegionSet",
    "TaskAutomaton",
    "Visit",
    "automaton",
    "parse",
]
