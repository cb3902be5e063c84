"""The compiled point-in-area test of the generator's placement against shapely's
``contains_xy``, and the exact shortcuts of the layout path (box pieces, rank test)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from zonoenv.geometry import _clearly_full_rank, convex_pieces, polygon_problem
from zonoenv.scenario.parts import Region
from zonoenv.scenarios import generators as gen
from zonoenv.scenarios.point_in_area import (
    INSIDE,
    OUTSIDE,
    UNSURE,
    area_rings,
    first_contained,
    locate,
)


def _areas(seed: int) -> list:
    """The free-space component and the goal area of one random_scenario attempt."""
    rng = np.random.default_rng(seed)
    size = 12.6
    obstacles = gen._random_obstacles(rng, 8, size)
    union = shapely.union_all([o.polygon for o in obstacles])
    free = shapely.box(0, 0, size, size).buffer(-0.45, join_style="mitre")
    free = free.difference(union.buffer(0.45 * gen._CIRCUMSCRIBE, quad_segs=16))
    comp = max(shapely.get_parts(free), key=lambda g: g.area)
    goal = comp.intersection(gen._goal_centres(obstacles, size, 0.45, 0.4))
    return [free, comp, goal]


def _check(geom, pts: np.ndarray) -> None:
    rings = area_rings(geom)
    assert rings is not None
    xy, off = rings
    want = shapely.contains_xy(geom, pts[:, 0], pts[:, 1])
    got = np.array([locate(xy, off, float(x), float(y)) for x, y in pts])
    sure = got != UNSURE
    assert (want[sure] == (got[sure] == INSIDE)).all()
    for k in range(0, len(pts) - 7, 7):  # first_contained: shapely's first, whatever the mask
        ok = np.zeros(len(pts), dtype=bool)
        ok[k : k + 7] = True
        hits = np.flatnonzero(want & ok)
        assert first_contained(geom, rings, pts, ok) == (hits[0] if len(hits) else -1)


@pytest.mark.parametrize("seed", range(6))
def test_locate_agrees_with_contains_xy_on_generator_areas(seed):
    rng = np.random.default_rng(seed)
    for geom in _areas(seed):
        if geom.is_empty:
            continue
        random = rng.uniform(-0.5, 13.1, size=(2000, 2))
        verts = shapely.get_coordinates(geom)  # on the boundary: unsure, then shapely
        ring = shapely.get_coordinates(shapely.get_rings(shapely.get_parts(geom))[0])
        mids = 0.5 * (ring[:-1] + ring[1:])
        _check(geom, np.concatenate([random, verts, mids]))


def test_boundary_points_are_unsure_and_holes_and_islands_count():
    outer = shapely.box(0.0, 0.0, 10.0, 10.0)
    hole = shapely.box(2.0, 2.0, 8.0, 8.0)
    island = shapely.box(4.0, 4.0, 6.0, 6.0)
    area = shapely.union(outer.difference(hole), island)
    xy, off = area_rings(area)
    assert locate(xy, off, 1.0, 1.0) == INSIDE
    assert locate(xy, off, 3.0, 3.0) == OUTSIDE  # in the hole
    assert locate(xy, off, 5.0, 5.0) == INSIDE  # on the island
    assert locate(xy, off, 11.0, 5.0) == OUTSIDE
    for x, y in [(0.0, 5.0), (5.0, 0.0), (2.0, 2.0), (4.0, 5.0), (5.0, 8.0), (10.0, 10.0)]:
        assert locate(xy, off, x, y) == UNSURE
    pts = np.array([[0.0, 5.0], [2.0, 5.0], [1.0, 5.0]])
    assert first_contained(area, (xy, off), pts, np.ones(3, dtype=bool)) == 2


def test_areas_with_lines_are_left_to_shapely():
    line = shapely.LineString([(2, 0), (3, 0)])
    mixed = shapely.GeometryCollection([shapely.box(0, 0, 1, 1), line])
    assert area_rings(mixed) is None
    pts = np.array([[2.5, 0.0], [0.5, 0.5]])
    want = shapely.contains_xy(mixed, pts[:, 0], pts[:, 1])
    hits = np.flatnonzero(want)
    assert first_contained(mixed, None, pts, np.ones(2, dtype=bool)) == hits[0]
    assert first_contained(shapely.box(0, 0, 1, 1), None, pts, np.zeros(2, dtype=bool)) == -1


@settings(max_examples=60, deadline=None)
@given(
    x0=st.floats(-100, 100), y0=st.floats(-100, 100),
    w=st.floats(1e-6, 50), h=st.floats(1e-6, 50),
)  # fmt: skip
def test_box_pieces_are_the_general_paths(x0, y0, w, h):
    box = Region.box(x0, x0 + w, y0, y0 + h)
    x_lo, x_hi, y_lo, y_hi = box.coords
    if not (x_lo < x_hi and y_lo < y_hi):
        return
    (fast,) = box.convex_pieces
    (slow,) = convex_pieces(box.polygon)
    assert fast.dtype == slow.dtype and fast.tobytes() == slow.tobytes()


def test_rank_shortcut_only_answers_rank_two():
    rng = np.random.default_rng(3)
    for k in range(400):
        n = int(rng.integers(3, 9))
        pts = rng.uniform(-5, 5, size=(n, 2))
        if k % 2:  # nearly on a line: the shortcut must decline or agree
            t = rng.uniform(-5, 5, size=n)
            pts = np.stack([t, 0.3 * t + rng.normal(0, 10.0 ** -rng.uniform(3, 14), n)], 1)
        c = pts - pts.mean(axis=0)
        if _clearly_full_rank(c):
            assert np.linalg.matrix_rank(c, tol=1e-9) == 2
    line = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]])
    assert not _clearly_full_rank(line - line.mean(axis=0))
    assert polygon_problem(line) == "is degenerate (all vertices on one line)"
    assert polygon_problem([(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)]) is None


def test_obstacle_kinds_are_drawn_as_rng_choice_draws_them():
    a, b = np.random.default_rng(11), np.random.default_rng(11)
    for _ in range(2000):
        assert gen._KINDS[int(a.integers(0, len(gen._KINDS)))] == b.choice(list(gen._KINDS))
        assert a.uniform(0.0, 1.0) == b.uniform(0.0, 1.0)
    assert math.isfinite(gen._CIRCUMSCRIBE)
