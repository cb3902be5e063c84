"""The deterministic finite automaton of a task formula, as arrays.

A *letter* is the set of regions that hold at one step, encoded as an integer
whose bit ``j`` is set iff ``atoms[j]`` holds; a *trace* is one letter per step,
the start included. :class:`TaskAutomaton` reads letters with a transition
table ``delta[state, letter]`` (``2**len(atoms)`` columns), from ``initial``
before any letter; a trace satisfies the formula iff the state after its last
letter is ``accepting``. The table comes from MONA through ``ltlf2dfa``
(:mod:`zonoenv.tasks.mona`); nothing here translates formulas.

Derived (each a small graph search over the table, computed once):

* ``live``: states from which some continuation reaches an accepting state; a
  trace that reaches a state that is not live can never satisfy the formula
  (the robot has *failed*);
* ``distance``: least number of further letters to an accepting state
  (0 when accepting, ``-1`` when not live), the "steps left" of a reward machine.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray


@dataclass(frozen=True, eq=False)
class TaskAutomaton:
    """A task formula's DFA over letters of its atoms.

    Attributes:
        formula: the formula as written.
        atoms: the region names, sorted; bit ``j`` of a letter is ``atoms[j]``.
        delta: ``(n_states, 2**len(atoms))`` int32 transition table.
        initial: the state before the first letter.
        accepting: ``(n_states,)`` bool.
        conjuncts: the formula's top-level conjuncts (as the parser renders them).
    """

    formula: str
    atoms: tuple[str, ...]
    delta: NDArray[np.int32]
    initial: int
    accepting: NDArray[np.bool_]
    conjuncts: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        self.delta.flags.writeable = False
        self.accepting.flags.writeable = False

    @property
    def n_states(self) -> int:
        """Number of states."""
        return int(self.delta.shape[0])

    @property
    def n_letters(self) -> int:
        """``2**len(atoms)``."""
        return int(self.delta.shape[1])

    def letter(self, holding: set[str] | frozenset[str]) -> int:
        """The letter of the set of region names ``holding`` (names not in ``atoms`` ignored)."""
        return sum(1 << j for j, a in enumerate(self.atoms) if a in holding)

    def step(self, state: int, letter: int) -> int:
        """The state after reading ``letter`` in ``state``."""
        return int(self.delta[state, letter])

    def run(self, letters: ArrayLike) -> NDArray[np.int64]:
        """``(len(letters),)`` the states after each letter of a trace, from ``initial``."""
        out = np.empty(len(letters), dtype=np.int64)
        q = self.initial
        for k, a in enumerate(np.asarray(letters, dtype=np.int64).tolist()):
            q = int(self.delta[q, a])
            out[k] = q
        return out

    def accepts(self, letters: ArrayLike) -> bool:
        """Whether the (non-empty) trace ``letters`` satisfies the formula."""
        states = self.run(letters)
        return bool(len(states)) and bool(self.accepting[states[-1]])

    @cached_property
    def successors(self) -> list[NDArray[np.int64]]:
        """Per state, its distinct successor states (sorted)."""
        return [np.unique(row).astype(np.int64) for row in self.delta]

    @cached_property
    def live(self) -> NDArray[np.bool_]:
        """``(n_states,)`` states from which an accepting state can still be reached."""
        return self.distance >= 0

    @cached_property
    def distance(self) -> NDArray[np.int64]:
        """``(n_states,)`` least letters to an accepting state; 0 accepting, -1 never."""
        n = self.n_states
        preds: list[list[int]] = [[] for _ in range(n)]
        for q, succ in enumerate(self.successors):
            for p in succ.tolist():
                preds[p].append(q)
        dist = np.full(n, -1, dtype=np.int64)
        frontier = np.flatnonzero(self.accepting).tolist()
        dist[frontier] = 0
        d = 0
        while frontier:
            d += 1
            nxt = []
            for p in frontier:
                for q in preds[p]:
                    if dist[q] < 0:
                        dist[q] = d
                        nxt.append(q)
            frontier = nxt
        dist.flags.writeable = False
        return dist

    @cached_property
    def satisfiable(self) -> bool:
        """Whether some non-empty trace satisfies the formula."""
        first = np.unique(self.delta[self.initial])
        return bool(self.live[first].any())


__all__ = ["TaskAutomaton"]
