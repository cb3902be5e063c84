"""The online geometry kernel against shapely, degenerate inputs included."""

from __future__ import annotations

import math

import numpy as np
import shapely
from hypothesis import assume, example, given
from hypothesis import strategies as st

from controllers.abstraction.grid import state_grid
from controllers.coordination import search
from controllers.coordination.geometry import (
    box_distance,
    boxes_meet,
    boxes_meet_one,
    capsules_meet,
    point_segment_distance,
    quantise,
    quantise_one,
    segment_distance,
    span_box_one,
    span_boxes,
)

# rounded to 1e-6 m: no sub-normal magnitudes (GEOS warns on them); degenerate cases are
# built exactly below
coord = st.floats(-5, 5, allow_nan=False, allow_infinity=False).map(lambda v: round(v, 6))
point = st.tuples(coord, coord)


def _geom(a, b):
    """The shapely geometry of segment ``[a, b]`` (a Point when it has zero length)."""
    if tuple(a) == tuple(b):
        return shapely.Point(a)
    return shapely.LineString([a, b])


@st.composite
def segment_pairs(draw):
    """Two segments, often degenerate: zero length, coincident, shared end points,
    parallel or collinear."""
    a0, a1, b0, b1 = (draw(point) for _ in range(4))
    kind = draw(
        st.sampled_from(
            [
                "free",
                "a_point",
                "b_point",
                "both_points",
                "same_point",
                "shared_end",
                "parallel",
                "collinear",
            ]
        )
    )
    if kind in ("a_point", "both_points"):
        a1 = a0
    if kind in ("b_point", "both_points"):
        b1 = b0
    if kind == "same_point":
        a1 = b0 = b1 = a0
    if kind == "shared_end":
        b0 = a1
    if kind in ("parallel", "collinear"):
        off = (0.0, 0.0) if kind == "collinear" else draw(point)
        # rounded like ``coord``: an unrounded t of 1e-207 made a segment whose squared
        # length underflows, where GEOS itself returns inf (a CI example)
        s, t = (draw(st.floats(-2, 2).map(lambda v: round(v, 6))) for _ in range(2))
        d = (a1[0] - a0[0], a1[1] - a0[1])
        b0 = (a0[0] + s * d[0] + off[0], a0[1] + s * d[1] + off[1])
        b1 = (a0[0] + t * d[0] + off[0], a0[1] + t * d[1] + off[1])
    return a0, a1, b0, b1


@given(segment_pairs())
def test_segment_distance_matches_shapely(seg):
    a0, a1, b0, b1 = seg
    got = float(segment_distance(np.array(a0), np.array(a1), np.array(b0), np.array(b1)))
    want = shapely.distance(_geom(a0, a1), _geom(b0, b1))
    assert abs(got - want) <= 1e-9 * (1 + want), (got, want)
    # symmetric in the two segments and in each one's direction
    again = float(segment_distance(np.array(b1), np.array(b0), np.array(a1), np.array(a0)))
    assert abs(again - got) <= 1e-9 * (1 + want)


@given(point, point, point)
def test_point_segment_distance_matches_shapely(p, a, b):
    got = float(point_segment_distance(np.array(p), np.array(a), np.array(b)))
    want = shapely.distance(shapely.Point(p), _geom(a, b))
    assert abs(got - want) <= 1e-9 * (1 + want)


def test_segment_distance_batches_broadcast():
    rng = np.random.default_rng(1)
    a0, a1 = rng.normal(size=(2, 50, 1, 2))
    b0 = rng.normal(size=(1, 7, 2))
    b1 = b0.copy()  # points: the degenerate case of the close-range constraint
    b1[0, :3] += rng.normal(size=(3, 2))
    got = segment_distance(a0, a1, b0, b1)
    assert got.shape == (50, 7)
    for i in range(50):
        for j in range(7):
            want = shapely.distance(_geom(a0[i, 0], a1[i, 0]), _geom(b0[0, j], b1[0, j]))
            assert abs(got[i, j] - want) < 1e-9


def test_regression_segment_to_point_is_not_the_start_point_distance():
    """Issue 9: with the other segment a single point, the old search.segment_distance
    returned the distance from this segment's start point (sqrt 2 here, not 1)."""
    a0, a1 = np.array([0.0, 0.0]), np.array([2.0, 0.0])
    p = np.array([1.0, 1.0])
    assert search.segment_distance(a0, a1, p, p) == 1.0
    assert search.segment_distance(p, p, a0, a1) == 1.0
    rng = np.random.default_rng(0)
    pts = rng.uniform(-3, 3, size=(5000, 3, 2))
    got = search.segment_distance(pts[:, 0], pts[:, 1], pts[:, 2], pts[:, 2])
    want = shapely.distance(shapely.linestrings(pts[:, :2]), shapely.points(pts[:, 2]))
    assert np.abs(got - want).max() < 1e-9


def test_nan_segments_never_meet():
    nan = np.full(2, np.nan)
    z = np.zeros(2)
    assert not capsules_meet(z, z, 1.0, nan, nan, 1.0)


@given(segment_pairs(), st.floats(0, 2), st.floats(0, 2))
@example(seg=((0.0, 0.0), (0.0, 1.0), (0.0, 0.0), (0.0, 1e-6)), ra=0.0, rb=1.0)
def test_capsules_meet_matches_shapely(seg, ra, rb):
    a0, a1, b0, b1 = seg
    d = shapely.distance(_geom(a0, a1), _geom(b0, b1))
    assume(abs(d - (ra + rb)) > 1e-9)
    got = bool(capsules_meet(np.array(a0), np.array(a1), ra, np.array(b0), np.array(b1), rb))
    assert got == (d < ra + rb)


@st.composite
def box_pairs(draw):
    """Two boxes (x_lo, x_hi, y_lo, y_hi), often touching along an edge or at a corner."""

    def box():
        x, y = draw(point)
        w, h = draw(st.floats(0.01, 3)), draw(st.floats(0.01, 3))
        return [x, x + w, y, y + h]

    a, b = box(), box()
    kind = draw(st.sampled_from(["free", "edge_x", "edge_y", "corner", "inside", "same"]))
    if kind in ("edge_x", "corner"):
        w = b[1] - b[0]
        b[0] = a[1]
        b[1] = b[0] + w
    if kind in ("edge_y", "corner"):
        h = b[3] - b[2]
        b[2] = a[3]
        b[3] = b[2] + h
    if kind == "inside":
        b = [a[0] + 0.25 * (a[1] - a[0]), a[1] - 0.25 * (a[1] - a[0]), a[2], a[3]]
    if kind == "same":
        b = list(a)
    return a, b


def _box(b):
    return shapely.box(b[0], b[2], b[1], b[3])


@given(box_pairs())
def test_boxes_meet_and_distance_match_shapely(pair):
    a, b = pair
    want_meet = shapely.intersects(_box(a), _box(b))
    assert bool(boxes_meet(np.array(a), np.array(b))) == want_meet
    assert boxes_meet_one(a, b) == want_meet
    assert boxes_meet_one(b, a) == want_meet
    want = shapely.distance(_box(a), _box(b))
    assert abs(float(box_distance(np.array(a), np.array(b))) - want) <= 1e-9 * (1 + want)


@given(st.tuples(*[st.integers(-20, 20)] * 4), st.floats(0, 3), st.floats(0, 3))
def test_span_box_is_the_bounding_box_of_the_two_cell_boxes(cells, hx, hy):
    i0, j0, i1, j1 = cells
    union = shapely.union(
        shapely.box(i0 - hx, j0 - hy, i0 + hx, j0 + hy),
        shapely.box(i1 - hx, j1 - hy, i1 + hx, j1 + hy),
    )
    x0, y0, x1, y1 = union.bounds if not union.is_empty else (i0, j0, i0, j0)
    got = span_box_one(i0, j0, i1, j1, hx, hy)
    if hx > 0 and hy > 0:
        assert np.allclose(got, (x0, x1, y0, y1))
    vec = span_boxes(np.array([i0, j0]), np.array([i1, j1]), (hx, hy))
    assert np.allclose(vec, got)


GRID = state_grid((-1.3, -2.0, -math.pi), (4.0, 3.1, math.pi), (0.05, 0.07, 0.2))


@given(st.floats(-1.3, 4.0), st.floats(-2.0, 3.1))
def test_quantise_is_the_nearest_grid_point(x, y):
    for d, c in enumerate((x, y)):
        ks = np.arange(-2, GRID.shape[d] + 2)  # the lattice goes on past the grid's ends
        gaps = np.abs(GRID.first[d] + ks * GRID.step[d] - c)
        order = np.argsort(gaps)
        assume(gaps[order[1]] - gaps[order[0]] > 1e-9)  # not a tie between two points
        want = int(ks[order[0]])
        assert int(quantise(np.array([c]), GRID.first[d : d + 1], GRID.step[d : d + 1])[0]) == want
        assert quantise_one(c, float(GRID.first[d]), float(GRID.step[d])) == want
    both = quantise([x, y], GRID.first[:2], GRID.step[:2])
    assert np.array_equal(GRID.index([x, y, 0.0])[:2], both)
