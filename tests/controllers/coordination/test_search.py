"""Problem (11): local plans respect their constraints and end in the winning domain."""

from __future__ import annotations

import numpy as np
import pytest

import zonoenv
from controllers.abstraction.planner import OfflinePlanner
from controllers.abstraction.regions import avoid_mask
from controllers.coordination.agent import cells_half
from controllers.coordination.cells import point_boxes
from controllers.coordination.prediction import cells_of, predict
from controllers.coordination.search import BIG, Constraints, LocalSearch, segment_distance


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    from controllers.abstraction.store import ControllerCache

    scenario = zonoenv.load("circle_swap", n=4)
    planner = OfflinePlanner(
        scenario, cache=ControllerCache(tmp_path_factory.mktemp("c")), progress=False
    )
    plan = planner.plan(0)
    safe = ~avoid_mask(planner.grid, scenario.obstacle_union, scenario.workspace, planner.margin(0))
    half = cells_half(planner.params.eps, planner.grid.step)
    search = LocalSearch(
        plan, planner.grid, safe, planner.posts_for(0).u, scenario.tau, 3, half, beam=96
    )
    return scenario, planner, plan, search, half


def test_unconstrained_plan_makes_progress(setup):
    scenario, _planner, plan, search, _half = setup
    x0 = np.asarray(scenario.robots[0].start)
    empty = Constraints(boxes=[np.zeros((0, 4))] * 3)
    found = search.solve(x0, 0, empty)
    assert found is not None
    assert found.cost < plan.cost_to_go(x0)
    assert plan.cost_to_go(found.states[-1]) is not None
    assert found.inputs.shape == (3, 2) and found.states.shape == (4, 3)


def test_plan_avoids_a_static_neighbour_box(setup):
    scenario, planner, plan, search, half = setup
    x0 = np.asarray(scenario.robots[0].start)
    reg = predict(plan, x0, 0, 3, scenario.tau)
    block = point_boxes(reg.cells[3], half)[None]  # where REG would be in three steps
    q0 = reg.cells[0]
    assert np.abs(reg.cells[3] - q0).max() > 2 * half[0]  # standing still stays clear of it
    cons = Constraints(boxes=[block, block, block])
    found = search.solve(x0, 0, cons)
    assert found is not None
    cells = cells_of(planner.grid, found.states)
    for h in range(3):
        lo = np.minimum(cells[h], cells[h + 1]) - half
        hi = np.maximum(cells[h], cells[h + 1]) + half
        b = block[0]
        meets = lo[0] <= b[1] and b[0] <= hi[0] and lo[1] <= b[3] and b[2] <= hi[1]
        assert not meets
    assert search.cost_to_go(found.states[-1][None], 0)[0] < BIG


def test_surrounded_robot_finds_no_plan(setup):
    scenario, planner, _plan, search, half = setup
    x0 = np.asarray(scenario.robots[0].start)
    q = cells_of(planner.grid, x0[None])[0]
    ring = np.array([point_boxes(q + d, half) for d in [(0, 0)]])
    cons = Constraints(boxes=[ring] * 3)  # our own cell is taken: even standing still violates
    assert search.solve(x0, 0, cons) is None


def test_prefer_motion_picks_a_moving_plan(setup):
    scenario, _planner, _plan, search, _half = setup
    x0 = np.asarray(scenario.robots[0].start)
    found = search.solve(x0, 0, Constraints(boxes=[np.zeros((0, 4))] * 3), prefer_motion=True)
    assert np.any(found.inputs[:, 0] > 0)


def test_segment_distance_matches_brute_force():
    rng = np.random.default_rng(0)
    for _ in range(200):
        a0, a1, b0, b1 = rng.normal(size=(4, 2))
        t = np.linspace(0, 1, 401)
        pa = a0 + t[:, None] * (a1 - a0)
        pb = b0 + t[:, None] * (b1 - b0)
        brute = np.linalg.norm(pa[:, None] - pb[None], axis=2).min()
        assert abs(segment_distance(a0, a1, b0, b1) - brute) < 5e-3
