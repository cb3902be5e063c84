"""Detection (Alg. 3, condition (9)) and the constraints of one step's motion.

Both read one robot's prediction (its eps-boxes, :class:`PredictionBoxes`) and
what its neighbours sent this step (:class:`~controllers.coordination.messages.Neighbour`):

* :func:`detect` is Alg. 3: the neighbours on joint cells (covering cells of
  the two routes that overlap, :func:`route_overlaps`) whose swept eps-boxes
  meet ours at some step ``h -> h + 1`` (condition (9); the set (10));
* :func:`step_constraints` is what this step's motion must avoid, detected or
  not (see ``agent``'s docstring: the induction over the priority order), and
  :func:`meets_constraints` whether one predicted path avoids it.

Boxes are in grid units (see :mod:`cells`); every test here is scalar
arithmetic on a handful of numbers, the same values as the vector forms of
:mod:`cells` (``swept_boxes``, ``point_boxes``).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from controllers.abstraction.grid import UniformGrid
from controllers.abstraction.planner import RobotPlan
from controllers.coordination.cells import point_boxes
from controllers.coordination.constraints import Capsules, Constraints
from controllers.coordination.geometry import boxes_meet_one, span_box_one
from controllers.coordination.messages import Neighbour
from controllers.coordination.prediction import Prediction, cells_of

CLEARANCE = 1e-6  # [m] added to a neighbour's capsule radius at close range


class PredictionBoxes(NamedTuple):
    """The eps-boxes of one prediction (grid units)."""

    swept: NDArray[np.float64]  # (N, 4) the swept boxes of steps h -> h + 1
    box0: NDArray[np.float64]  # (4,) the box of the current cell
    stationary: bool  # every predicted cell is the current one


def prediction_boxes(pred: Prediction, half: tuple[float, float]) -> PredictionBoxes:
    """The swept and current eps-boxes of ``pred.cells`` ``(N + 1, 2)`` (scalar arithmetic,
    the same values as :func:`~controllers.coordination.cells.swept_boxes` and
    :func:`~controllers.coordination.cells.point_boxes`)."""
    hx, hy = half
    c = pred.cells.tolist()
    swept = np.array(
        [
            (
                min(a[0], b[0]) - hx,
                max(a[0], b[0]) + hx,
                min(a[1], b[1]) - hy,
                max(a[1], b[1]) + hy,
            )
            for a, b in itertools.pairwise(c)
        ],
        dtype=np.float64,
    ).reshape(-1, 4)
    box0 = np.array([c[0][0] - hx, c[0][0] + hx, c[0][1] - hy, c[0][1] + hy])
    return PredictionBoxes(swept, box0, all(q == c[0] for q in c))


@dataclass(eq=False)
class AgentCache:
    """What an agent derives from its plan and its prediction, computed once per key:
    the route cells and the joint cells per ``(plan, stage)``, the eps-boxes per
    prediction (by identity: a prediction is never changed once decided)."""

    route_key: tuple | None = None
    route: frozenset[int] = frozenset()
    shared_key: tuple | None = None
    shared: frozenset[int] = frozenset()
    boxes_of: Prediction | None = None
    boxes: PredictionBoxes | None = None

    def route_cells(self, plan: RobotPlan, stage: int) -> frozenset[int]:
        """Covering cells of the route from ``stage`` on."""
        key = (id(plan), stage)
        if self.route_key != key:
            self.route_key = key
            self.route = frozenset(st.cell for st in plan.stages[stage:])
        return self.route

    def shared_cells(
        self, plan: RobotPlan, stage: int, overlap: NDArray[np.bool_]
    ) -> frozenset[int]:
        """Covering cells that overlap one of the next three route cells (joint vertices)."""
        key = (id(plan), stage)
        if self.shared_key != key:
            near = [st.cell for st in plan.stages[stage : stage + 3]]
            self.shared_key = key
            self.shared = frozenset(np.flatnonzero(overlap[near].any(axis=0)).tolist())
        return self.shared

    def boxes_of_prediction(self, pred: Prediction, half: tuple[float, float]) -> PredictionBoxes:
        """The eps-boxes of ``pred`` (see :func:`prediction_boxes`)."""
        if self.boxes_of is not pred:
            self.boxes = prediction_boxes(pred, half)
            self.boxes_of = pred
        return self.boxes


def route_overlaps(polygons) -> NDArray[np.bool_]:
    """``(M, M)`` which covering cells overlap (their polygons intersect): the joint
    vertices of Alg. 3, line 1, for cells that the eps expansion of (6) makes meet."""
    import shapely

    tree = shapely.STRtree(polygons)
    a, b = tree.query(polygons, predicate="intersects")
    m = len(polygons)
    out = np.zeros((m, m), dtype=bool)
    out[a, b] = True
    return out


def detect(
    swept: NDArray[np.float64],
    shared: frozenset[int],
    neighbours: list[Neighbour],
    grid: UniformGrid,
    half: tuple[float, float],
) -> list[str]:
    """Alg. 3: the names of the neighbours on joint cells whose predictions meet ours.

    Args:
        swept: ``(N, 4)`` our swept eps-boxes.
        shared: covering cells that overlap our next route cells (joint vertices).
        neighbours: this step's neighbours; one that no longer acts is its sensed cell
            over the whole horizon.
        grid: the common grid (to place a sensed pose).
        half: eps in grid units.
    """
    mine = swept.tolist()
    out = []
    for nb in neighbours:
        msg = nb.message
        if msg is None:
            box = point_boxes(cells_of(grid, nb.pose), half).tolist()
            theirs = [box] * len(mine)
        else:
            if msg.route_cells and shared.isdisjoint(msg.route_cells):
                continue  # no joint vertex
            theirs = msg.swept.tolist()
        for a, b in zip(mine, theirs, strict=True):  # condition (9), step by step
            if boxes_meet_one(a, b):
                out.append(nb.name)
                break
    return out


def blocking(
    swept: NDArray[np.float64],
    neighbours: list[Neighbour],
    grid: UniformGrid,
    half: tuple[float, float],
) -> list[str]:
    """The neighbours whose constraint the path ``swept`` ``(N, 4)`` meets (the robots
    in the way of a path a robot wanted and did not take; cell test, as
    :func:`step_constraints` builds them): a higher one's plan step by step, a lower
    one's current cell at step 0 (every step if it stands), one that no longer acts
    every step.
    """
    mine = swept.tolist()
    out = []
    for nb in neighbours:
        msg = nb.message
        if msg is None or not nb.higher:
            box = msg.box0 if msg is not None else point_boxes(cells_of(grid, nb.pose), half)
            box = box.tolist()
            steps = mine if msg is None or msg.standing else mine[:1]
            if any(boxes_meet_one(a, box) for a in steps):
                out.append(nb.name)
        elif any(boxes_meet_one(a, b) for a, b in zip(mine, msg.swept.tolist(), strict=True)):
            out.append(nb.name)
    return out


def step_constraints(
    box0: NDArray[np.float64],
    neighbours: list[Neighbour],
    horizon: int,
    grid: UniformGrid,
    half: tuple[float, float],
    own_radius: float,
) -> Constraints:
    """What this step's motion must avoid, from the neighbours' messages.

    A lower-priority one: its current cell, over the whole horizon if it stands still
    (a static obstacle), else at step 0 only (it will move on, or yield to us). A
    higher-priority one: its final plan, every step. At close range (our current boxes
    meet) the exact test instead: the step chords as capsules (see ``agent``'s
    docstring); and for a robot that no longer acts (parked for good, or ended by a
    contact) always the exact test: its sensed disk, every step, which is exact for a
    body that never moves again and lets a robot park next to one in a shared goal.

    Args:
        box0: ``(4,)`` our current eps-box.
        neighbours: this step's neighbours.
        horizon: N.
        grid: the common grid (to place a sensed pose).
        half: eps in grid units.
        own_radius: our radius plus our sagitta [m].
    """
    n = horizon
    boxes: list[list[NDArray[np.float64]]] = [[] for _ in range(n)]
    segs: list[NDArray[np.float64]] = []
    radii: list[float] = []
    for nb in neighbours:
        msg = nb.message
        if msg is None or not nb.higher:
            box = msg.box0 if msg is not None else point_boxes(cells_of(grid, nb.pose), half)
            p0 = msg.states[0, :2] if msg is not None else nb.pose[:2]
            static = msg is None or msg.standing
            if msg is None or boxes_meet_one(box0, box):
                # close range, or a robot that no longer acts (its pose is sensed exactly
                # and it never moves again): the exact test, its disk against our chord
                seg = np.zeros((n, 2, 2))
                seg[:] = p0
                if not static:
                    seg[1:] = np.nan  # constrains step 0 only
                segs.append(seg)
                radii.append(nb.radius + CLEARANCE)
            else:
                for h in range(n) if static else range(1):
                    boxes[h].append(box)
        elif boxes_meet_one(box0, msg.box0):
            seg = np.stack([msg.states[:-1, :2], msg.states[1:, :2]], axis=1)
            segs.append(seg)
            radii.append(msg.radius + msg.sagitta + CLEARANCE)
        else:
            for h in range(n):
                boxes[h].append(msg.swept[h])
    out = [np.asarray(b).reshape(-1, 4) for b in boxes]
    caps = None
    if segs:
        caps = Capsules(segments=np.stack(segs, axis=1), radius=np.asarray(radii))
    return Constraints(boxes=out, capsules=caps, own_radius=own_radius)


def meets_constraints(pred: Prediction, cons: Constraints, half: tuple[float, float]) -> bool:
    """Whether one predicted path avoids every constraint of ``cons`` (scalar arithmetic)."""
    hx, hy = half
    c = pred.cells.tolist()
    horizon = pred.horizon
    for h in range(horizon):
        (i0, j0), (i1, j1) = c[h], c[h + 1]
        mine = span_box_one(i0, j0, i1, j1, hx, hy)
        for box in cons.boxes[h].tolist():
            if boxes_meet_one(mine, box):
                return False
    if cons.capsules is not None:
        for h in range(horizon):
            hit = cons.violated(
                h,
                pred.states[h][None],
                pred.states[h + 1][None],
                pred.cells[h][None],
                pred.cells[h + 1][None],
                half,
            )
            if hit[0]:
                return False
    return True


__all__ = [
    "AgentCache",
    "PredictionBoxes",
    "blocking",
    "detect",
    "meets_constraints",
    "prediction_boxes",
    "route_overlaps",
    "step_constraints",
]
