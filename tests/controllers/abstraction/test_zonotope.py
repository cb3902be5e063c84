"""The covering's zonotopes: exact area, support function, corners, symmetry."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st
from shapely import affinity
from shapely.geometry import Point, Polygon

from controllers.abstraction.zonotope import zonotope_polygon

coord = st.floats(-10, 10, allow_nan=False)
centres = st.tuples(coord, coord)


def _det(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


@st.composite
def generator_matrices(draw: st.DrawFn, k_min: int = 1, k_max: int = 6) -> np.ndarray:
    """A ``(2, k)`` matrix of generators that span the plane (area well away from 0)."""
    k = draw(st.integers(max(2, k_min), k_max))
    angles = draw(
        st.lists(st.floats(0, math.pi), min_size=k, max_size=k).filter(
            lambda a: max(a) - min(a) > 0.2 and max(a) - min(a) < math.pi - 0.2
        )
    )
    lengths = draw(st.lists(st.floats(0.1, 5), min_size=k, max_size=k))
    signs = draw(st.lists(st.sampled_from([-1.0, 1.0]), min_size=k, max_size=k))
    return np.array(
        [
            [s * r * math.cos(a) for a, r, s in zip(angles, lengths, signs, strict=True)],
            [s * r * math.sin(a) for a, r, s in zip(angles, lengths, signs, strict=True)],
        ]
    )


@given(centres, generator_matrices(k_min=2, k_max=2))
def test_zonotope_of_two_generators_has_area_4_det_and_corners_c_pm_g1_pm_g2(c, g):
    """{c + G xi : |xi|_inf <= 1} of a 2x2 G is a parallelogram of area 4 |det G|."""
    z = zonotope_polygon(c, g)
    assert isinstance(z, Polygon) and z.is_valid
    assert z.area == pytest.approx(4 * abs(np.linalg.det(g)), rel=1e-9)
    grown = z.buffer(1e-9)
    for s1 in (-1, 1):
        for s2 in (-1, 1):
            corner = np.asarray(c) + s1 * g[:, 0] + s2 * g[:, 1]
            assert grown.covers(Point(corner))
    assert len(z.exterior.coords) - 1 == 4
    assert z.centroid.x == pytest.approx(c[0], abs=1e-9)
    assert z.centroid.y == pytest.approx(c[1], abs=1e-9)


@given(centres, generator_matrices(), st.integers(0, 2**32 - 1))
def test_zonotope_support_function_and_area(c, g, seed):
    """Exact description: h(d) = d.c + sum_i |d.g_i|, area = 4 sum_{i<j} |det(g_i, g_j)|."""
    z = zonotope_polygon(c, g)
    k = g.shape[1]
    area = 4 * sum(abs(_det(g[:, i], g[:, j])) for i in range(k) for j in range(i + 1, k))
    assert z.area == pytest.approx(area, rel=1e-9)
    assert len(z.exterior.coords) - 1 <= 2 * k
    verts = np.asarray(z.exterior.coords)[:-1]
    rng = np.random.default_rng(seed)
    for d in rng.normal(size=(8, 2)):
        support = float(d @ np.asarray(c) + np.abs(d @ g).sum())
        assert float(np.max(verts @ d)) == pytest.approx(support, rel=1e-9, abs=1e-9)
    # Points c + G xi with |xi|_inf <= 1 lie inside; the zonotope is symmetric about c.
    xi = rng.uniform(-1, 1, size=(32, k))
    pts = np.asarray(c) + xi @ g.T
    assert shapely.covers(z.buffer(1e-9), shapely.points(pts)).all()
    mirrored = affinity.scale(z, -1, -1, origin=tuple(c))
    assert mirrored.symmetric_difference(z).area == pytest.approx(0, abs=1e-9 * z.area)


def test_zonotope_unit_square():
    """The identity generators give the square [-1, 1]^2 around c (not [-0.5, 0.5]^2)."""
    z = zonotope_polygon([2.0, 3.0], np.eye(2))
    assert z.bounds == pytest.approx((1.0, 2.0, 3.0, 4.0))
    assert z.area == pytest.approx(4.0)


def test_generators_that_do_not_span_the_plane_are_refused():
    with pytest.raises(ValueError, match="full rank 2"):
        zonotope_polygon([0.0, 0.0], [[1.0, 2.0], [1.0, 2.0]])
