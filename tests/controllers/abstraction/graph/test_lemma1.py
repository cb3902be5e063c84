"""Lemma 1: a cell cut by a wall, cells not joined, hand-made routes that break (ii)."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import MultiPolygon

from controllers.abstraction.covering import cover_scenario
from controllers.abstraction.errors import RealisabilityError
from controllers.abstraction.graph import Route, RouteGraph

from .scenes import check_route, graph_of, wall_scenario


def test_a_route_through_a_cell_cut_by_a_wall_fails_lemma_1():
    scenario = wall_scenario()
    rg = RouteGraph(scenario, cover_scenario(scenario))
    assert rg.covering.lattice == (3, 2)
    parts = rg.free_parts(1)
    assert len(parts) == 2  # left and right of the wall
    assert rg.graph.has_edge(0, 1) and rg.graph.has_edge(1, 2)  # Alg. 2 alone allows 0-1-2
    with pytest.raises(RealisabilityError) as info:
        rg.route_through(0, [0, 1, 2])
    assert info.value.robot == 0 and info.value.cell == 1
    assert "robot 0" in str(info.value) and "cell 1" in str(info.value)
    good = rg.route(0)  # over the wall's top, through cell 4
    check_route(scenario, rg, good)
    assert 4 in good.cells
    # the same cells by hand: the whole free part of cell 1 is not connected ...
    legs = [rg.free_parts(0)[0], MultiPolygon(parts), rg.free_parts(2)[0]]
    fake = Route(0, (0, 1, 2), tuple(legs), tuple(legs), tuple(legs), np.zeros((4, 2)) + 1.0)
    with pytest.raises(RealisabilityError, match="not one connected") as info:
        rg.check_realisable(fake)
    assert info.value.cell == 1
    # ... and either half of it misses one neighbour
    for half in parts:
        legs[1] = half
        fake = Route(0, (0, 1, 2), tuple(legs), tuple(legs), tuple(legs), np.ones((4, 2)))
        with pytest.raises(RealisabilityError) as info:
            rg.check_realisable(fake)
        assert info.value.cell == 1


def test_non_adjacent_cells_fail_lemma_1():
    _, rg = graph_of("paper")
    route = rg.route(0)
    with pytest.raises(RealisabilityError, match="not joined") as info:
        rg.route_through(0, [route.cells[0], route.cells[0] + 3])
    assert info.value.cell == route.cells[0]
