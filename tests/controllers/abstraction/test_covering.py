"""Alg. 1: the covering covers, its generators are full rank, eq. (6) scales by 1 + eps."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st
from shapely import affinity

from controllers.abstraction.covering import Covering, cover, cover_scenario, lattice_shape
from zonoenv.scenario import load

SHIPPED = ["paper", "scots_vehicle", "corridor_swap", "crossing", "circle_swap"]


def _assert_covers(covering: Covering, bounds) -> None:
    (x0, x1), (y0, y1) = bounds
    workspace = shapely.box(x0, y0, x1, y1)
    union = shapely.union_all([covering.zonotope(i, expanded=False) for i in range(covering.m)])
    assert workspace.difference(union).area <= 1e-9 * workspace.area
    for g in covering.generators:
        assert g.shape[0] == 2 and g.shape[1] >= 2
        assert np.linalg.matrix_rank(g) == 2
    inside = shapely.contains_xy(workspace, covering.centers[:, 0], covering.centers[:, 1])
    assert inside.all()


def test_paper_gets_its_64_cells():
    covering = cover_scenario(load("paper"))
    assert covering.m == 64
    assert covering.lattice == (8, 8)
    assert covering.eps == 0.2
    _assert_covers(covering, ((0.0, 16.0), (0.0, 10.0)))


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_scenarios_are_covered(name):
    scenario = load(name)
    covering = cover_scenario(scenario)
    assert covering.m >= scenario.abstraction.zonotopes
    _assert_covers(covering, scenario.bounds)


@given(
    x0=st.floats(-20, 20),
    y0=st.floats(-20, 20),
    width=st.floats(0.5, 40),
    height=st.floats(0.5, 40),
    m=st.integers(3, 200),
    eps=st.floats(0.0, 0.5),
)
def test_random_coverings_cover_with_full_rank_generators(x0, y0, width, height, m, eps):
    bounds = ((x0, x0 + width), (y0, y0 + height))
    covering = cover(bounds, m, eps)
    assert covering.m >= m
    _assert_covers(covering, bounds)
    again = cover(bounds, m, eps)
    np.testing.assert_array_equal(again.centers, covering.centers)  # deterministic


def test_generators_are_differences_to_neighbour_centres():
    covering = cover(((0.0, 16.0), (0.0, 10.0)), 64, 0.2)
    for i, g in enumerate(covering.generators):
        expected = (covering.centers[covering.neighbours[i]] - covering.centers[i]).T
        np.testing.assert_allclose(g, expected)  # eq. (4)


@pytest.mark.parametrize("eps", [0.0, 0.15, 0.2, 0.5])
def test_expansion_scales_generators_by_one_plus_eps(eps):
    covering = cover(((0.0, 16.0), (0.0, 10.0)), 64, eps)
    for i in (0, 9, 63):
        c = covering.centers[i]
        scaled = affinity.scale(
            covering.zonotope(i, expanded=False), 1 + eps, 1 + eps, origin=(*c,)
        )
        assert covering.polygons[i].symmetric_difference(scaled).area < 1e-9
    # neighbours now overlap by eps * the lattice step: 0.2 * 2 m in x, 0.2 * 1.25 m in y
    overlap = covering.polygons[0].intersection(covering.polygons[1])
    assert overlap.bounds[2] - overlap.bounds[0] == pytest.approx(eps * 2.0)
    overlap = covering.polygons[0].intersection(covering.polygons[8])
    assert overlap.bounds[3] - overlap.bounds[1] == pytest.approx(eps * 1.25)


def test_m_grows_past_numbers_without_a_good_lattice():
    assert lattice_shape(7, 1.0, 1.0) is None  # prime
    assert cover(((0, 1), (0, 1)), 7, 0.1).m == 8  # 2 x 4, aspect ratio 2
    corridor = cover(((0.0, 14.0), (0.0, 2.5)), 4, 0.2)  # 2 x 2 would give 7 x 1.25 m cells
    assert corridor.lattice == (6, 2)
    _assert_covers(corridor, ((0.0, 14.0), (0.0, 2.5)))


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"m": 2}, "m"),
        ({"m": 64.0}, "m"),
        ({"m": True}, "m"),
        ({"eps": -0.1}, "eps"),
        ({"eps": float("nan")}, "eps"),
        ({"bounds": ((1.0, 0.0), (0.0, 1.0))}, "bounds"),
        ({"bounds": ((0.0, float("inf")), (0.0, 1.0))}, "bounds"),
        ({"bounds": (0.0, 1.0)}, "bounds"),
        ({"max_m": 10}, "max_m"),
    ],
)
def test_bad_arguments_name_the_argument(kwargs, word):
    args = {"bounds": ((0.0, 16.0), (0.0, 10.0)), "m": 64, "eps": 0.2} | kwargs
    with pytest.raises(ValueError, match=rf"cover: {word} "):
        cover(**args)


def test_max_m_is_a_limit():
    with pytest.raises(ValueError, match="max_m"):
        cover(((0.0, 100.0), (0.0, 1.0)), 3, 0.1, max_m=50)  # needs 2 x 100 cells


def test_covering_validates_its_fields():
    c = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    g = np.eye(2)
    bounds = ((0.0, 1.0), (0.0, 1.0))
    with pytest.raises(ValueError, match=r"generators\[1\].*full rank"):
        Covering(c, (g, np.array([[1.0, 2.0], [1.0, 2.0]]), g), 0.1, bounds)
    with pytest.raises(ValueError, match="one generator matrix per centre"):
        Covering(c, (g, g), 0.1, bounds)
    with pytest.raises(ValueError, match="eps"):
        Covering(c, (g, g, g), -1.0, bounds)
    covering = Covering(c, (g, g, g), 0.1, bounds)
    with pytest.raises(IndexError, match="got 3"):
        covering.zonotope(3)
    with pytest.raises(ValueError, match="read-only"):
        covering.centers[0, 0] = 5.0
