"""The shapely helpers: convex pieces, polygon checks, free space."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import MultiPolygon, Point, Polygon

from zonoenv.geometry import (
    box_polygon,
    convex_pieces,
    free_space,
    polygon_edges,
    polygon_problem,
)

L_SHAPE = Polygon([(0, 0), (3, 0), (3, 1), (1, 1), (1, 3), (0, 3)])

coord = st.floats(-10, 10, allow_nan=False)
centres = st.tuples(coord, coord)


@st.composite
def star_polygons(draw: st.DrawFn) -> Polygon:
    """A simple polygon, star-shaped about its centre, usually concave."""
    k = draw(st.integers(3, 12))
    cx, cy = draw(centres)
    jitter = draw(st.lists(st.floats(0, 0.8), min_size=k, max_size=k))
    radii = draw(st.lists(st.floats(0.3, 3), min_size=k, max_size=k))
    angles = [2 * math.pi * (j + jitter[j]) / k for j in range(k)]
    return Polygon(
        [(cx + r * math.cos(a), cy + r * math.sin(a)) for a, r in zip(angles, radii, strict=True)]
    )


# --------------------------------------------------------------------------- convex pieces


def _union_of(pieces: list[np.ndarray]) -> Polygon:
    return shapely.union_all([Polygon(p) for p in pieces])


def _assert_pieces(geom, pieces: list[np.ndarray]) -> None:
    for p in pieces:
        poly = Polygon(p)
        assert poly.is_valid
        assert poly.area == pytest.approx(poly.convex_hull.area, rel=1e-9)  # convex
        ring = shapely.LinearRing(p)
        assert ring.is_ccw  # counter-clockwise
    # The pieces tile the polygon: same union, disjoint interiors (areas add up).
    assert _union_of(pieces).symmetric_difference(geom).area == pytest.approx(0, abs=1e-9)
    assert sum(Polygon(p).area for p in pieces) == pytest.approx(geom.area, rel=1e-9)


def test_convex_pieces_split_an_l_shape():
    pieces = convex_pieces(L_SHAPE)
    assert len(pieces) >= 2
    _assert_pieces(L_SHAPE, pieces)


def test_convex_pieces_keep_a_convex_polygon_whole():
    hexagon = Polygon(
        [(-1.5, -1.5), (0.5, -1.5), (1.5, -0.5), (1.5, 1.5), (-0.5, 1.5), (-1.5, 0.5)]
    )
    pieces = convex_pieces(hexagon)
    assert len(pieces) == 1
    _assert_pieces(hexagon, pieces)
    # A box with a redundant collinear vertex comes back as four corners.
    box = Polygon([(0, 0), (1, 0), (2, 0), (2, 1), (0, 1)])
    (piece,) = convex_pieces(box)
    assert len(piece) == 4


def test_convex_pieces_of_multipolygons_and_holes():
    two = MultiPolygon([L_SHAPE, box_polygon((5, 6, 5, 6))])
    _assert_pieces(two, convex_pieces(two))
    ring = box_polygon((0, 4, 0, 4)).difference(box_polygon((1, 3, 1, 3)))
    pieces = convex_pieces(ring)
    assert len(pieces) >= 4
    _assert_pieces(ring, pieces)
    assert convex_pieces(shapely.GeometryCollection()) == []


@given(star_polygons())
def test_convex_pieces_of_random_simple_polygons(poly):
    assert polygon_problem(np.asarray(poly.exterior.coords)[:-1]) is None
    _assert_pieces(poly, convex_pieces(poly))


# --------------------------------------------------------------------------- polygon checks


@pytest.mark.parametrize(
    "vertices, words",
    [
        ([[0, 0], [1, 0]], "at least 3"),
        ([[0, 0], [1, 1], [2, 2]], "degenerate"),
        ([[0, 0], [1, 1], [2, 2], [3, 3]], "degenerate"),
        ([[0, 0], [0, 0], [0, 0]], "degenerate"),
        ([[0, 0], [2, 2], [2, 0], [0, 2]], "self-intersecting"),  # bow-tie
        ([[0, 0], [2, 0], [1, 0], [1, 1]], "self-intersecting"),  # spike back along an edge
        ([[0, 0], [1, 0], [float("nan"), 1]], "finite"),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], "[x, y]"),
        ([0, 1, 2], "[x, y]"),
    ],
)
def test_polygon_problem_names_the_problem(vertices, words):
    problem = polygon_problem(vertices)
    assert problem is not None and words in problem


@pytest.mark.parametrize(
    "vertices",
    [
        [[0, 0], [1, 0], [0, 1]],
        [[0, 0], [0, 1], [1, 0]],  # clockwise is fine
        list(L_SHAPE.exterior.coords)[:-1],
    ],
)
def test_polygon_problem_accepts_simple_polygons(vertices):
    assert polygon_problem(vertices) is None


# --------------------------------------------------------------------------- boxes, free space


def test_box_polygon_uses_the_scenario_order():
    assert box_polygon((1, 2, 3, 5)).bounds == (1, 3, 2, 5)  # shapely: xmin, ymin, xmax, ymax


def test_free_space_of_an_empty_workspace_is_the_shrunk_rectangle():
    ws = box_polygon((0, 10, 0, 6))
    free = free_space(ws, shapely.GeometryCollection(), 1.0)
    assert free.symmetric_difference(box_polygon((1, 9, 1, 5))).area == pytest.approx(0)
    assert free_space(ws, shapely.GeometryCollection(), 0.0).equals(ws)


def test_free_space_keeps_the_margin_from_obstacles_and_walls():
    ws = box_polygon((0, 10, 0, 10))
    obstacle = box_polygon((4, 6, 4, 6))
    free = free_space(ws, obstacle, 0.5)
    grown = 4 + 4 * 2 * 0.5 + math.pi * 0.25  # box plus its 0.5 m rim
    assert free.area == pytest.approx(81 - grown, rel=1e-3)
    assert free.covers(Point(5, 6.6)) and not free.covers(Point(5, 6.4))
    assert free.covers(Point(0.6, 5)) and not free.covers(Point(0.4, 5))
    # The rim is round at a corner: (6.4, 6.4) is 0.57 m from it, (6.3, 6.3) only 0.42 m.
    assert free.covers(Point(6.4, 6.4)) and not free.covers(Point(6.3, 6.3))


def test_free_space_splits_at_a_gap_narrower_than_twice_the_margin():
    ws = box_polygon((0, 10, 0, 4))
    wall = shapely.union_all([box_polygon((5, 5.2, 0, 1.9)), box_polygon((5, 5.2, 2.1, 4))])
    assert len(shapely.get_parts(free_space(ws, wall, 0.11))) == 2  # gap 0.2 < 0.22
    assert len(shapely.get_parts(free_space(ws, wall, 0.09))) == 1  # gap 0.2 > 0.18


def test_polygon_edges_of_a_box_and_a_hole():
    ring = box_polygon((0, 4, 0, 4)).difference(box_polygon((1, 3, 1, 3)))
    edges = polygon_edges(ring)
    assert edges.shape == (8, 2, 2)
    lengths = np.linalg.norm(edges[:, 1] - edges[:, 0], axis=1)
    assert sorted(lengths) == pytest.approx([2] * 4 + [4] * 4)
    assert polygon_edges(shapely.GeometryCollection()).shape == (0, 2, 2)


def _edges_ring_by_ring(geom) -> np.ndarray:
    """polygon_edges as it was written before it was vectorised: one ring at a time."""
    segs = []
    for ring in shapely.get_rings(shapely.get_parts(geom)):
        c = np.asarray(ring.coords, dtype=np.float64)
        segs.append(np.stack([c[:-1], c[1:]], axis=1))
    return np.concatenate(segs, axis=0) if segs else np.zeros((0, 2, 2))


@settings(max_examples=40)
@given(st.lists(star_polygons(), min_size=1, max_size=6))
def test_polygon_edges_are_those_of_the_ring_by_ring_loop_bit_for_bit(polys):
    union = shapely.union_all(polys)  # holes and several parts arise
    new, old = polygon_edges(union), _edges_ring_by_ring(union)
    assert new.dtype == old.dtype and new.shape == old.shape
    assert new.tobytes() == old.tobytes()


def test_a_regions_convex_pieces_are_made_once_and_equal_the_functions():
    from zonoenv.scenario import Region

    ell = Region.from_polygon([(0, 0), (2, 0), (2, 0.5), (0.5, 0.5), (0.5, 2), (0, 2)])
    box = Region.box(1.0, 2.0, 3.0, 5.0)
    for region in (ell, box):
        pieces = region.convex_pieces
        assert region.convex_pieces is pieces  # cached on the region
        fresh = convex_pieces(region.polygon)
        assert len(pieces) == len(fresh)
        for a, b in zip(pieces, fresh, strict=True):
            assert np.array_equal(a, b)  # the same vertices in the same order, bit for bit
            assert not a.flags.writeable  # the cache cannot be changed through a caller
    assert len(ell.convex_pieces) >= 2 and len(box.convex_pieces) == 1
