"""Alg. 2: every edge an admissible intersection with a free overlap; swallowed cells no nodes."""

from __future__ import annotations

import pytest

from controllers.abstraction.graph import RouteGraph

from .scenes import KEYS, blocked_set, graph_of, pieces


@pytest.mark.parametrize("key", KEYS)
def test_every_edge_is_admissible_with_a_free_overlap(key):
    scenario, rg = graph_of(key)
    clearance = rg.clearance_of(0)
    blocked = blocked_set(scenario, clearance)
    cells = rg.covering.polygons
    assert rg.graph.number_of_edges() > 0
    for i, j, data in rg.graph.edges(data=True):
        psi = cells[i].intersection(cells[j])
        assert psi.area > 0
        rest = cells[i].union(cells[j]).difference(psi.intersection(blocked))
        assert pieces(rest) == 1, (i, j)  # (Zbar_i ∪ Zbar_j) \ (Psi ∩ O) is connected
        free = psi.difference(blocked)
        overlap = data["overlap"]
        assert free.area > 0 and overlap.area > 0
        assert overlap.difference(free.buffer(1e-7)).area < 1e-9  # I_ij ⊂ Psi \ O
        assert not overlap.buffer(-rg.min_width / 2 + 1e-6, join_style="mitre").is_empty
        assert data["weight"] > 0


@pytest.mark.parametrize("key", KEYS)
def test_swallowed_cells_are_not_nodes(key):
    scenario, rg = graph_of(key)
    blocked = blocked_set(scenario, rg.clearance_of(0))
    swallowed = set(rg.swallowed())
    for i, cell in enumerate(rg.covering.polygons):
        if blocked.covers(cell):
            assert i in swallowed
    assert swallowed.isdisjoint(rg.graph.nodes)
    assert set(rg.graph.nodes) | swallowed == set(range(rg.covering.m))
    for i, j in rg.graph.edges:
        assert i not in swallowed and j not in swallowed
    for i in rg.graph.nodes:
        assert cell_free_area(rg, blocked, i) > 0


def cell_free_area(rg: RouteGraph, blocked, i: int) -> float:
    return rg.covering.polygons[i].difference(blocked).area


def test_paper_graph_has_the_gaps():
    _, rg = graph_of("paper")
    swallowed = set(rg.swallowed())
    assert {18, 42} <= swallowed  # inside O1 and O2: x in [4, 6], y in [2.5, 3.75] / [6.25, 7.5]
    assert rg.graph.has_edge(25, 26) and rg.graph.has_edge(26, 27)  # through the middle gap


def test_a_wall_along_the_overlap_makes_it_inadmissible():
    scenario, rg = graph_of("wall_along")
    assert rg.covering.lattice == (2, 2)
    cells = rg.covering.polygons
    psi = cells[0].intersection(cells[1])  # x in [3, 5]
    free = psi.difference(blocked_set(scenario, rg.clearance_of(0)))
    assert pieces(free) == 2 and free.area > 0.5  # thick free strips on both sides of the wall
    assert not rg.graph.has_edge(0, 1) and not rg.graph.has_edge(2, 3)
    assert rg.graph.has_edge(0, 2) and rg.graph.has_edge(1, 3)
    for robot in (0, 1):
        side = rg.route(robot)
        assert all(p[0] < 4 for p in side.path) if robot == 0 else all(p[0] > 4 for p in side.path)
