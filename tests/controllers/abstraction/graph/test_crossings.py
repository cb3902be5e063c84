"""G-bar's terminals and the crossing digraph the routes are searched in."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import Point

from controllers.abstraction.graph.layer import build_layer

from .scenes import blocked_set, graph_of


def test_extended_graph_joins_start_and_goal():
    scenario, rg = graph_of("paper")
    blocked = blocked_set(scenario, rg.clearance_of(1))
    g = rg.extended(1)
    s, t = ("start", 1), ("goal", 1)
    start = Point(scenario.robots[1].start[:2])
    goal = scenario.robots[1].goal.polygon
    starts = set(g.neighbors(s))
    goals = set(g.neighbors(t))
    assert starts and goals
    for i in starts:
        assert rg.covering.polygons[i].difference(blocked).covers(start)
    for i in goals:
        assert rg.covering.polygons[i].difference(blocked).intersection(goal).area > 0
    assert set(rg.graph.nodes) < set(g.nodes)  # the graph itself is unchanged
    assert s not in rg.graph


def test_crossings_join_components_of_joined_cells_and_never_turn_back():
    scenario, rg = graph_of("scots_vehicle")  # thin walls split cells into components
    layer = build_layer(
        scenario,
        rg.covering,
        np.array(rg.covering.polygons, dtype=object),
        rg.clearance_of(0),
        [0],
        min_width=rg.min_width,
        hop_cost=rg.hop_cost,
    )
    assert layer.crossings
    for (u, v), x in layer.crossings.items():
        assert u < v
        cu, cv = int(layer.component_cell[u]), int(layer.component_cell[v])
        assert layer.graph.has_edge(cu, cv)
        for k in (u, v):
            assert x.overlap.difference(layer.components[k].buffer(1e-7)).area < 1e-9
        assert x.inner.buffer(1e-9).covers(Point(x.point))
        hops = layer.graph.edges[cu, cv]["hops"]
        assert x.cost == pytest.approx(rg.hop_cost * hops)
    for a, b, data in layer.digraph.edges(data=True):
        if isinstance(a[0], str) or isinstance(b[0], str):
            continue  # terminals
        assert a[1] == b[0] and a[0] != b[1]  # through one component, not back
        ab = np.linalg.norm(
            layer.crossings[tuple(sorted(a))].point - layer.crossings[tuple(sorted(b))].point
        )
        assert data["weight"] == pytest.approx(ab + layer.crossings[tuple(sorted(b))].cost)
