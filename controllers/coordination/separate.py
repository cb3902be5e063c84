"""Moving apart: the "separate" behaviour for robots closer than the abstraction resolves.

Two robots whose centres are closer than ``r_i + r_j`` plus the arc sagittas the
close-range constraint of ``agent`` allows for (robots packed at their start,
or pushed together while waiting) break that constraint already by standing
still, so the local search of problem (11) finds nothing for either and both
stop for good. What is needed is not a plan to the goal but one step that
increases the distance without touching anyone:

* every input ``u`` of the abstraction is a candidate; its step is the exact
  flow from the current pose, its swept disk lies within the chord
  ``[x, x']`` grown by ``radius + s(u)`` with ``s(u) = |v w| tau^2 / 8`` the
  sagitta of *this* input (zero for straight moves and turns in place), which
  is the exact per-input form of the bound the constraint uses for all inputs;
* a candidate is admissible if, for this step only, the chord keeps
  ``radius + s(u)`` plus each close neighbour's capsule radius from that
  neighbour's step-0 chord (exact segment distances, degenerate segments
  included), its swept eps-box meets no step-0 box constraint of the other
  neighbours, and both end cells are safe cells of the map (obstacles grown by
  radius + eps: the same test as the local search, which covers the inter-sample
  motion because eps >= v_max tau / 2);
* among admissible candidates the robot takes, in order: one that increases its
  least distance to the close neighbours and, among those, the one with the
  least offline cost to go (ties: the larger increase); else a turn in place
  towards the direction away from them (their unit vectors summed, weighted by
  closeness), so that the next step can drive straight away; else nothing (the
  caller stops: v = 0, w = 0 keeps it exactly in place, which every other robot
  has avoided).

Only step 0 is checked because only step 0 is executed: the robot commits to
standing still after it (its broadcast says so), and the next step decides
again. This keeps the induction of ``agent`` (every robot's step avoids the
current cells of lower-priority robots and the final plans of higher ones)
unchanged; nothing that keeps robots apart is weakened.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controllers.coordination.geometry import quantise, segment_distance
from controllers.coordination.search import Constraints
from zonoenv.dynamics import arc_sagitta, flow, wrap_angle


@dataclass(frozen=True)
class Separation:
    """A chosen separating step: its input, end pose and least distance to the close
    neighbours before and after [m]."""

    input: NDArray[np.float64]  # (2,)
    end: NDArray[np.float64]  # (3,)
    before: float
    after: float


def too_close(pose: NDArray[np.float64], cons: Constraints) -> NDArray[np.bool_]:
    """``(M,)`` which capsule neighbours standing still already violates (the pairs
    this module is for); empty without capsules."""
    cap = cons.capsules
    if cap is None or not cap.segments.shape[1]:
        return np.zeros(0, dtype=bool)
    p = np.broadcast_to(pose[:2], cap.segments[0, :, 0].shape)
    d = segment_distance(p, p, cap.segments[0, :, 0], cap.segments[0, :, 1])
    return d < cons.own_radius + cap.radius


def separation_step(
    pose: NDArray[np.float64],
    radius: float,
    inputs: NDArray[np.float64],
    tau: float,
    cons: Constraints,
    safe: NDArray[np.bool_],
    first: NDArray[np.float64],
    step: NDArray[np.float64],
    half: tuple[float, float],
    cost_to_go=None,
) -> Separation | None:
    """The separating step of the module docstring, or None if there is none.

    Args:
        pose: ``(3,)`` exact pose.
        radius: the robot's disk radius [m].
        inputs: ``(n_u, 2)`` candidate inputs (the abstraction's).
        tau: step [s].
        cons: this step's constraints (from ``CoordinationAgent.constraints``).
        safe: ``(n_x, n_y)`` safe cells of the common grid.
        first, step: the common grid's first cell centre and step (x, y) [m].
        half: eps in grid units (x, y).
        cost_to_go: optional ``pose (3,) -> int | None``, the offline cost to go.
    """
    cap = cons.capsules
    if cap is None or not cap.segments.shape[1]:
        return None
    close = too_close(pose, cons)
    if not close.any():
        return None
    seg0 = cap.segments[0]  # (M, 2, 2)
    ok_seg = ~np.isnan(seg0).any(axis=(1, 2))
    ends = flow(pose, inputs, tau)  # (U, 3)
    ends[:, 2] = wrap_angle(ends[:, 2])
    sag = arc_sagitta(inputs[:, 0], inputs[:, 1], tau)
    p0 = np.broadcast_to(pose[:2], ends[:, :2].shape)
    # exact capsule test, step 0 only
    d = segment_distance(
        p0[:, None, :], ends[:, None, :2], seg0[None, ok_seg, 0], seg0[None, ok_seg, 1]
    )  # (U, M')
    need = radius + sag[:, None] + cap.radius[None, ok_seg]
    admissible = (d >= need).all(axis=1)
    # map: both end cells safe
    c0 = quantise(pose[:2], first, step)
    c1 = quantise(ends[:, :2], first, step)
    nx, ny = safe.shape
    inside = (c1[:, 0] >= 0) & (c1[:, 0] < nx) & (c1[:, 1] >= 0) & (c1[:, 1] < ny)
    c1c = np.clip(c1, 0, [nx - 1, ny - 1])
    admissible &= inside & safe[c1c[:, 0], c1c[:, 1]]
    if not (0 <= c0[0] < nx and 0 <= c0[1] < ny and safe[c0[0], c0[1]]):
        admissible &= inputs[:, 0] == 0  # off the safe cells: only turn in place
    # the other neighbours' step-0 boxes (cell test, as the local search does)
    boxes = cons.boxes[0] if cons.boxes else np.zeros((0, 4))
    if len(boxes):
        x_lo = np.minimum(c0[0], c1[:, 0]) - half[0]
        x_hi = np.maximum(c0[0], c1[:, 0]) + half[0]
        y_lo = np.minimum(c0[1], c1[:, 1]) - half[1]
        y_hi = np.maximum(c0[1], c1[:, 1]) + half[1]
        b = np.asarray(boxes)
        meet = (
            (x_lo[:, None] <= b[None, :, 1])
            & (b[None, :, 0] <= x_hi[:, None])
            & (y_lo[:, None] <= b[None, :, 3])
            & (b[None, :, 2] <= y_hi[:, None])
        ).any(axis=1)
        admissible &= ~meet | (inputs[:, 0] == 0)
    if not admissible.any():
        return None
    # separation: least distance to the close neighbours' step-0 end points
    others = seg0[close & ok_seg, 1]  # (K, 2)
    if not len(others):
        return None
    before = float(np.linalg.norm(others - pose[:2], axis=1).min())
    after = np.linalg.norm(ends[:, None, :2] - others[None], axis=2).min(axis=1)
    gain = after - before
    better = admissible & (gain > 1e-6)
    if better.any():
        idx = np.flatnonzero(better)
        if cost_to_go is not None:
            costs = np.array([_cost(cost_to_go, ends[k]) for k in idx], dtype=np.float64)
            order = np.lexsort((-gain[idx], costs))
            k = int(idx[order[0]])
        else:
            k = int(idx[np.argmax(gain[idx])])
        return Separation(inputs[k].copy(), ends[k], before, float(after[k]))
    # turn in place towards "away"
    away = pose[:2] - others
    dist = np.linalg.norm(away, axis=1)
    vec = (away / np.maximum(dist, 1e-9)[:, None] ** 2).sum(axis=0)
    if not np.any(vec):
        return None
    want = math.atan2(vec[1], vec[0])
    turns = admissible & (inputs[:, 0] == 0) & (inputs[:, 1] != 0)
    if not turns.any():
        return None
    err = np.abs(wrap_angle(want - ends[:, 2]))
    err0 = abs(float(wrap_angle(want - pose[2])))
    idx = np.flatnonzero(turns)
    k = int(idx[np.argmin(err[idx])])
    if err[k] >= err0 - 1e-9:
        return None  # already facing away (but blocked): stop
    return Separation(inputs[k].copy(), ends[k], before, before)


def _cost(fn, pose) -> float:
    c = fn(pose)
    return float("inf") if c is None else float(c)


__all__ = ["Separation", "separation_step", "too_close"]
