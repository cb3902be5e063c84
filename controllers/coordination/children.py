"""The children of one depth of the local search (problem (11)).

:class:`Flow` is the exact flow of every input over one step in the form the search
expands (``zonoenv.dynamics``' closed form: with the input held, ``dx = a_u sin(th) +
b_u cos(th)``, ``dy = b_u sin(th) - a_u cos(th)``, ``dth = w_u tau``, so one sine and
cosine per parent). :func:`expand` gives the children of a batch of parents that a
mode keeps (:mod:`.expand`: every admissible one, the first per cell, or the winning
ones with their cost to go): with box constraints only one compiled pass
(:func:`~.expand.expand_children`, the same floating-point operations as the numpy
path, so the same children bit for bit), with capsules the numpy path.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from controllers.abstraction.grid import UniformGrid
from controllers.coordination.constraints import Constraints
from controllers.coordination.expand import ALL, FIRST_PER_CELL, WINNING, expand_children
from controllers.coordination.geometry import quantise
from controllers.coordination.search_parts import first_per_key, has_capsules, step_boxes

BIG = 2**30  # the cost to go of a state outside every winning domain
_NO_STAGES = (np.zeros((1, 1, 1), np.int32),) * 3 + (np.zeros((3, 3), np.int64), 0)


@dataclass(eq=False)
class Flow:
    """The exact one-step flow of every input ``(n_u, 2)`` over ``tau`` [s] on ``grid``."""

    inputs: NDArray[np.float64]
    tau: float
    grid: UniformGrid
    a: NDArray[np.float64] = field(init=False, repr=False)
    b: NDArray[np.float64] = field(init=False, repr=False)
    dth: NDArray[np.float64] = field(init=False, repr=False)
    moves: NDArray[np.bool_] = field(init=False, repr=False)  # v > 0 per input
    first: NDArray[np.float64] = field(init=False, repr=False)
    step: NDArray[np.float64] = field(init=False, repr=False)
    shape: NDArray[np.int64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        v, w = self.inputs[:, 0], self.inputs[:, 1]
        # zonoenv.dynamics' sinc form: the displacement is d (cos, sin)(th + h) with
        # h = w tau / 2 and d = v tau sinc(h), i.e. dx = A sin(th) + B cos(th) and
        # dy = B sin(th) - A cos(th) with A = -d sin(h), B = d cos(h).
        half = w * (0.5 * self.tau)
        d = v * self.tau * np.divide(np.sin(half), half, out=np.ones_like(half), where=half != 0)
        self.a = -d * np.sin(half)
        self.b = d * np.cos(half)
        self.dth = w * self.tau
        self.moves = self.inputs[:, 0] > 0
        g = self.grid
        self.first = np.ascontiguousarray(g.first, dtype=np.float64)
        self.step = np.ascontiguousarray(g.step, dtype=np.float64)
        self.shape = np.asarray(g.shape, dtype=np.int64)

    def children(self, states: NDArray[np.float64]) -> NDArray[np.float64]:
        """``(n, n_u, 3)`` the poses one step after poses ``(n, 3)`` under every input."""
        s, c = np.sin(states[:, 2:3]), np.cos(states[:, 2:3])
        out = np.empty((len(states), len(self.inputs), 3))
        out[..., 0] = states[:, 0:1] + self.a * s + self.b * c
        out[..., 1] = states[:, 1:2] + self.b * s - self.a * c
        out[..., 2] = states[:, 2:3] + self.dth
        return out

    def cells(self, states: NDArray[np.float64]) -> NDArray[np.int64]:
        """``(..., 2)`` the common grid's (x, y) cells of poses ``(..., 3)``."""
        g = self.grid
        return quantise(states[..., :2], g.first[:2], g.step[:2])

    def theta_cells(self, theta: NDArray[np.float64]) -> NDArray[np.int64]:
        """``(...)`` the orientation cells of headings [rad], wrapped."""
        g = self.grid
        return quantise(theta, g.first[2], g.step[2]) % g.shape[2]

    def safe_cells(self, cells: NDArray[np.int64], safe_pad: NDArray[np.bool_]) -> NDArray:
        """Whether cells ``(..., 2)`` are safe in ``safe_pad`` (padded by one unsafe cell)."""
        nx, ny, _ = self.grid.shape
        return safe_pad[
            np.clip(cells[..., 0] + 1, 0, nx + 1), np.clip(cells[..., 1] + 1, 0, ny + 1)
        ]


def expand(
    flow: Flow,
    states: NDArray[np.float64],
    cells: NDArray[np.int64],
    cons: Constraints,
    h: int,
    half: tuple[float, float],
    safe_pad: NDArray[np.bool_],
    seen: NDArray[np.int32],
    mode: int,
    stages: tuple | None,
    end_cost: Callable[..., NDArray[np.int64]],
) -> tuple[NDArray, ...]:
    """The children of parents ``(n, 3)`` in cells ``(n, 2)`` at step ``h`` that ``mode``
    keeps: ``(parent index (m,), input index (m,), poses (m, 3), cells (m, 2),
    orientation cells (m,), costs to go (m,) for WINNING)``, in row-major
    ``(parent, input)`` order.

    Args:
        half: eps in grid units.
        safe_pad: the safe cells padded by one unsafe cell.
        seen: the search's scratch marks over the grid's cells (FIRST_PER_CELL marks
            the cells it keeps; the caller restores -1 after the depth).
        stages: ``(v0, v1, v2, meta, n_stages)`` of the stages that may hold an end
            (:func:`~.expand.expand_children`), or None: ``end_cost`` ranks them.
        end_cost: ``(poses, cells, orientation cells) -> (m,)`` costs to go.
    """
    if has_capsules(cons, h):
        return _expand_numpy(flow, states, cells, cons, h, half, safe_pad, seen, mode, end_cost)
    th = states[:, 2:3]  # numpy's sine and cosine, as Flow.children takes them
    par, inp, kc, kept, kt, cost = expand_children(
        states,
        np.sin(th).reshape(-1),
        np.cos(th).reshape(-1),
        flow.a,
        flow.b,
        flow.dth,
        cells,
        flow.first,
        flow.step,
        flow.shape,
        safe_pad,
        step_boxes(cons, h),
        *half,
        ALL if mode == WINNING and stages is None else mode,
        seen,
        *(_NO_STAGES if stages is None else stages),
        BIG,
    )
    if mode == WINNING and stages is None:
        cost = end_cost(kept, kc, kt)
        win = np.flatnonzero(cost < BIG)
        return par[win], inp[win], kept[win], kc[win], kt[win], cost[win]
    return par, inp, kept, kc, kt, cost


def _expand_numpy(flow, states, cells, cons, h, half, safe_pad, seen, mode, end_cost):
    """:func:`expand` in numpy (any constraints)."""
    kids = flow.children(states)  # (n, U, 3)
    kc = flow.cells(kids)  # (n, U, 2)
    ok = flow.safe_cells(kc, safe_pad)
    ok &= ~cons.violated(h, states[:, None, :], kids, cells[:, None, :], kc, half)
    par, inp = np.nonzero(ok)
    kept, kc = kids[par, inp], kc[par, inp]
    kt = flow.theta_cells(kept[:, 2])
    cost = np.zeros(0, dtype=np.int64)
    if mode == FIRST_PER_CELL:  # the first of each cell, if no earlier chunk kept it
        _, ny, nt = flow.grid.shape
        key = (kc[:, 0] * ny + kc[:, 1]) * nt + kt
        take = first_per_key(key, seen)
        take = take[seen[key[take]] == -1]
        seen[key[take]] = 1
    elif mode == WINNING:
        cost = end_cost(kept, kc, kt)
        take = np.flatnonzero(cost < BIG)
        cost = cost[take]
    else:
        return par, inp, kept, kc, kt, cost
    return par[take], inp[take], kept[take], kc[take], kt[take], cost


def compiled_stages(plan, stage: int, lookahead: int) -> tuple | None:
    """:func:`expand`'s ``stages`` for the ends of a plan at ``stage`` (the stages
    ``stage .. stage + lookahead``), or None when there are more than three."""
    last = min(len(plan.stages), stage + 1 + lookahead)
    if last - stage > 3:
        return None
    meta = np.zeros((3, 3), dtype=np.int64)
    values = []
    for q, s in enumerate(range(stage, last)):
        st = plan.stages[s]
        value, (o0, o1) = st.common_values
        values.append(value)
        meta[q] = (o0, o1, st.worst_exit)
    n = len(values)
    values += [values[0] if values else _NO_STAGES[0]] * (3 - n)
    return (*values, meta, n)


__all__ = ["BIG", "Flow", "compiled_stages", "expand"]
