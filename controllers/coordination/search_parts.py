"""The pieces of the local search of problem (11): its result, its flow budget, and the
array helpers it shares (:mod:`.search` is the search itself)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controllers.coordination.constraints import Constraints

FALLBACK_EXPANSIONS = 500_000
"""Default flow budget of one complete fallback search (:attr:`LocalSearch.fallback_expansions`).

A count, so that decisions do not depend on the machine or its load. Above the
largest run measured with no budget on the shipped families (460,012 flows on
``circle_swap:n=16``), and at the measured 76-111 ms of CPU per million flows about
40-55 ms: under ``tau / 2``. The measurement and its command are in
``docs/realisability.md`` (``benchmarks/fallback_budget.py``)."""

NO_BOXES = np.zeros((0, 4))


def has_capsules(cons: Constraints, h: int) -> bool:
    cap = cons.capsules
    return cap is not None and h < cap.segments.shape[0] and cap.segments.shape[1] > 0


def step_boxes(cons: Constraints, h: int) -> NDArray[np.float64]:
    """The step-``h`` boxes ``(M, 4)`` as the compiled pass takes them."""
    if h >= len(cons.boxes):
        return NO_BOXES
    return np.ascontiguousarray(cons.boxes[h], dtype=np.float64).reshape(-1, 4)


def rest_in_order(order, best, rank):
    """The candidates of ``order`` not in ``best``, best rank first (sorted on demand:
    only when every one of ``best`` was rejected)."""
    rest = np.setdiff1d(order, best, assume_unique=True)
    yield from rest[np.argsort(rank[rest], kind="stable")]


SCRATCH: dict[int, NDArray[np.int32]] = {}


def sequence(inputs: NDArray[np.float64], history, parent: int, inp: int) -> NDArray[np.float64]:
    """``(N, 2)`` the inputs of the path that ends with input ``inp`` from ``parent``
    (``history``: per depth, the parents' and the inputs' indices)."""
    seq = [inp]
    p = parent
    for par_idx, inp_idx in reversed(history):
        seq.append(int(inp_idx[p]))
        p = int(par_idx[p])
    seq.reverse()
    return inputs[np.asarray(seq)]


def scratch(size: int) -> NDArray[np.int32]:
    """One ``(size,)`` array of -1 per grid size, shared by every search (it is
    restored to -1 after each use, and searches run one at a time)."""
    arr = SCRATCH.get(size)
    if arr is None:
        arr = SCRATCH[size] = np.full(size, -1, dtype=np.int32)
    return arr


@dataclass
class Budget:
    """The flows one search may spend (``None``: no limit), and those it has spent."""

    flows: int | None
    used: int = 0
    exhausted: bool = False

    def spent(self) -> bool:
        """Whether the budget is used up (remembered in :attr:`exhausted`)."""
        if self.flows is not None and self.used >= self.flows:
            self.exhausted = True
        return self.exhausted


@dataclass(frozen=True)
class LocalPlan:
    """A found local plan: ``N`` inputs, the states they produce and the final cost to go."""

    inputs: NDArray[np.float64]  # (N, 2)
    states: NDArray[np.float64]  # (N + 1, 3)
    cost: int
    expanded: int  # number of children evaluated
    fallback: bool = False  # found by the complete fallback search


def first_per_key(key: NDArray[np.int64], seen: NDArray[np.int32]) -> NDArray[np.int64]:
    """Indices of the first occurrence of each key ``(n,)``, ascending (O(n), no sort);
    ``seen`` is a :func:`scratch` array over the keys' range, restored to -1."""
    idx = np.arange(len(key), dtype=np.int32)
    seen[key[::-1]] = idx[::-1]  # the last write wins: the first occurrence
    first = np.flatnonzero(seen[key] == idx)
    seen[key] = -1
    return first


__all__ = [
    "FALLBACK_EXPANSIONS",
    "Budget",
    "LocalPlan",
    "first_per_key",
    "has_capsules",
    "rest_in_order",
    "scratch",
    "sequence",
    "step_boxes",
]
