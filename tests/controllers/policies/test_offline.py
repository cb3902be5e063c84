"""The offline pipeline end to end: OfflineController drives robots to their goals."""

from __future__ import annotations

import numpy as np
import pytest

import zonoenv
from controllers import OfflineController, run_episode
from controllers.abstraction.planner import OfflinePlanner, check_precision
from controllers.abstraction.store import ControllerCache


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return ControllerCache(tmp_path_factory.mktemp("offline"))


@pytest.mark.parametrize("robot", [0, 1, 2])
def test_each_paper_robot_alone_reaches_its_goal_without_contact(robot, cache):
    paper = zonoenv.load("paper")
    alone = paper.replace(robots=(paper.robots[robot],))
    rec = run_episode(
        zonoenv.parallel_env(alone), OfflineController(cache=cache, progress=False), seed=0
    )
    (final,) = rec["final"].values()
    assert final["reached"] and not final["collided"]
    assert rec["collisions"] == []


def test_paper_offline_stage_chains_its_controllers(cache):
    planner = OfflinePlanner(zonoenv.load("paper"), cache=cache, progress=False)
    for plan in planner.plan_all():
        start = np.asarray(planner.scenario.robots[plan.robot].start)
        assert plan.stage_of(start) == 0
        assert plan.cost_to_go(start) > 0
        # every stage's target lies in the next stage's winning domain (backward chaining)
        for st, nxt in zip(plan.stages[:-1], plan.stages[1:], strict=True):
            targets = np.argwhere(st.controller.value == 0)
            i0, j0 = st.offset
            c0, d0 = nxt.offset
            gi, gj, gk = targets[:, 0] + i0 - c0, targets[:, 1] + j0 - d0, targets[:, 2]
            assert np.all(nxt.controller.value[gi, gj, gk] >= 0)
    assert planner.covering.m == 64
    assert all(not check_precision(planner.params, r, 0.3) for r in planner.scenario.robots)


def test_second_run_loads_from_the_cache(tmp_path):
    cache = ControllerCache(tmp_path)
    OfflinePlanner(zonoenv.load("crossing"), cache=cache, progress=False).plan_all()
    built = cache.misses
    assert built > 0 and cache.hits == 0
    again = ControllerCache(tmp_path)
    OfflinePlanner(zonoenv.load("crossing"), cache=again, progress=False).plan_all()
    assert again.misses == 0 and again.hits == built


@pytest.mark.slow
def test_scots_vehicle_maze_reaches_the_goal(cache):
    rec = run_episode(
        zonoenv.parallel_env("scots_vehicle"),
        OfflineController(cache=cache, progress=False),
        seed=0,
    )
    (final,) = rec["final"].values()
    assert final["reached"] and rec["collisions"] == []


def test_unrealisable_robot_is_reported_not_fatal(cache):
    from zonoenv.scenario import Region

    s = zonoenv.load("circle_swap:n=2")
    # a goal squeezed against the wall: no cell of it survives the radius + eps margin,
    # nor the fine layer's radius + eps_f (it reaches 0.15 m out, the fine layer needs
    # beyond 0.18 m: docs/realisability.md)
    r1 = s.robots[1].__class__(**{**s.robots[1].__dict__, "goal": Region.box(0.0, 0.15, 5.4, 5.6)})
    s = s.replace(robots=(s.robots[0], r1))
    policy = OfflineController(cache=cache, progress=False)
    rec = run_episode(zonoenv.parallel_env(s), policy, seed=0, max_steps=40)
    assert 1 in policy.unplanned and "robot 1" in policy.unplanned[1]
    assert np.all(rec["poses"][:, 1] == rec["poses"][0, 1])  # it stood still
