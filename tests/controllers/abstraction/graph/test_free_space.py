"""The free space and its pieces: opening, "holds a square", components, the blocked set."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import shapely
from shapely.geometry import Point

from controllers.abstraction.graph.free_space import (
    count_pieces,
    free_space,
    holds_square,
    holds_squares,
    opening,
    split_components,
)
from zonoenv.scenario import Region

from .scenes import wall_scenario


def test_opening_removes_what_is_thinner_than_the_square():
    room = shapely.box(0, 0, 2, 2)
    spur = shapely.box(2, 0.9, 3, 1.0)  # 0.1 m wide
    opened = opening(np.array([room.union(spur)], dtype=object), 0.1)[0]
    assert opened.symmetric_difference(room).area < 1e-9


def test_a_strip_just_wider_than_the_square_survives_and_a_narrower_one_does_not():
    strips = np.array([shapely.box(0, 0, 1, 0.201), shapely.box(0, 0, 1, 0.19)], dtype=object)
    assert list(holds_squares(strips, 0.1)) == [True, False]
    opened = opening(strips, 0.1)
    assert opened[0].area == pytest.approx(0.201) and opened[1].area < 1e-9
    assert holds_square(shapely.box(0, 0, 0.3, 0.3), 0.1)
    assert not holds_square(shapely.Polygon(), 0.0)


def test_pieces_touching_at_a_point_count_twice():
    corner = shapely.box(0, 0, 1, 1).union(shapely.box(1, 1, 2, 2))
    cut = shapely.box(0, 0, 3, 1).difference(shapely.box(1, 0, 2, 1))
    geoms = np.array([corner, cut, shapely.box(0, 0, 1, 1), shapely.Polygon()], dtype=object)
    assert list(count_pieces(geoms)) == [2, 2, 1, 0]


def test_components_are_listed_per_cell():
    two = shapely.box(0, 0, 1, 1).union(shapely.box(2, 0, 3, 1))
    opened = np.array([two, shapely.Polygon(), shapely.box(5, 5, 6, 6)], dtype=object)
    components, component_cell, cell_components = split_components(opened)
    assert len(components) == 3
    assert list(component_cell) == [0, 0, 2]
    assert cell_components == ((0, 1), (), (2,))


def test_blocked_is_within_the_clearance_of_an_obstacle_or_the_boundary():
    scenario = wall_scenario()  # a wall x in [2.9, 3.1], y in [0, 3], workspace 6 x 4 m
    cells = np.array([shapely.box(0, 0, 6, 4)], dtype=object)
    blocked, cell_free = free_space(scenario, cells, 0.3)
    wall = scenario.obstacle_union
    rng = np.random.default_rng(0)
    for x, y in rng.uniform((0, 0), (6, 4), size=(200, 2)):
        p = Point(x, y)
        near = wall.distance(p) < 0.29 or min(x, 6 - x, y, 4 - y) < 0.29
        far = wall.distance(p) > 0.43 and min(x, 6 - x, y, 4 - y) > 0.31  # mitre corners
        if near:
            assert blocked.covers(p) and not cell_free[0].covers(p)
        if far:
            assert not blocked.covers(p) and cell_free[0].covers(p)


def test_an_acute_corner_blocks_little_beyond_its_growth():
    """Regression (random:n_robots=10, episode seed 2030814889): a sliver triangle's apex,
    grown with shapely's default mitre limit (5 clearances), swallowed a start 0.61 m away
    that the generator had placed 0.45 m clear, and the robot was refused as unrealisable."""
    tri = Region.from_polygon([(7.8285, 2.878), (8.4879, 2.878), (7.9949, 4.7471)])
    scenario = replace(wall_scenario(), bounds=((0.0, 12.0), (0.0, 12.0)), obstacles=(tri,))
    cells = np.array([shapely.box(0, 0, 12, 12)], dtype=object)
    blocked, cell_free = free_space(scenario, cells, 0.3)
    assert cell_free[0].covers(Point(8.1018, 5.3467))
    apex = Point(7.9949, 4.7471)
    rng = np.random.default_rng(1)
    for x, y in rng.uniform(-1.0, 1.0, size=(400, 2)) + np.array([apex.x, apex.y]):
        p = Point(x, y)
        d = tri.polygon.distance(p)
        if d < 0.3:  # the Euclidean growth stays blocked
            assert blocked.covers(p)
        if d > 0.3 * 2:  # the cut mitre reaches 0.50 m here, the default one 1.50 m
            assert not blocked.covers(p)
