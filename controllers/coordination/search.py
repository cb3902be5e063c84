"""Local forward search of DET mode: problem (11) of the paper.

From the robot's exact pose, search the shared abstraction ``N`` steps ahead for
an input sequence whose swept cells avoid the neighbours' predicted cells
(condition (11e), with the swept boxes of :mod:`cells`), whose cells avoid the
obstacles grown by radius + eps (11c), and whose last state lies in the offline
controller's winning domain; among those, the one with the least cost to go
(the offline value plus the worst case of the later route cells, an upper bound
on the steps to the goal). Brute force is ``O(N sum |U|^N)`` sequences (about
4e7 at N = 3 and 341 inputs); we search *cells*, not sequences:

* every depth keeps one state per cell ``(i, j, k)`` of the abstraction (states
  in the same cell at the same depth are interchangeable up to the quantisation;
  the first one found is kept, which is the domination cut);
* a depth keeps at most ``beam`` cells, those with the least cost to go
  (cells outside every winning domain rank last), which bounds the work by
  ``N * beam * |U|`` flows;
* the exact flow of all children of a depth is one outer product: with the
  input held, ``dx = A_u sin(th) + B_u cos(th)``, ``dy = B_u sin(th) - A_u cos(th)``
  with per-input constants ``A_u, B_u`` (from :mod:`zonoenv.dynamics`' closed
  form), so only one sine and cosine per parent state.

Candidates are exact (concrete) states, so the plan found is exactly what the
robot will do; it is re-checked with :func:`zonoenv.dynamics.flow`, the
environment's own integrator, before it is returned.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from controllers.abstraction.grid import UniformGrid
from controllers.abstraction.planner import RobotPlan
from zonoenv.dynamics import flow, wrap_angle

BIG = 2**30


@dataclass(frozen=True)
class Capsules:
    """Exact-geometry constraints: a neighbour's step chord as a capsule, per step.

    Used for neighbours whose eps-boxes already overlap (see ``agent``), where
    the cell test is too coarse to let either move.

    Attributes:
        segments: ``(H, M, 2, 2)`` chords of the neighbours' steps ``h -> h + 1`` [m].
        radius: ``(M,)`` the neighbours' disk radius plus arc sagitta [m].
    """

    segments: NDArray[np.float64]
    radius: NDArray[np.float64]


@dataclass(frozen=True)
class Constraints:
    """What a local plan must avoid, per step ``h = 0 .. N - 1``.

    Attributes:
        boxes: per step, ``(M_h, 4)`` boxes (grid units) the robot's swept box must not meet.
        capsules: exact constraints, or None.
        own_radius: the robot's radius plus its largest sagitta [m] (for capsules).
    """

    boxes: list[NDArray[np.float64]]
    capsules: Capsules | None = None
    own_radius: float = 0.0

    def violated(
        self,
        h: int,
        parent: NDArray[np.float64],
        child: NDArray[np.float64],
        pc: NDArray[np.int64],
        cc: NDArray[np.int64],
        half: tuple[float, float],
    ) -> NDArray[np.bool_]:
        """Mask ``(...)`` of steps ``parent -> child`` (poses ``(..., 3)``, cells ``(..., 2)``)
        that break a constraint of step ``h``."""
        out = np.zeros(cc.shape[:-1], dtype=bool)
        b = self.boxes[h] if h < len(self.boxes) else None
        if b is not None and len(b):
            x_lo = np.minimum(pc[..., 0], cc[..., 0]) - half[0]
            x_hi = np.maximum(pc[..., 0], cc[..., 0]) + half[0]
            y_lo = np.minimum(pc[..., 1], cc[..., 1]) - half[1]
            y_hi = np.maximum(pc[..., 1], cc[..., 1]) + half[1]
            for bx0, bx1, by0, by1 in b:
                out |= (x_lo <= bx1) & (bx0 <= x_hi) & (y_lo <= by1) & (by0 <= y_hi)
        cap = self.capsules
        if cap is not None and h < cap.segments.shape[0] and cap.segments.shape[1]:
            p0 = np.broadcast_to(parent[..., :2], child[..., :2].shape)
            d = segment_distance(
                p0[..., None, :], child[..., None, :2], cap.segments[h, :, 0], cap.segments[h, :, 1]
            )
            out |= (d < self.own_radius + cap.radius).any(axis=-1)
        return out


def segment_distance(
    a0: NDArray[np.float64],
    a1: NDArray[np.float64],
    b0: NDArray[np.float64],
    b1: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Distance between segments ``[a0, a1]`` and ``[b0, b1]``; points ``(..., 2)``, broadcast."""
    d1 = a1 - a0
    d2 = b1 - b0
    r = a0 - b0
    a = np.einsum("...i,...i->...", d1, d1)
    e = np.einsum("...i,...i->...", d2, d2)
    f = np.einsum("...i,...i->...", d2, r)
    c = np.einsum("...i,...i->...", d1, r)
    b = np.einsum("...i,...i->...", d1, d2)
    denom = a * e - b * b
    tiny = 1e-18
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(
            denom > tiny, np.clip((b * f - c * e) / np.where(denom > tiny, denom, 1), 0, 1), 0.0
        )
        t = np.where(e > tiny, (b * s + f) / np.where(e > tiny, e, 1), 0.0)
        s = np.where(
            t < 0, np.where(a > tiny, np.clip(-c / np.where(a > tiny, a, 1), 0, 1), 0.0), s
        )
        s = np.where(
            t > 1, np.where(a > tiny, np.clip((b - c) / np.where(a > tiny, a, 1), 0, 1), 0.0), s
        )
    t = np.clip(t, 0, 1)
    pa = a0 + d1 * s[..., None]
    pb = b0 + d2 * t[..., None]
    return np.linalg.norm(pa - pb, axis=-1)


_SCRATCH: dict[int, NDArray[np.int32]] = {}


def _scratch(size: int) -> NDArray[np.int32]:
    """One ``(size,)`` array of -1 per grid size, shared by every search (it is
    restored to -1 after each use, and searches run one at a time)."""
    arr = _SCRATCH.get(size)
    if arr is None:
        arr = _SCRATCH[size] = np.full(size, -1, dtype=np.int32)
    return arr


@dataclass(frozen=True)
class LocalPlan:
    """A found local plan: ``N`` inputs, the states they produce and the final cost to go."""

    inputs: NDArray[np.float64]  # (N, 2)
    states: NDArray[np.float64]  # (N + 1, 3)
    cost: int
    expanded: int  # number of children evaluated


@dataclass(eq=False)
class LocalSearch:
    """Problem (11) for one robot.

    Args:
        plan: the robot's offline controller (winning domains and values).
        grid: the common grid.
        safe: ``(n_x, n_y)`` cells of the common grid the robot may occupy
            (not touching obstacles or the boundary grown by radius + eps).
        inputs: ``(n_u, 2)`` the abstraction's inputs.
        tau: step [s].
        horizon: N.
        half: eps in grid units (x, y).
        beam: cells kept per depth.
        lookahead: how many later route stages may hold the final state.
    """

    plan: RobotPlan
    grid: UniformGrid
    safe: NDArray[np.bool_]
    inputs: NDArray[np.float64]
    tau: float
    horizon: int
    half: tuple[float, float]
    beam: int = 96
    lookahead: int = 2
    _safe_pad: NDArray[np.bool_] = field(init=False, repr=False)
    _seen: NDArray[np.int32] = field(init=False, repr=False)
    _a: NDArray[np.float64] = field(init=False, repr=False)
    _b: NDArray[np.float64] = field(init=False, repr=False)
    _dth: NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        v, w = self.inputs[:, 0], self.inputs[:, 1]
        # zonoenv.dynamics' sinc form: the displacement is d (cos, sin)(th + h) with
        # h = w tau / 2 and d = v tau sinc(h), i.e. dx = A sin(th) + B cos(th) and
        # dy = B sin(th) - A cos(th) with A = -d sin(h), B = d cos(h).
        half = w * (0.5 * self.tau)
        d = v * self.tau * np.divide(np.sin(half), half, out=np.ones_like(half), where=half != 0)
        self._a = -d * np.sin(half)
        self._b = d * np.cos(half)
        self._dth = w * self.tau
        self._safe_pad = np.pad(self.safe, 1, constant_values=False)
        self._seen = _scratch(self.grid.size)

    def cost_to_go(self, states: NDArray[np.float64], stage: int) -> NDArray[np.int64]:
        """``(...)`` upper bound on steps to the goal, ``BIG`` outside the winning domains."""
        flat = states.reshape(-1, 3)
        xy = self._cells(flat)
        return self._cost(xy[:, 0], xy[:, 1], self._theta_cells(flat[:, 2]), stage).reshape(
            states.shape[:-1]
        )

    def _theta_cells(self, theta: NDArray[np.float64]) -> NDArray[np.int64]:
        g = self.grid
        k = np.floor((theta - g.first[2]) / g.step[2] + 0.5).astype(np.int64)
        return k % g.shape[2]

    def _cost(
        self, ci: NDArray[np.int64], cj: NDArray[np.int64], ck: NDArray[np.int64], stage: int
    ) -> NDArray[np.int64]:
        """Cost to go of common-grid cells: every stage is a window of the common grid,
        so a cell's local index is an integer offset away (no float work per stage)."""
        best = np.full(ci.shape, BIG, dtype=np.int64)
        last = min(len(self.plan.stages), stage + 1 + self.lookahead)
        for s in range(stage, last):
            st = self.plan.stages[s]
            value = st.controller.value_tyx  # (nt, ny_local, nx_local)
            li = ci - st.offset[0]
            lj = cj - st.offset[1]
            inside = (li >= 0) & (li < value.shape[2]) & (lj >= 0) & (lj < value.shape[1])
            v = np.full(ci.shape, -1, dtype=np.int64)
            v[inside] = value[ck[inside], lj[inside], li[inside]]
            np.minimum(best, np.where(v >= 0, v + st.worst_exit, BIG), out=best)
        return best

    def _cells(self, states: NDArray[np.float64]) -> NDArray[np.int64]:
        g = self.grid
        return np.floor((states[..., :2] - g.first[:2]) / g.step[:2] + 0.5).astype(np.int64)

    def _children(self, states: NDArray[np.float64]) -> NDArray[np.float64]:
        s, c = np.sin(states[:, 2:3]), np.cos(states[:, 2:3])
        out = np.empty((len(states), len(self.inputs), 3))
        out[..., 0] = states[:, 0:1] + self._a * s + self._b * c
        out[..., 1] = states[:, 1:2] + self._b * s - self._a * c
        out[..., 2] = states[:, 2:3] + self._dth
        return out

    def solve(
        self, x0: NDArray[np.float64], stage: int, cons: Constraints, prefer_motion: bool = False
    ) -> LocalPlan | None:
        """The best local plan from pose ``x0`` at plan stage ``stage``, or None if none exists.

        Args:
            x0: ``(3,)`` current pose.
            stage: current plan stage.
            cons: what to avoid.
            prefer_motion: rank plans that move the robot before those that only
                wait or turn in place (used when the robot has the right of way).
        """
        g = self.grid
        nx, ny, nt = g.shape
        states = np.asarray(x0, dtype=np.float64)[None, :]
        cells = self._cells(states)
        history: list[tuple[NDArray[np.int64], NDArray[np.int64]]] = []  # (parent idx, input idx)
        moved = np.zeros(1, dtype=bool)  # per state: has the plan moved the robot yet
        layers = [states]
        expanded = 0
        for h in range(self.horizon):
            kids = self._children(states)  # (n, U, 3)
            expanded += kids.shape[0] * kids.shape[1]
            kc = self._cells(kids)  # (n, U, 2)
            ok = self._safe_pad[
                np.clip(kc[..., 0] + 1, 0, nx + 1), np.clip(kc[..., 1] + 1, 0, ny + 1)
            ]
            ok &= ~cons.violated(h, states[:, None, :], kids, cells[:, None, :], kc, self.half)
            if not ok.any():
                return None
            par, inp = np.nonzero(ok)
            kids_ok = kids[par, inp]
            kc_ok = kc[par, inp]
            kid_moved = moved[par] | (self.inputs[inp, 0] > 0)
            kt = self._theta_cells(kids_ok[:, 2])
            cost = self._cost(kc_ok[:, 0], kc_ok[:, 1], kt, stage)
            rank = cost + np.where(kid_moved | ~prefer_motion, 0, BIG // 2)
            if h == self.horizon - 1:
                win = cost < BIG
                if not win.any():
                    return None
                order = np.flatnonzero(win)
                order = order[np.argsort(rank[order], kind="stable")]
                for pick in order[:8]:
                    found = self._rebuild(history, par[pick], inp[pick], layers, x0)
                    if found is not None:
                        return LocalPlan(found[0], found[1], int(cost[pick]), expanded)
                return None
            # one state per cell (i, j, k): the domination cut
            key = (kc_ok[:, 0] * ny + kc_ok[:, 1]) * nt + kt
            first = self._first_per_key(key)
            if len(first) > self.beam:
                keep = np.argpartition(rank[first], self.beam - 1)[: self.beam]
                first = np.sort(first[keep])
            history.append((par[first], inp[first]))
            moved = kid_moved[first]
            states = kids_ok[first]
            cells = kc_ok[first]
            layers.append(states)
        return None  # pragma: no cover - horizon >= 1 returns above

    def _first_per_key(self, key: NDArray[np.int64]) -> NDArray[np.int64]:
        """Indices of the first occurrence of each key, ascending (O(n), no sort)."""
        idx = np.arange(len(key), dtype=np.int32)
        seen = self._seen
        seen[key[::-1]] = idx[::-1]  # the last write wins: the first occurrence
        first = np.flatnonzero(seen[key] == idx)
        seen[key] = -1
        return first

    def _rebuild(self, history, parent: int, inp: int, layers, x0) -> tuple | None:
        seq = [inp]
        p = parent
        for par_idx, inp_idx in reversed(history):
            seq.append(int(inp_idx[p]))
            p = int(par_idx[p])
        seq.reverse()
        u = self.inputs[np.asarray(seq)]
        states = [np.asarray(x0, dtype=np.float64)]
        for k in range(len(u)):
            nxt = flow(states[-1], u[k], self.tau)
            nxt[2] = wrap_angle(nxt[2])
            states.append(nxt)
        states = np.asarray(states)
        return u, states
