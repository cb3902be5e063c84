"""The arrival layer: one mechanism above REG/DET that brings every robot home.

Resources on the route graph (passages used one direction at a time, goal cells held
once a robot parks, slots of shared goal regions), one ordering rule (first come first
served per passage, goal depth first in a file, robots that may not park yet last,
robots that gave way first), and deadlocks found exactly as cycles of a wait-for graph,
with one escalation. The argument and its conditions are in ``docs/arrival.md``.

Modules: :mod:`.target` (a robot's current target: the interface a task layer uses),
:mod:`.passages` (the map's passages), :mod:`.traversal` (a route's use of them),
:mod:`.board` (passage claims), :mod:`.parking` (goal cells), :mod:`.slots` (shared
goals), :mod:`.waitfor` (the wait-for graph), :mod:`.escalation`, :mod:`.replan` (new
plans), :mod:`.directives` and :mod:`.fleet` (what goes in and out of a step),
:mod:`.layer` (one step: decide, then commit), :mod:`.wiring` (the policy's side).
"""

from __future__ import annotations

from controllers._lazy import lazy_exports

_EXPORTS = {
    "ArrivalLayer": "controllers.arrival.layer",
    "Target": "controllers.arrival.target",
    "TargetKind": "controllers.arrival.target",
    "Hold": "controllers.arrival.directives",
    "Directive": "controllers.arrival.directives",
    "WaitReason": "controllers.arrival.directives",
    "Passage": "controllers.arrival.passages",
    "find_passages": "controllers.arrival.passages",
}

__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_exports("controllers.arrival", _EXPORTS, globals())
