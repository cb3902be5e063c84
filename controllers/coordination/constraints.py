"""What a local plan must avoid: boxes per step and close-range capsules (problem (11)).

The constraints a robot's step must respect are built by ``agent.constraints``
from its neighbours' messages; :class:`Constraints` tests steps against them with
the geometry kernel (:mod:`controllers.coordination.geometry`), for the numpy
path of the local search, its exact re-check and the REG check of a prediction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controllers.coordination.expand import doomed_boxes
from controllers.coordination.geometry import (
    boxes_meet,
    capsules_meet,
    parts_hull,
    parts_meet_box,
    point_segment_distance,
    span_box_parts,
)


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
        if b is not None and len(b) and out.size:
            mine = span_box_parts(pc, cc, half)
            # a box that misses the hull of all these steps misses each of them
            for box in b[boxes_meet(b, parts_hull(mine))].tolist():
                out |= parts_meet_box(mine, box)
        cap = self.capsules
        if cap is not None and h < cap.segments.shape[0] and cap.segments.shape[1]:
            p0 = np.broadcast_to(parent[..., :2], child[..., :2].shape)
            hit = capsules_meet(
                p0[..., None, :],
                child[..., None, :2],
                self.own_radius,
                cap.segments[h, :, 0],
                cap.segments[h, :, 1],
                cap.radius,
            )
            out |= hit.any(axis=-1)
        return out

    def doomed(
        self,
        h: int,
        states: NDArray[np.float64],
        cells: NDArray[np.int64],
        half: tuple[float, float],
    ) -> NDArray[np.bool_]:
        """Mask ``(n,)`` of poses ``(n, 3)`` in cells ``(n, 2)`` from which *every* step
        ``h`` breaks a constraint: the eps-box of the cell already meets a box of step
        ``h`` (a step's swept box contains it), or the pose is already too close to a
        capsule of step ``h`` (a step's chord contains it). Pruning them is sound."""
        out = np.zeros(len(states), dtype=bool)
        b = self.boxes[h] if h < len(self.boxes) else None
        if b is not None and len(b) and len(states):
            # span_boxes(cells, cells, half) against each box, compiled
            out = doomed_boxes(
                np.ascontiguousarray(cells, dtype=np.int64),
                np.ascontiguousarray(b, dtype=np.float64).reshape(-1, 4),
                float(half[0]),
                float(half[1]),
            )
        cap = self.capsules
        if cap is not None and h < cap.segments.shape[0] and cap.segments.shape[1]:
            p = states[:, None, :2]
            d = point_segment_distance(p, cap.segments[h, :, 0], cap.segments[h, :, 1])
            out |= (d < self.own_radius + cap.radius).any(axis=-1)
        return out


__all__ = ["Capsules", "Constraints"]
