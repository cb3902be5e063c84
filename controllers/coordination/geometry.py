"""The one geometry kernel of the online layer: quantisation, distances, meet tests.

Every test the online controller makes between robots, cells and steps is one of
these functions, so that each exists once and is checked once (against shapely,
degenerate inputs included, in ``tests/controllers/coordination/test_geometry.py``):

* :func:`quantise` / :func:`quantise_one`: the cell of the common grid holding a
  coordinate, ``floor((x - first) / step + 0.5)`` (the nearest grid point); defined
  with the grid in :mod:`controllers.abstraction.grid` (so the offline half never
  imports the online one) and re-exported here;
* :func:`point_segment_distance`, :func:`segment_distance`: Euclidean distances
  in the plane, exact for zero-length segments (a standing or turning robot's
  step is a single point) and for parallel or collinear ones;
* :func:`capsules_meet`: whether two capsules (segment + radius) are closer than
  the sum of their radii (the close-range constraint);
* :func:`boxes_meet`, :func:`boxes_meet_one`, :func:`box_distance`: closed
  axis-aligned boxes ``(x_lo, x_hi, y_lo, y_hi)`` (grid units in the cell test;
  touching counts as meeting);
* :func:`span_box_one`: the bounding box of the eps-boxes of two cells (a step's
  swept box, see :mod:`controllers.coordination.cells`).

The ``*_one`` forms are scalar Python arithmetic for the per-robot hot path
(REG decisions, a few boxes each); the others are numpy and broadcast.

NaN coordinates propagate: a distance involving NaN is NaN, and NaN compares
False, so a NaN segment never counts as met (``agent.constraints`` uses that to
constrain some steps only).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers.abstraction.grid import quantise, quantise_one

_TINY = 1e-300  # guards the division for zero-length segments (their t is then 0)


def _dot(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]


def _cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def point_segment_distance(p: ArrayLike, a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Distance from points to segments ``[a, b]``; points ``(..., 2)``, broadcast.

    A zero-length segment (``a == b``) is the point ``a``.
    """
    p, a, b = (np.asarray(v, dtype=np.float64) for v in (p, a, b))
    d = b - a
    r = p - a
    t = np.clip(_dot(r, d) / np.maximum(_dot(d, d), _TINY), 0.0, 1.0)
    e = r - d * t[..., None]
    return np.hypot(e[..., 0], e[..., 1])


def segments_cross(a0: ArrayLike, a1: ArrayLike, b0: ArrayLike, b1: ArrayLike) -> NDArray[np.bool_]:
    """Whether segments properly cross (each one's ends strictly on both sides of the
    other's line); points ``(..., 2)``, broadcast. Touching and collinear overlaps
    are False: there an end point lies on the other segment, which the point
    distances of :func:`segment_distance` find."""
    a0, a1, b0, b1 = (np.asarray(v, dtype=np.float64) for v in (a0, a1, b0, b1))
    da, db = a1 - a0, b1 - b0
    o1, o2 = _cross(da, b0 - a0), _cross(da, b1 - a0)
    o3, o4 = _cross(db, a0 - b0), _cross(db, a1 - b0)
    return (o1 * o2 < 0) & (o3 * o4 < 0)


def segment_distance(
    a0: ArrayLike, a1: ArrayLike, b0: ArrayLike, b1: ArrayLike
) -> NDArray[np.float64]:
    """Distance between segments ``[a0, a1]`` and ``[b0, b1]``; points ``(..., 2)``, broadcast.

    In the plane two disjoint segments are closest at an end point of one of
    them, so the distance is 0 if they cross and otherwise the least of the four
    end-point-to-segment distances. Exact for zero-length segments (points),
    parallel and collinear segments.

    Returns:
        ``(...)`` distances [same unit as the points].
    """
    a0, a1, b0, b1 = (np.asarray(v, dtype=np.float64) for v in (a0, a1, b0, b1))
    d = np.minimum(
        np.minimum(point_segment_distance(a0, b0, b1), point_segment_distance(a1, b0, b1)),
        np.minimum(point_segment_distance(b0, a0, a1), point_segment_distance(b1, a0, a1)),
    )
    return np.where(segments_cross(a0, a1, b0, b1), 0.0, d)


def capsules_meet(
    a0: ArrayLike,
    a1: ArrayLike,
    ra: ArrayLike,
    b0: ArrayLike,
    b1: ArrayLike,
    rb: ArrayLike,
) -> NDArray[np.bool_]:
    """Whether capsules (segment ``[a0, a1]`` grown by ``ra``, ``[b0, b1]`` by ``rb``)
    overlap: their segments closer than ``ra + rb`` (touching, distance equal to
    the sum, does not count). Points ``(..., 2)`` and radii ``(...)`` broadcast."""
    return segment_distance(a0, a1, b0, b1) < np.asarray(ra) + np.asarray(rb)


def boxes_meet(a: ArrayLike, b: ArrayLike) -> NDArray[np.bool_]:
    """Whether closed boxes ``(..., 4)`` = ``(x_lo, x_hi, y_lo, y_hi)`` intersect
    (touching counts), broadcasting."""
    a, b = np.asarray(a), np.asarray(b)
    return (
        (a[..., 0] <= b[..., 1])
        & (b[..., 0] <= a[..., 1])
        & (a[..., 2] <= b[..., 3])
        & (b[..., 2] <= a[..., 3])
    )


def boxes_meet_one(a: Sequence[float], b: Sequence[float]) -> bool:
    """:func:`boxes_meet` of two boxes ``(4,)``, in scalar arithmetic."""
    return a[0] <= b[1] and b[0] <= a[1] and a[2] <= b[3] and b[2] <= a[3]


def box_distance(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Euclidean distance between closed boxes ``(..., 4)`` (0 where they meet)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    gx = np.maximum(0.0, np.maximum(a[..., 0] - b[..., 1], b[..., 0] - a[..., 1]))
    gy = np.maximum(0.0, np.maximum(a[..., 2] - b[..., 3], b[..., 2] - a[..., 3]))
    return np.hypot(gx, gy)


def span_box_one(
    i0: float, j0: float, i1: float, j1: float, hx: float, hy: float
) -> tuple[float, float, float, float]:
    """Bounding box of the boxes of half-width ``(hx, hy)`` around cells ``(i0, j0)``
    and ``(i1, j1)`` (a step's swept eps-box, grid units), in scalar arithmetic."""
    return (min(i0, i1) - hx, max(i0, i1) + hx, min(j0, j1) - hy, max(j0, j1) + hy)


def span_box_parts(
    c0: NDArray[np.int64], c1: NDArray[np.int64], half: tuple[float, float]
) -> tuple[NDArray[np.float64], ...]:
    """:func:`span_box_one` on arrays, as four arrays ``(x_lo, x_hi, y_lo, y_hi)`` of the
    batch shape of cells ``(..., 2)`` (no stacking: the local search's hot loop)."""
    lo = np.minimum(c0, c1)
    hi = np.maximum(c0, c1)
    return (lo[..., 0] - half[0], hi[..., 0] + half[0], lo[..., 1] - half[1], hi[..., 1] + half[1])


def span_boxes(
    c0: NDArray[np.int64], c1: NDArray[np.int64], half: tuple[float, float]
) -> NDArray[np.float64]:
    """:func:`span_box_one` on arrays: cells ``(..., 2)`` -> boxes ``(..., 4)``."""
    return np.stack(span_box_parts(c0, c1, half), axis=-1).astype(np.float64)


def parts_meet_box(
    parts: tuple[NDArray[np.float64], ...], box: Sequence[float]
) -> NDArray[np.bool_]:
    """:func:`boxes_meet` of boxes given as :func:`span_box_parts` and one box ``(4,)``."""
    x_lo, x_hi, y_lo, y_hi = parts
    return (x_lo <= box[1]) & (box[0] <= x_hi) & (y_lo <= box[3]) & (box[2] <= y_hi)


def parts_hull(parts: tuple[NDArray[np.float64], ...]) -> NDArray[np.float64]:
    """``(4,)`` the bounding box of boxes given as :func:`span_box_parts` (non-empty)."""
    return np.array([parts[0].min(), parts[1].max(), parts[2].min(), parts[3].max()])


__all__ = [
    "box_distance",
    "boxes_meet",
    "boxes_meet_one",
    "capsules_meet",
    "parts_hull",
    "parts_meet_box",
    "point_segment_distance",
    "quantise",
    "quantise_one",
    "segment_distance",
    "segments_cross",
    "span_box_one",
    "span_box_parts",
    "span_boxes",
]
