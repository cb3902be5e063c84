"""Abstract positions and the eps-boxes C(q) of the online check (Section IV-A).

An abstract position ``q`` is the (x, y) index of a cell of the common grid
that every robot shares. Its cell ``C(q) = {p : ||p - q||_inf <= eps}`` is a
box of half-width eps around the cell centre. Condition (9) compares, for each
step ``h``, the boxes of two consecutive predicted positions of two robots; we
take the bounding box of ``C(q(h)) ∪ C(q(h + 1))`` (the *swept* box), which
contains the robot's disk along the whole step when

    eps >= radius + eta / 2 + sagitta        (see planner.check_precision)

because the arc stays within ``sagitta`` of its chord, the true positions
within ``eta / 2`` (inf-norm) of the cell centres, and the disk adds its radius.
Disjoint swept boxes therefore mean no collision during the step.

Boxes are kept in grid units (cell indices), as arrays ``(..., 4)`` of
``(i_lo, i_hi, j_lo, j_hi)`` floats, so that the check is a comparison of cells.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from controllers.coordination.geometry import boxes_meet, span_boxes


def swept_boxes(q: NDArray[np.int64], half: tuple[float, float]) -> NDArray[np.float64]:
    """Swept eps-boxes of consecutive abstract positions.

    Args:
        q: ``(..., H + 1, 2)`` abstract positions (cell indices) for steps ``0..H``.
        half: eps in grid units ``(eps / eta_x, eps / eta_y)``.

    Returns:
        ``(..., H, 4)`` boxes ``(i_lo, i_hi, j_lo, j_hi)`` of steps ``h -> h + 1``.
    """
    return span_boxes(q[..., :-1, :], q[..., 1:, :], half)


def point_boxes(q: NDArray[np.int64], half: tuple[float, float]) -> NDArray[np.float64]:
    """eps-boxes ``C(q)`` of positions ``(..., 2)`` -> ``(..., 4)``."""
    q = q.astype(np.float64)
    return np.stack(
        [q[..., 0] - half[0], q[..., 0] + half[0], q[..., 1] - half[1], q[..., 1] + half[1]],
        axis=-1,
    )


def cells_half(eps: float, eta: NDArray[np.float64]) -> tuple[float, float]:
    """eps in grid units ``(eps / eta_x, eps / eta_y)``: the half-widths of ``C(q)``."""
    return (float(eps / eta[0]), float(eps / eta[1]))


__all__ = ["boxes_meet", "cells_half", "point_boxes", "swept_boxes"]
