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
  form), so only one sine and cosine per parent state; with box constraints only,
  the flow, the cell and constraint tests and the compaction of the admissible
  children are one compiled pass (:func:`~.expand.expand_children`, the same
  floating-point operations as the numpy path, so the same children bit for bit).

**Complete fallback.** When the beam finds no plan although it cut a depth,
the same search runs again with no beam: every cell of every depth is kept
(one state per ``(i, j, k)`` cell, the only cut), parents are expanded best
first and in chunks, and the search stops once it has spent
``fallback_expansions`` flows (children evaluated, and ``N`` per candidate
re-checked; then the best plan found so far is taken, or none: the robot stops,
as the paper prescribes). So the abstraction's whole reachable set within the
horizon is searched whenever the budget allows, and a solvable case is not given
up because of the beam.

**Budgets are counts.** Nothing a search decides reads a clock: the budget is a
number of flows, checked at the same points (between depths, between chunks of
``CHUNK_CHILDREN`` children, between re-checks) in the same order, so the same
inputs give the same plan on any machine under any load. Wall and CPU time of
each fallback are only measured (:attr:`LocalSearch.fallback_seconds`,
:attr:`LocalSearch.fallback_cpu_seconds`), never used.

Candidates are exact (concrete) states, so the plan found is what the robot
will do; before a plan is returned it is re-checked (:meth:`LocalSearch.verify`)
by integrating its inputs with :func:`zonoenv.dynamics.flow`, the environment's
own formula, and testing every step against the safe mask, every constraint and
the winning domain at the end. A plan that fails is rejected (counted in
:attr:`LocalSearch.rejected`) and the next candidate is tried; it is never
returned.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from controllers.abstraction.grid import UniformGrid
from controllers.abstraction.planner import RobotPlan
from controllers.coordination.children import BIG, Flow, compiled_stages, expand
from controllers.coordination.constraints import Capsules, Constraints
from controllers.coordination.expand import FIRST_PER_CELL, WINNING, stage_cost, warm_up
from controllers.coordination.geometry import quantise, segment_distance
from controllers.coordination.search_parts import (
    FALLBACK_EXPANSIONS,
    Budget,
    LocalPlan,
    rest_in_order,
    scratch,
    sequence,
)
from zonoenv.dynamics import flow, wrap_angle

CHUNK_CHILDREN = 10_000  # children per chunk of the complete search (budget checks)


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
        fallback_expansions: flows (children evaluated, plus ``N`` per candidate
            re-checked) the complete fallback search may spend per decision (0: no
            fallback); a count, never wall time (see the module docstring).
        slow: the search of the fine layer (:mod:`controllers.abstraction.refine`),
            which :meth:`solve` hands a pose off the safe cells to: a fine stage may
            hold the robot closer to a wall than ``radius + eps``, where a full-speed
            step could graze it; the slow search's inputs move at most ``v_f`` and
            its safe cells keep ``radius + eps_f``, the fine layer's inter-sample
            argument. None: no fine stage can put the robot there.
        exact_values: rank and accept the ends of plans by their concrete states on
            each stage's own grid rather than by their coarse cells (the slow search:
            a fine stage's coarse view, rounded INNER, wins nowhere in a narrow door).

    Attributes:
        fallback_seconds: wall time [s] of every fallback search run (measured only;
            a list the owner may replace, e.g. by the event log's bucket).
        fallback_flows: flows every fallback search run spent (its count against
            :attr:`fallback_expansions`).
        fallback_found: how many fallback searches found a plan.
        fallback_exhausted: how many fallback searches spent their whole budget.
        fallback_cpu_seconds: CPU time [s] of every fallback run (``time.process_time``:
            what the search itself cost, without the waits of a shared machine;
            measured only).
        rejected: how many candidate plans failed :meth:`verify` (never returned).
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
    fallback_expansions: int = FALLBACK_EXPANSIONS
    slow: LocalSearch | None = None
    exact_values: bool = False
    fallback_seconds: list[float] = field(default_factory=list)
    fallback_flows: list[int] = field(default_factory=list)
    fallback_found: int = 0
    fallback_exhausted: int = 0
    fallback_cpu_seconds: list[float] = field(default_factory=list)
    rejected: int = 0
    _safe_pad: NDArray[np.bool_] = field(init=False, repr=False)
    _seen: NDArray[np.int32] = field(init=False, repr=False)
    _flow: Flow = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._flow = Flow(self.inputs, self.tau, self.grid)
        self._safe_pad = np.pad(self.safe, 1, constant_values=False)
        self._seen = scratch(self.grid.size)
        warm_up()

    def use_safe(self, safe: NDArray[np.bool_]) -> None:
        """Search within other safe cells from now on ``(n_x, n_y)`` (a task's leg keeps
        the robot out of some regions, :mod:`controllers.tasks`)."""
        self.safe = safe
        self._safe_pad = np.pad(safe, 1, constant_values=False)

    def use_plan(self, plan: RobotPlan) -> None:
        """Search against a new offline controller from now on (after a re-route): its
        winning domains and values rank and accept the plans."""
        self.plan = plan
        if self.slow is not None:
            self.slow.use_plan(plan)

    def in_safe_cell(self, x: NDArray[np.float64]) -> bool:
        """Whether pose ``x`` lies in a safe cell of :attr:`safe` (a fine stage may
        hold the robot in a cell of the coarse margin, see ``slow``)."""
        return bool(self._safe_cells(self._cells(np.asarray(x, dtype=np.float64)[None]))[0])

    def cost_to_go(self, states: NDArray[np.float64], stage: int) -> NDArray[np.int64]:
        """``(...)`` upper bound on steps to the goal, ``BIG`` outside the winning domains."""
        flat = states.reshape(-1, 3)
        if self.exact_values:
            return self._exact_cost(flat, stage).reshape(states.shape[:-1])
        xy = self._cells(flat)
        return self._cost(xy[:, 0], xy[:, 1], self._theta_cells(flat[:, 2]), stage).reshape(
            states.shape[:-1]
        )

    def _exact_cost(self, states: NDArray[np.float64], stage: int) -> NDArray[np.int64]:
        """Cost to go of concrete states ``(m, 3)``, read on each stage's own grid (a fine
        stage's fine cells, not their coarse view): exact for the candidate ends."""
        best = np.full(len(states), BIG, dtype=np.int64)
        for s in range(stage, min(len(self.plan.stages), stage + 1 + self.lookahead)):
            st = self.plan.stages[s]
            v = st.controller.values_at(states).astype(np.int64)
            best = np.minimum(best, np.where(v >= 0, v + st.worst_exit, BIG))
        return best

    def _end_cost(
        self,
        states: NDArray[np.float64],
        cells: NDArray[np.int64],
        kt: NDArray[np.int64],
        stage: int,
    ) -> NDArray[np.int64]:
        """Cost to go of the last depth's candidates ``(m, 3)`` (their cells ``(m, 2)`` and
        orientation cells ``(m,)``): by cells, or exactly with :attr:`exact_values`."""
        if self.exact_values:
            return self._exact_cost(states, stage)
        return self._cost(cells[:, 0], cells[:, 1], kt, stage)

    def _theta_cells(self, theta: NDArray[np.float64]) -> NDArray[np.int64]:
        g = self.grid
        return quantise(theta, g.first[2], g.step[2]) % g.shape[2]

    def _cost(
        self, ci: NDArray[np.int64], cj: NDArray[np.int64], ck: NDArray[np.int64], stage: int
    ) -> NDArray[np.int64]:
        """Cost to go of common-grid cells: every stage is a window of the common grid,
        so a cell's local index is an integer offset away (no float work per stage)."""
        best = np.full(ci.shape, BIG, dtype=np.int64)
        flat = [np.ascontiguousarray(a, dtype=np.int64).reshape(-1) for a in (ci, cj, ck)]
        out = best.reshape(-1)
        last = min(len(self.plan.stages), stage + 1 + self.lookahead)
        for s in range(stage, last):
            st = self.plan.stages[s]
            # (nt, ny_local, nx_local) on the coarse grid, a fine stage's rounded INNER
            value, (o0, o1) = st.common_values
            stage_cost(out, *flat, value, o0, o1, st.worst_exit, BIG)
        return best

    def _cells(self, states: NDArray[np.float64]) -> NDArray[np.int64]:
        g = self.grid
        return quantise(states[..., :2], g.first[:2], g.step[:2])

    def _children(self, states: NDArray[np.float64]) -> NDArray[np.float64]:
        return self._flow.children(states)

    def _expand(self, states, cells, cons, h, mode, stage) -> tuple[NDArray, ...]:
        """:func:`~.children.expand` of parents ``(n, 3)`` in cells ``(n, 2)`` at step
        ``h`` (the ends ranked by the plan's stages from ``stage`` on)."""
        stages = None
        if mode == WINNING and not self.exact_values:
            stages = compiled_stages(self.plan, stage, self.lookahead)
        return expand(
            self._flow,
            states,
            cells,
            cons,
            h,
            self.half,
            self._safe_pad,
            self._seen,
            mode,
            stages,
            lambda kept, kc, kt: self._end_cost(kept, kc, kt, stage),
        )

    def _safe_cells(self, cells: NDArray[np.int64]) -> NDArray[np.bool_]:
        """Whether cells ``(..., 2)`` are safe (outside the grid: not)."""
        nx, ny, _ = self.grid.shape
        return self._safe_pad[
            np.clip(cells[..., 0] + 1, 0, nx + 1), np.clip(cells[..., 1] + 1, 0, ny + 1)
        ]

    def solve(
        self, x0: NDArray[np.float64], stage: int, cons: Constraints, prefer_motion: bool = False
    ) -> LocalPlan | None:
        """The best local plan from pose ``x0`` at plan stage ``stage``, or None if none exists.

        The beam search first; if it finds nothing after cutting a depth, the
        complete fallback (see the module docstring) within ``fallback_expansions``.

        Args:
            x0: ``(3,)`` current pose.
            stage: current plan stage.
            cons: what to avoid.
            prefer_motion: rank plans that move the robot before those that only
                wait or turn in place (used when the robot has the right of way).
        """
        if self.slow is not None and not self.in_safe_cell(x0):
            return self.slow.solve(x0, stage, cons, prefer_motion)
        found, cut = self._search(x0, stage, cons, prefer_motion, self.beam, Budget(None))
        if found is not None or not cut or self.fallback_expansions <= 0:
            return found
        t0, c0 = time.perf_counter(), time.process_time()  # measured, never decides
        budget = Budget(self.fallback_expansions)
        found, _ = self._search(x0, stage, cons, prefer_motion, None, budget)
        self.fallback_cpu_seconds.append(time.process_time() - c0)
        self.fallback_seconds.append(time.perf_counter() - t0)
        self.fallback_flows.append(budget.used)
        self.fallback_exhausted += budget.exhausted
        if found is not None:
            self.fallback_found += 1
            found = LocalPlan(found.inputs, found.states, found.cost, found.expanded, True)
        return found

    def _search(
        self,
        x0: NDArray[np.float64],
        stage: int,
        cons: Constraints,
        prefer_motion: bool,
        beam: int | None,
        budget: Budget,
    ) -> tuple[LocalPlan | None, bool]:
        """One forward search by depth; ``beam`` None keeps every cell (the complete
        search), parents then expanded best first in chunks until ``budget`` is spent.
        Returns the plan (or None) and whether some depth was cut by the beam."""
        g = self.grid
        _, ny, nt = g.shape
        states = np.asarray(x0, dtype=np.float64)[None, :]
        cells = self._cells(states)
        history: list[tuple[NDArray[np.int64], NDArray[np.int64]]] = []  # (parent idx, input idx)
        moved = np.zeros(1, dtype=bool)  # per state: has the plan moved the robot yet
        cut = False
        # complete search: chunks of parents bound memory and let the budget stop it
        chunk = max(1, CHUNK_CHILDREN // len(self.inputs))
        for h in range(self.horizon):
            last = h == self.horizon - 1
            if h and not last and budget.spent():
                return None, cut  # budget spent between depths
            # parents none of whose children can be admissible are not expanded
            live = np.flatnonzero(~cons.doomed(h, states, cells, self.half))
            # the last depth keeps the winning ends; the others one state per cell
            # (i, j, k), the first found (the domination cut), across the chunks
            mode = WINNING if last else FIRST_PER_CELL
            parts = []
            step = chunk if beam is None else max(1, len(live))
            try:
                for lo in range(0, len(live), step):
                    if (lo or h) and budget.spent():
                        if not last:
                            return None, cut  # budget spent before the last depth: no plan
                        break  # the last depth: take the best of what was expanded
                    sl = live[lo : lo + step]
                    budget.used += len(sl) * len(self.inputs)
                    part = self._expand(states[sl], cells[sl], cons, h, mode, stage)
                    parts.append((sl[part[0]], *part[1:]))
            finally:
                if not last:  # restore the scratch marks of the kept cells
                    for p in parts:
                        self._seen[(p[3][:, 0] * ny + p[3][:, 1]) * nt + p[4]] = -1
            if not parts:
                return None, cut
            if len(parts) == 1:
                par, inp, kids_ok, kc_ok, kt, cost = parts[0]
            else:
                par, inp, kids_ok, kc_ok, kt, cost = (
                    np.concatenate([p[i] for p in parts]) for i in range(6)
                )
            if not len(par):
                return None, cut
            kid_moved = moved[par] | self._flow.moves[inp]
            if last:  # every one wins (cost < BIG)
                rank = cost + np.where(kid_moved | ~prefer_motion, 0, BIG // 2)
                # the 8 best in stable order without sorting them all (rank, then index)
                composite = rank * len(rank) + np.arange(len(rank))
                k = min(8, len(rank))
                top = np.argpartition(composite, k - 1)[:k] if k < len(rank) else slice(None)
                best = np.arange(len(rank))[top][np.argsort(composite[top])]
                rest = ()
                if beam is None and len(rank) > k:  # the complete search tries them all
                    rest = rest_in_order(np.arange(len(rank)), best, rank)
                for pick in itertools.chain(best, rest):
                    seq = sequence(self.inputs, history, int(par[pick]), int(inp[pick]))
                    checked = self.verify(x0, seq, stage, cons)
                    budget.used += len(seq)  # the re-check's flows count against the budget
                    if checked is not None:
                        return LocalPlan(seq, checked[0], checked[1], budget.used), cut
                    self.rejected += 1
                    if budget.spent():
                        break
                return None, cut
            # the cost to go ranks the kept states (one per cell)
            rank = self._cost(kc_ok[:, 0], kc_ok[:, 1], kt, stage)
            rank += np.where(kid_moved | ~prefer_motion, 0, BIG // 2)
            first = np.arange(len(rank))
            if beam is None:
                first = np.argsort(rank, kind="stable")  # best parents first
            elif len(first) > beam:
                cut = True
                keep = np.argpartition(rank, beam - 1)[:beam]
                first = np.sort(keep)
            history.append((par[first], inp[first]))
            moved = kid_moved[first]
            states = kids_ok[first]
            cells = kc_ok[first]
        return None, cut  # pragma: no cover - horizon >= 1 returns above

    def verify(
        self, x0: NDArray[np.float64], inputs: NDArray[np.float64], stage: int, cons: Constraints
    ) -> tuple[NDArray[np.float64], int] | None:
        """Re-check a plan with the exact flow: the states and cost to go, or None if it fails.

        Integrates ``inputs`` ``(N, 2)`` from ``x0`` ``(3,)`` with
        :func:`zonoenv.dynamics.flow`; every reached cell must be safe, no step may
        break a constraint of ``cons``, and the last state must lie in a winning
        domain (stages ``stage .. stage + lookahead``).

        Returns:
            ``(states (N + 1, 3), cost)`` with wrapped headings, or None.
        """
        states = np.empty((len(inputs) + 1, 3))
        states[0] = x0
        for k in range(len(inputs)):
            nxt = flow(states[k], inputs[k], self.tau)
            nxt[2] = wrap_angle(nxt[2])
            states[k + 1] = nxt
        cells = self._cells(states)
        if not self._safe_cells(cells[1:]).all():
            return None
        for h in range(len(inputs)):
            if cons.violated(
                h,
                states[h][None],
                states[h + 1][None],
                cells[h][None],
                cells[h + 1][None],
                self.half,
            )[0]:
                return None
        cost = int(self.cost_to_go(states[-1][None], stage)[0])
        if cost >= BIG:
            return None
        return states, cost


__all__ = [
    "BIG",
    "FALLBACK_EXPANSIONS",
    "Capsules",
    "Constraints",
    "LocalPlan",
    "LocalSearch",
    "segment_distance",
]
