"""Problem (11): local plans respect their constraints and end in the winning domain."""

from __future__ import annotations

import time

import numpy as np
import pytest
import shapely

import zonoenv
from controllers import AbstractionController
from controllers.abstraction.planner import OfflinePlanner
from controllers.abstraction.regions import avoid_mask
from controllers.abstraction.store import ControllerCache
from controllers.coordination.cells import cells_half, point_boxes
from controllers.coordination.children import _expand_numpy, compiled_stages, expand
from controllers.coordination.decision import RobotState
from controllers.coordination.expand import ALL, FIRST_PER_CELL, WINNING
from controllers.coordination.messages import Neighbour
from controllers.coordination.prediction import cells_of, predict
from controllers.coordination.search import (
    BIG,
    CHUNK_CHILDREN,
    Constraints,
    LocalSearch,
    segment_distance,
)
from zonoenv.dynamics import flow


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return ControllerCache(tmp_path_factory.mktemp("c"))


@pytest.fixture(scope="module")
def setup(cache):
    scenario = zonoenv.load("circle_swap", n=4)
    planner = OfflinePlanner(scenario, cache=cache, progress=False)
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


def _search(setup, beam, budget):
    scenario, planner, plan, _search0, half = setup
    return LocalSearch(
        plan,
        planner.grid,
        _search0.safe,
        planner.posts_for(0).u,
        scenario.tau,
        3,
        half,
        beam=beam,
        fallback_expansions=budget,
    )


def _wall_ahead(setup, gap):
    """A step-2 constraint: every cell more than ``gap`` cells ahead (along the beam's
    direction of progress) is taken; standing or turning in place stays clear of it."""
    scenario, planner, _plan, _s, half = setup
    x0 = np.asarray(scenario.robots[0].start)
    free = _search(setup, 4, 0).solve(x0, 0, Constraints(boxes=[np.zeros((0, 4))] * 3))
    d = free.states[-1, :2] - x0[:2]
    q0 = cells_of(planner.grid, x0[None])[0]
    ax = int(np.argmax(np.abs(d)))
    box = [-1e6, 1e6, -1e6, 1e6]
    if d[ax] > 0:
        box[2 * ax] = q0[ax] + half[ax] + gap
    else:
        box[2 * ax + 1] = q0[ax] - half[ax] - gap
    empty = np.zeros((0, 4))
    return x0, Constraints(boxes=[empty, empty, np.array([box])])


def _swept_boxes_meet(cells, half, box):
    lo = np.minimum(cells[:-1], cells[1:]) - half
    hi = np.maximum(cells[:-1], cells[1:]) + half
    return (lo[:, 0] <= box[1]) & (box[0] <= hi[:, 0]) & (lo[:, 1] <= box[3]) & (box[2] <= hi[:, 1])


def test_complete_fallback_finds_a_plan_the_beam_misses(setup):
    _scenario, planner, plan, _s, half = setup
    x0, cons = _wall_ahead(setup, 2)
    beam_only = _search(setup, 4, 0)
    assert beam_only.solve(x0, 0, cons) is None  # the beam keeps only dead ends
    assert beam_only.fallback_seconds == []
    search = _search(setup, 4, 10**9)  # a budget no search here spends
    found = search.solve(x0, 0, cons)
    assert found is not None and found.fallback
    assert len(search.fallback_seconds) == 1 and search.fallback_found == 1
    # independent check of the plan: exact flow, the wall, the winning domain
    states = [x0]
    for u in found.inputs:
        states.append(flow(states[-1], u, _scenario.tau))
    states = np.asarray(states)
    assert np.allclose(states[:, :2], found.states[:, :2], atol=1e-9)
    cells = cells_of(planner.grid, states)
    assert not _swept_boxes_meet(cells[2:], half, cons.boxes[2][0]).any()
    assert plan.cost_to_go(states[-1]) is not None


def test_fallback_decides_the_same_however_slow_the_clock(setup, monkeypatch):
    """The fallback's budget is a count: a clock that jumps a second per reading (a
    machine under load) changes nothing it decides (on a wall-time budget it gave up)."""
    x0, cons = _wall_ahead(setup, 2)
    calm = _search(setup, 4, 10**9).solve(x0, 0, cons)
    ticks = iter(range(10**9))
    monkeypatch.setattr(time, "perf_counter", lambda: float(next(ticks)))
    monkeypatch.setattr(time, "process_time", lambda: float(next(ticks)))
    busy = _search(setup, 4, 10**9)
    found = busy.solve(x0, 0, cons)
    assert found is not None and calm is not None
    assert np.array_equal(found.inputs, calm.inputs) and found.cost == calm.cost
    assert busy.fallback_exhausted == 0 and busy.fallback_seconds[0] > 0  # only measured


def test_fallback_stops_at_its_flow_budget(setup):
    """A small budget stops the complete search after one more chunk at most, the same
    way every time, and the spent budget is counted."""
    x0, cons = _wall_ahead(setup, 2)
    runs = []
    for _ in range(2):
        search = _search(setup, 4, 2_000)
        runs.append(search.solve(x0, 0, cons))
        assert search.fallback_exhausted == 1
        assert 2_000 <= search.fallback_flows[0] <= 2_000 + CHUNK_CHILDREN + 3
    assert (runs[0] is None) == (runs[1] is None)
    if runs[0] is not None:
        assert np.array_equal(runs[0].inputs, runs[1].inputs)
    full = _search(setup, 4, 10**9)
    assert full.solve(x0, 0, cons) is not None
    assert full.fallback_exhausted == 0 and full.fallback_flows[0] > 2_000 + CHUNK_CHILDREN


def test_no_fallback_when_the_beam_cut_nothing(setup):
    scenario, planner, _plan, _s, half = setup
    x0 = np.asarray(scenario.robots[0].start)
    q = cells_of(planner.grid, x0[None])[0]
    search = _search(setup, 4, 10**9)
    assert search.solve(x0, 0, Constraints(boxes=[point_boxes(q, half)[None]] * 3)) is None
    assert search.fallback_seconds == []  # nothing survived depth 0: nothing to complete


class _LyingSearch(LocalSearch):
    """A search whose candidate states disagree with the exact flow (every input seems
    to leave the robot where it is): what it proposes must be caught by the re-check."""

    def __post_init__(self):
        super().__post_init__()
        for const in (self._flow.a, self._flow.b, self._flow.dth):  # every input: x' = x
            const[:] = 0.0

    def _children(self, states):
        return np.repeat(states[:, None, :], len(self.inputs), axis=1)


def test_plan_breaking_a_constraint_is_rejected_not_returned(setup):
    scenario, planner, plan, search, half = setup
    x0 = np.asarray(scenario.robots[0].start)
    q = cells_of(planner.grid, x0[None])[0]
    # every box but the robot's own cell is taken: only standing still is admissible
    ring = np.array(
        [
            [-1e6, q[0] - half[0] - 1, -1e6, 1e6],
            [q[0] + half[0] + 1, 1e6, -1e6, 1e6],
            [-1e6, 1e6, -1e6, q[1] - half[1] - 1],
            [-1e6, 1e6, q[1] + half[1] + 1, 1e6],
        ]
    )
    cons = Constraints(boxes=[ring] * 3)
    u = planner.posts_for(0).u
    fast = u[u[:, 0] >= 0.5]  # every input really leaves the cell within one step
    liar = _LyingSearch(plan, planner.grid, search.safe, fast, scenario.tau, 3, half, beam=96)
    assert liar.solve(x0, 0, cons) is None  # it believed every plan admissible
    assert liar.rejected == 8  # the candidates it tried, each caught by the exact flow
    # and verify itself: driving on is refused, standing still is accepted
    go = np.tile(planner.posts_for(0).u[np.argmax(planner.posts_for(0).u[:, 0])], (3, 1))
    assert search.verify(x0, go, 0, cons) is None
    assert search.verify(x0, go, 0, Constraints(boxes=[np.zeros((0, 4))] * 3)) is not None


def test_close_range_standing_neighbour_is_a_point_the_chord_must_clear(setup, cache):
    """Issue 9: a standing neighbour is a zero-length capsule; the old segment distance
    measured only from the chord's start, so driving straight through it was allowed."""
    env = zonoenv.parallel_env("circle_swap:n=4")
    env.reset(seed=0)
    policy = AbstractionController(cache=cache, progress=False)
    policy.reset(env, seed=0)
    me, other = policy.agents["robot_0"], policy.agents["robot_1"]
    pose = np.asarray(env.scenario.robots[0].start, dtype=float)
    ahead = pose + np.array([0.35 * np.cos(pose[2]), 0.35 * np.sin(pose[2]), 0.0])
    still = RobotState(ahead, 0, active=False)
    other.commit(other.decide(still, other.intend(still), []))  # not started: IDLE
    msg = other.message(final=True)
    assert msg.standing
    mine = me.intend(RobotState(pose, 0, active=True))
    cons = me.constraints(mine, [Neighbour("robot_1", msg, ahead, other.radius, higher=False)])
    assert cons.capsules is not None  # close range: the eps-boxes meet
    u = np.array([1.0, 0.0])  # straight on, through the standing robot
    child = flow(pose, u, env.scenario.tau)
    cells = cells_of(me.plan.grid, np.stack([pose, child]))
    assert cons.violated(0, pose[None], child[None], cells[:1], cells[1:], me.half)[0]
    found = me.search.solve(pose, me.stage, cons)
    clear = other.radius + me.radius
    if found is not None:
        for a, b in zip(found.states[:-1], found.states[1:], strict=True):
            chord = shapely.LineString([a[:2], b[:2]]) if np.any(a[:2] != b[:2]) else None
            geom = chord if chord is not None else shapely.Point(a[:2])
            assert shapely.distance(geom, shapely.Point(ahead[:2])) >= clear


def test_compiled_expansion_equals_the_numpy_constraint_test(setup):
    """The compiled expansion (flow fused in) gives exactly the children that the numpy
    path admits: the same poses bit for bit, the same cells and orientation cells, in
    the same order, touching boxes included."""
    scenario, planner, _plan, search, half = setup
    rng = np.random.default_rng(3)
    x0 = np.asarray(scenario.robots[0].start)
    parents = x0 + rng.normal(scale=(0.3, 0.3, 2.0), size=(40, 3))
    pc = cells_of(planner.grid, parents)
    q = pc[0]
    lo = rng.integers(-12, 12, size=(6, 2)) + q
    boxes = np.column_stack([lo[:, 0], lo[:, 0] + 3, lo[:, 1], lo[:, 1] + 3]).astype(float)
    boxes[0, 1] = pc[1, 0] - half[0]  # exactly touching a parent's box
    kids = search._children(parents)
    kc = search._cells(kids)
    cons = Constraints(boxes=[boxes])
    ok = search._safe_cells(kc) & ~cons.violated(0, parents[:, None], kids, pc[:, None], kc, half)
    par, inp = np.nonzero(ok)
    got = search._expand(parents, pc, cons, 0, ALL, 0)
    assert 0 < len(par) < ok.size
    assert np.array_equal(got[0], par) and np.array_equal(got[1], inp)
    assert np.array_equal(got[2], kids[par, inp]) and np.array_equal(got[3], kc[par, inp])
    assert np.array_equal(got[4], search._theta_cells(kids[par, inp, 2]))
    # the other modes, against the numpy path of the same expansion
    for mode in (ALL, FIRST_PER_CELL, WINNING):
        args = (parents, pc, cons, 0, half, search._safe_pad, search._seen, mode)
        end = (lambda kept, cells, kt: search._end_cost(kept, cells, kt, 0),)
        want = _expand_numpy(search._flow, *args, *end)
        _restore(search, want, mode)
        stages = compiled_stages(search.plan, 0, search.lookahead) if mode == WINNING else None
        have = expand(search._flow, *args, stages, *end)
        _restore(search, have, mode)
        assert all(np.array_equal(a, b) for a, b in zip(want, have, strict=True)), mode
        assert (search._seen == -1).all() and len(have[0]) > 0
    assert len(want[0]) < len(par) and (want[5] < BIG).all()  # WINNING keeps fewer


def _restore(search, part, mode):
    """Restore the scratch marks that FIRST_PER_CELL left (as the search does)."""
    if mode == FIRST_PER_CELL:
        _, ny, nt = search.grid.shape
        search._seen[(part[3][:, 0] * ny + part[3][:, 1]) * nt + part[4]] = -1


def test_compiled_doomed_boxes_equal_the_numpy_box_test(setup):
    """``Constraints.doomed``'s compiled box test equals meeting each eps-box by hand."""
    from controllers.coordination.geometry import boxes_meet, span_boxes

    _scenario, _planner, _plan, _search, half = setup
    rng = np.random.default_rng(4)
    cells = rng.integers(0, 40, size=(300, 2))
    lo = rng.integers(0, 40, size=(5, 2))
    boxes = np.column_stack([lo[:, 0], lo[:, 0] + 2, lo[:, 1], lo[:, 1] + 2]).astype(float)
    boxes[0, 0] = cells[0, 0] + half[0]  # exactly touching
    mine = span_boxes(cells, cells, half)
    want = np.zeros(len(cells), dtype=bool)
    for box in boxes:
        want |= boxes_meet(mine, box)
    got = Constraints(boxes=[boxes]).doomed(0, np.zeros((len(cells), 3)), cells, half)
    assert want.any() and not want.all() and np.array_equal(got, want)


def test_cost_to_go_of_cells_matches_the_stage_values(setup):
    """The compiled per-stage cost equals reading each stage's value window by hand."""
    _scenario, planner, plan, search, _half = setup
    rng = np.random.default_rng(5)
    nx, ny, nt = planner.grid.shape
    ci, cj = rng.integers(-5, nx + 5, 4000), rng.integers(-5, ny + 5, 4000)
    ck = rng.integers(0, nt, 4000)
    got = search._cost(ci, cj, ck, 0)
    want = np.full(4000, BIG)
    for st in plan.stages[: 1 + search.lookahead]:
        value = st.controller.value_tyx
        for m in range(4000):
            li, lj = ci[m] - st.offset[0], cj[m] - st.offset[1]
            if 0 <= li < value.shape[2] and 0 <= lj < value.shape[1] and value[ck[m], lj, li] >= 0:
                want[m] = min(want[m], int(value[ck[m], lj, li]) + st.worst_exit)
    assert np.array_equal(got, want) and (got < BIG).any()


def test_pose_off_the_safe_cells_is_searched_by_the_slow_layer(setup):
    """A fine stage may hold a robot in a cell inside the coarse margin: from there the
    search hands over to the fine layer's search, whose inputs move at most v_f."""
    scenario, planner, plan, search, half = setup
    x0 = np.asarray(scenario.robots[0].start)
    q = cells_of(planner.grid, x0[None])[0]
    margin_safe = search.safe.copy()
    margin_safe[q[0], q[1]] = False  # the start's cell is inside the (coarse) margin
    slow_inputs = search.inputs[search.inputs[:, 0] <= 0.2]
    slow = LocalSearch(plan, planner.grid, search.safe, slow_inputs, scenario.tau, 3, half)
    fast = LocalSearch(plan, planner.grid, margin_safe, search.inputs, scenario.tau, 3, half)
    empty = Constraints(boxes=[np.zeros((0, 4))] * 3)
    assert np.abs(fast.solve(x0, 0, empty).inputs[:, 0]).max() > 0.2  # full speed, before
    fast.slow = slow
    assert not fast.in_safe_cell(x0) and slow.in_safe_cell(x0)
    found = fast.solve(x0, 0, empty, prefer_motion=True)
    assert found is not None and np.abs(found.inputs[:, 0]).max() <= 0.2
    assert slow.verify(x0, found.inputs, 0, empty) is not None  # the slow layer's own check
    beside = x0 + np.array([-3 * planner.grid.step[0], 0.0, 0.0])  # a safe cell ahead
    assert fast.in_safe_cell(beside)
    assert np.abs(fast.solve(beside, 0, empty).inputs[:, 0]).max() > 0.2  # the fast search
