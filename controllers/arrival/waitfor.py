"""The wait-for graph of one step, and its deadlocks found exactly as cycles.

Nodes are robots; an edge ``a -> b`` says that ``a`` waits for ``b`` this step, with a
:class:`~controllers.arrival.directives.WaitReason`: its passage request waits for
``b``'s claim, it waits in file behind ``b``, it may not park before ``b`` has passed,
it shelters in a refuge until ``b`` has gone by, or it stood this step because ``b`` is in
the way of the path it wanted (the neighbours whose constraints its intention breaks).

A *deadlock* is a cycle whose every member stood still this step and the previous one:
then each member decided, twice in a row, against the others standing where they stand,
and none of them will move before another does. :func:`deadlocks` returns the strongly
connected components of the graph restricted to those robots that hold a cycle (Tarjan's
algorithm, linear in the edges); nothing here counts time.
"""

from __future__ import annotations

from collections.abc import Collection, Iterable
from dataclasses import dataclass

from controllers.arrival.directives import WaitReason


@dataclass(frozen=True)
class Wait:
    """One edge: ``robot`` waits for ``on`` because of ``reason``."""

    robot: str
    on: str
    reason: WaitReason


def deadlocks(edges: Iterable[Wait], still: Collection[str]) -> list[tuple[str, ...]]:
    """The deadlocks of one step: each a sorted tuple of robots (see the module docstring).

    Args:
        edges: the step's waits.
        still: the robots that stood still this step and the previous one.
    """
    succ: dict[str, set[str]] = {}
    for e in edges:
        if e.robot in still and e.on in still:
            succ.setdefault(e.robot, set()).add(e.on)
    return [tuple(sorted(c)) for c in _cyclic_components(succ)]


def _cyclic_components(succ: dict[str, set[str]]) -> list[set[str]]:
    """Strongly connected components of ``succ`` that contain a cycle (iterative Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    out: list[set[str]] = []
    counter = 0
    for root in sorted(succ):
        if root in index:
            continue
        work = [(root, iter(sorted(succ.get(root, ()))))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(succ.get(w, ())))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = set()
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.add(w)
                    if w == v:
                        break
                if len(comp) > 1 or v in succ.get(v, ()):
                    out.append(comp)
    return out


__all__ = ["Wait", "deadlocks"]
