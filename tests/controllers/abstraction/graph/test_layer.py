"""A layer is built whole in one call and never changed afterwards."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from shapely.geometry import Point

from controllers.abstraction.covering import cover_scenario
from controllers.abstraction.graph.layer import build_layer
from zonoenv.scenario import load


@pytest.fixture(scope="module")
def paper():
    scenario = load("paper")
    covering = cover_scenario(scenario)
    cells = np.array(covering.polygons, dtype=object)
    return scenario, covering, cells


def test_terminals_of_exactly_the_robots_asked_for(paper):
    scenario, covering, cells = paper
    layer = build_layer(scenario, covering, cells, 0.3, [0, 2], min_width=0.4, hop_cost=0.5)
    assert set(layer.start_components) == set(layer.goals) == {0, 2}
    assert ("start", 0) in layer.digraph and ("start", 1) not in layer.digraph
    for robot in (0, 2):
        start = Point(scenario.robots[robot].start[:2])
        assert layer.start_components[robot]
        for u in layer.start_components[robot]:
            assert layer.components[u].covers(start)
        goal = scenario.robots[robot].goal.polygon
        for v, (overlap, point) in layer.goals[robot].items():
            assert overlap.difference(goal.buffer(1e-9)).area < 1e-9
            assert overlap.difference(layer.components[v].buffer(1e-9)).area < 1e-9
            assert goal.covers(Point(point))


def test_a_layer_cannot_be_reassigned(paper):
    scenario, covering, cells = paper
    layer = build_layer(scenario, covering, cells, 0.3, [], min_width=0.4, hop_cost=0.5)
    assert not layer.start_components and layer.digraph.number_of_nodes() > 0
    with pytest.raises(dataclasses.FrozenInstanceError):
        layer.graph = None  # type: ignore[misc]
