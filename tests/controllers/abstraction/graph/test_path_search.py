"""The route search finds what networkx's Dijkstra finds on a copy of the digraph with
the start's and the goal's edges replaced (how it searched before): the same route,
ties included, for any start point, excluded cells and goal."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.abstraction.graph.crossings import goal_edges, goal_overlaps, start_edges
from controllers.abstraction.graph.path import shortest_components

from .scenes import KEYS, graph_of


def _reference(robot, layer, point, start_components, hidden_cells, goals=None):
    """The search as a copy of the digraph (networkx's own Dijkstra): the oracle."""
    s_node, t_node = ("start", robot), ("goal", robot)
    own_start = start_components is None
    starts = layer.start_components[robot] if own_start else start_components
    hidden_components = hidden_cells[layer.component_cell]
    hidden = set()
    for u, v in layer.crossings:
        if hidden_components[u] or hidden_components[v]:
            hidden.update([(u, v), (v, u)])
    view = nx.restricted_view(layer.digraph, hidden, [])
    if not own_start or goals is not None:
        view = nx.DiGraph(view)
    if not own_start:
        view.remove_edges_from(list(view.out_edges(s_node)))
        for node, w in start_edges(layer.crossings, layer.neighbours, starts, point):
            view.add_edge(s_node, node, weight=w)
    if goals is not None:
        view.remove_edges_from(list(view.in_edges(t_node)))
        for node, w in goal_edges(layer.crossings, layer.neighbours, goals):
            if node not in hidden:
                view.add_edge(node, t_node, weight=w)
    else:
        goals = layer.goals[robot]
    best = None
    try:
        length, path = nx.single_source_dijkstra(view, s_node, t_node, weight="weight")
        best = (length, [path[1][0]] + [node[1] for node in path[1:-1]])
    except nx.NetworkXNoPath:
        pass
    for u in starts:
        if u in goals and not hidden_cells[layer.component_cell[u]]:
            d = float(np.linalg.norm(goals[u][1] - point))
            if best is None or d <= best[0]:
                best = (d, [u])
    return None if best is None else best[1]


@pytest.mark.parametrize("key", KEYS)
@settings(max_examples=15, deadline=None)
@given(data=st.data())
def test_the_search_is_networkx_dijkstra_on_the_replaced_edges(key, data):
    scenario, rg = graph_of(key)
    robot = data.draw(st.integers(0, scenario.n_robots - 1), label="robot")
    layer = rg._layer(rg.clearance_of(robot))
    m = rg.covering.m
    hidden = np.zeros(m, dtype=bool)
    for c in data.draw(st.lists(st.integers(0, m - 1), max_size=max(1, m // 4)), label="hidden"):
        hidden[c] = True
    own = data.draw(st.booleans(), label="own start")
    (x0, x1), (y0, y1) = scenario.bounds
    if own:
        point = np.asarray(scenario.robots[robot].start[:2], dtype=np.float64)
        comps = None
    else:
        x = data.draw(st.floats(x0, x1), label="x")
        y = data.draw(st.floats(y0, y1), label="y")
        point = np.array([x, y])
        comps = [
            u for u, region in enumerate(layer.components) if region.covers(shapely.Point(x, y))
        ]
    goals = None
    if data.draw(st.booleans(), label="other goal"):
        other = data.draw(st.integers(0, scenario.n_robots - 1), label="goal of")
        goals = goal_overlaps(
            layer.components, scenario.robots[other].goal.polygon, rg.min_width / 2
        )
    got = shortest_components(robot, layer, point, comps, hidden, goals)
    assert got == _reference(robot, layer, point, comps, hidden, goals)
