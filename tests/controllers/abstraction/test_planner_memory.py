"""The offline stage's caches are bounded by size, so memory stays flat across episodes."""

from __future__ import annotations

import gc
import tracemalloc
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import zonoenv
from controllers.abstraction import planner as planner_module
from controllers.abstraction import stages as stages_module
from controllers.abstraction.graph import route_graph as route_graph_module
from controllers.abstraction.lru import ByteLRU
from controllers.abstraction.planner import OfflinePlanner
from controllers.abstraction.store import ControllerCache
from controllers.base import run_episode
from controllers.coordination.policy import AbstractionController
from controllers.errors import RealisabilityError
from zonoenv.scenario import AbstractionParams

# -- the LRU --------------------------------------------------------------------------------


def test_lru_drops_the_least_recently_used_first():
    lru = ByteLRU(100)
    for k in "abc":
        lru.put(k, k.upper(), 40)  # c pushes a out (120 > 100)
    assert "a" not in lru and lru.get("b") == "B" and lru.nbytes == 80
    lru.put("d", "D", 40)  # b was used last: c goes
    assert "c" not in lru and {"b", "d"} <= set(k for k in "abcd" if k in lru)
    assert lru.evictions == 2
    lru.put("huge", 0, 1000)  # larger than the budget on its own: not kept
    assert "huge" not in lru and lru.nbytes <= 100


def test_lru_pinned_entries_stay_and_do_not_count():
    lru = ByteLRU(50)
    lru.put("base", 1, 10_000, pinned=True)
    for i in range(10):
        lru.put(i, i, 30)
    assert lru.get("base") == 1 and lru.nbytes == 30 and len(lru) == 2
    lru.put("x", 2, 20)
    lru.pin("x")
    assert lru.nbytes == 30
    lru.discard("base")
    assert "base" not in lru


@given(
    st.lists(
        st.tuples(
            st.sampled_from(["put", "get", "pin", "discard"]),
            st.integers(0, 9),
            st.integers(0, 60),
            st.booleans(),
        ),
        max_size=60,
    )
)
def test_lru_budget_invariant(ops):
    lru = ByteLRU(100)
    for op, key, size, pin in ops:
        if op == "put":
            lru.put(key, key, size, pinned=pin)
        elif op == "get":
            lru.get(key)
        elif op == "pin":
            lru.pin(key)
        else:
            lru.discard(key)
        held = [k for k in range(10) if k in lru]
        assert lru.nbytes <= 100
        assert lru.nbytes == sum(lru._data[k][1] for k in held if k not in lru._pinned)


# -- the planner ----------------------------------------------------------------------------


def test_planner_caches_stay_within_budget_and_keep_the_base_plans(tmp_path, monkeypatch):
    budget = 2**19  # less than the scenario's controllers: the bound must bind
    monkeypatch.setattr(planner_module, "STAGE_CACHE_BYTES", budget)
    monkeypatch.setattr(planner_module, "PLAN_CACHE_BYTES", budget)
    crossing = zonoenv.load("crossing")
    alone = crossing.replace(robots=crossing.robots[:1])  # one robot on a coarse grid: lean
    params = replace(alone.abstraction or AbstractionParams(), state_eta=(0.1, 0.1, 0.2))
    planner = OfflinePlanner(alone, params, cache=ControllerCache(tmp_path), progress=False)
    base = planner.plan_all()
    detour = None
    for cell in base[0].route.cells[1:-1]:  # a re-route around one cell of robot 0's route
        try:
            detour = planner.plan(0, exclude=[cell])
            break
        except RealisabilityError:
            continue
    assert detour is not None
    assert planner._stages.nbytes <= budget and planner._plans.nbytes <= budget
    assert planner._stages.evictions > 0
    for robot, plan in enumerate(base):
        assert planner.plan(robot) is plan  # the scenario's own plans are pinned


@pytest.mark.slow
def test_abstraction_controller_memory_is_flat_over_30_episodes(tmp_path, monkeypatch):
    """circle_swap:n=8 with new start noise and start times each episode: after a warm-up
    the traced heap has no upward trend and stays below a ceiling (it grew without bound
    before, 254 -> 706 MB over these episodes: re-routes were kept).

    What an episode leaves alive when it ends (controllers loaded from disk for its
    re-routes, its padded value arrays) differs from episode to episode, so single
    episodes swing by +-25 % about a flat level (181-288 MB measured, 2026-12-25, with no
    trend): the test compares medians of the first and second half after the warm-up,
    not one episode against the warm-up's high-water mark."""
    budget = 48 * 2**20  # small enough that the bound binds within the 30 episodes
    monkeypatch.setattr(planner_module, "STAGE_CACHE_BYTES", budget)
    monkeypatch.setattr(planner_module, "PLAN_CACHE_BYTES", budget)
    # the stage builder's chains (issue 20's latency work) are a bounded cache of their own
    monkeypatch.setattr(stages_module, "CHAIN_CACHE_BYTES", budget)
    monkeypatch.setattr(route_graph_module, "ROUTE_CACHE", 16)  # and the graph's routes
    env = zonoenv.parallel_env(
        "circle_swap:n=8", start_noise=(0.02, 0.02, 0.02), start_time_jitter=0.5
    )
    policy = AbstractionController(cache=ControllerCache(tmp_path), progress=False)
    heap = []
    tracemalloc.start()
    try:
        for episode in range(30):
            run_episode(env, policy, seed=1000 + episode, max_steps=MAX_STEPS)
            gc.collect()
            heap.append(tracemalloc.get_traced_memory()[0])
    finally:
        tracemalloc.stop()
    trace = [round(h / 2**20, 1) for h in heap]
    warm = max(heap[:WARM_UP])  # the heap's high-water mark over the warm-up episodes
    after = np.asarray(heap[WARM_UP:], dtype=float)
    half = len(after) // 2
    # no trend: a leak of one re-route per episode moves the second half's median up
    assert np.median(after[half:]) <= 1.10 * np.median(after[:half]), trace
    # bounded: no episode leaves more than half the warm-up's high-water mark on top of it
    assert after.max() <= 1.5 * warm, trace
    planner = policy.planner
    assert planner._stages.nbytes <= budget and planner._plans.nbytes <= budget
    assert planner._stages.evictions > 0  # re-routes happened, and the bound did bind


WARM_UP = 5  # episodes
MAX_STEPS = 40  # [steps] enough for the robots to meet in the middle and re-route


def test_a_controller_gone_leaves_no_posts_behind():
    """The extents table of controller.py must not keep posts alive: a controller loaded
    from disk has posts of its own, and a strong reference there kept every one (the
    30-episode heap grew 254 -> 706 MB)."""
    import math
    import weakref

    from controllers.abstraction import input_grid, state_grid, unicycle_posts
    from controllers.abstraction.controller import StaticController

    grid = state_grid((0.0, 0.0, -math.pi), (0.5, 0.5, math.pi), (0.05, 0.05, math.pi / 8))
    posts = unicycle_posts(grid, input_grid((0.0, -1.0), (0.6, 1.0), (0.2, 0.5)), 0.3)
    nx, ny, nt = grid.shape
    ctrl = StaticController(posts=posts, value_tyx=np.zeros((nt, ny, nx), dtype=np.int32))
    assert ctrl.held_bytes() >= ctrl.value_tyx.nbytes + posts.lo.nbytes + posts.hi.nbytes
    lo = weakref.ref(posts.lo)
    del ctrl, posts
    gc.collect()
    assert lo() is None
