"""Why there is no route: the error names the regions, or the cell where G-bar's path fails."""

from __future__ import annotations

import pytest

import controllers.errors
from controllers.abstraction.covering import cover_scenario
from controllers.abstraction.errors import ControllerError, RealisabilityError
from controllers.abstraction.graph import RouteGraph
from zonoenv.scenario import load

from .scenes import graph_of, wall_scenario


def test_excluding_every_way_raises():
    _, rg = graph_of("paper")
    wall_column = [i for i in range(64) if i % 8 == 2]  # x in [4, 6]: the only gap is here
    with pytest.raises(RealisabilityError, match="no path in G-bar") as info:
        rg.route(0, exclude=wall_column)
    assert info.value.robot == 0
    start_cells = list(rg.extended(0).neighbors(("start", 0)))
    with pytest.raises(RealisabilityError, match="excluded"):
        rg.route(0, exclude=start_cells)


def test_excluding_the_way_over_the_wall_names_the_cut_cell():
    scenario = wall_scenario()
    rg = RouteGraph(scenario, cover_scenario(scenario))
    with pytest.raises(RealisabilityError) as info:
        rg.route(0, exclude=[4])  # G-bar's shortest path is then 0-1-2, cut at cell 1
    assert (info.value.robot, info.value.cell) == (0, 1)


def test_start_too_close_to_a_wall_is_not_realisable():
    scenario = load("paper")
    rg = RouteGraph(scenario, cover_scenario(scenario), clearance=1.5)
    with pytest.raises(RealisabilityError, match="start") as info:
        rg.route(0)  # (1, 2) is 1 m from the boundary
    assert info.value.robot == 0 and info.value.cell is None
    assert isinstance(info.value, ControllerError) and isinstance(info.value, ValueError)
    assert isinstance(info.value, controllers.errors.ControllerError)  # one base class
