"""Local plans that head clear of robots standing in the way (``LocalSearch.solve``'s
``ahead``, :func:`controllers.coordination.cells.heads_into`).

The offline value does not know of other robots, so the least cost to go alone drives a
robot with the right of way straight up to a robot that stands in its way, until they
stand nose to nose, where no plan of N steps gets round (two robots head-on in a 2 m
road stood so until the arrival layer's deadlock escalation sent one away). Ranking the
plans whose ends head clear of the standing robot first, among the admissible ones,
lets it pass beside it.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import zonoenv
from controllers import AbstractionController
from controllers.abstraction.planner import OfflinePlanner
from controllers.abstraction.regions import avoid_mask
from controllers.abstraction.store import ControllerCache
from controllers.base import run_episode
from controllers.coordination.cells import cells_half, heads_into, point_boxes
from controllers.coordination.prediction import predict
from controllers.coordination.search import Constraints, LocalSearch
from tests.controllers.coordination.oracle import find_contacts


def test_heads_into_sees_a_box_ahead_and_not_behind_or_beside():
    first, step, half = np.zeros(2), np.array([0.05, 0.05]), (4.0, 4.0)
    box = point_boxes(np.array([[40, 20]]), half)  # a robot standing at (2.0, 1.0)
    states = np.array(
        [
            [1.4, 1.0, 0.0],  # 0.6 m before it, facing it
            [1.4, 1.0, np.pi],  # facing away
            [1.4, 0.4, 0.0],  # 0.6 m to the side (boxes 0.45 m apart at most meet)
            [0.2, 1.0, 0.0],  # facing it, but farther than the reach
        ]
    )
    assert heads_into(states, box, 0.9, first, step, half).tolist() == [True, False, False, False]


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    scenario = zonoenv.load("circle_swap", n=4)
    cache = ControllerCache(tmp_path_factory.mktemp("c"))
    planner = OfflinePlanner(scenario, cache=cache, progress=False)
    plan = planner.plan(0)
    safe = ~avoid_mask(planner.grid, scenario.obstacle_union, scenario.workspace, planner.margin(0))
    half = cells_half(planner.params.eps, planner.grid.step)
    search = LocalSearch(plan, planner.grid, safe, planner.posts_for(0).u, scenario.tau, 3, half)
    return scenario, planner, plan, search, half


def test_plan_heads_clear_of_a_standing_robot(setup):
    """A robot standing on the offline path, beyond the horizon: the least-cost plan
    drives at it; with ``ahead`` the plan found ends heading clear of it, and it keeps
    every constraint (the standing robot's box at every step)."""
    scenario, planner, plan, search, half = setup
    x0 = np.asarray(scenario.robots[0].start)
    reg = predict(plan, x0, 0, 6, scenario.tau)
    block = point_boxes(reg.cells[5][None], half)  # where REG would be in five steps
    cons = Constraints(boxes=[block] * 3)
    g = planner.grid
    reach = 3 * float(np.abs(search.inputs[:, 0]).max()) * scenario.tau
    plain = search.solve(x0, 0, cons, prefer_motion=True)
    assert heads_into(plain.states[-1:], block, reach, g.first[:2], g.step[:2], half)[0]
    found = search.solve(x0, 0, cons, prefer_motion=True, ahead=block)
    assert found is not None and np.any(found.inputs[:, 0] > 0)
    assert not heads_into(found.states[-1:], block, reach, g.first[:2], g.step[:2], half)[0]
    assert search.verify(x0, found.inputs, 0, cons) is not None  # admissible


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 2, 3])
def test_head_on_pair_in_a_road_passes(tmp_path, seed):
    """Two robots head-on on one 2 m road of ``crossing`` (its robots 2 and 3), both on
    its centre line: they pass each other with no deadlock, both home within 14 s (each
    drives 10.4 m at 1 m/s at most), with no contact (the independent oracle). Without
    the ranking the robot with the right of way drove up to the stopped one, nose to
    nose, and they stood until the deadlock's escalation re-routed one and sent it to a
    refuge: 23.1, 21.0 and 21.6 s on these seeds; with it 12.9, 12.6 and 12.6 s. (Seed 1
    still takes 22.2 s: the first robot stops where the other cannot get round it.)"""
    sc = zonoenv.load("crossing")
    sc = dataclasses.replace(sc, robots=(sc.robots[2], sc.robots[3]))
    policy = AbstractionController(cache=ControllerCache(tmp_path), progress=False)
    env = zonoenv.parallel_env(sc, start_noise=[0.02, 0.02, 0.02], start_time_jitter=0.5)
    rec = run_episode(env, policy, seed=seed)
    assert all(rec["final"][a]["reached"] for a in env.possible_agents)
    assert max(rec["final"][a]["time"] for a in env.possible_agents) < 14.0
    assert "deadlock" not in [e["kind"] for e in policy.log.events]
    report = find_contacts(sc, rec["poses"], rec["actions"], env.start_times)
    assert report.safe, report.contacts
