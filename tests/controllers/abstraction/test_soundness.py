"""Soundness of abstraction + synthesis + refinement, in closed loop with the exact flow.

From random concrete states of the winning domain, the controller must
(1) keep every next state inside the post it predicted (the growth bound),
(2) never let the robot's disk touch an obstacle or leave the workspace,
checked along the motion and not only at the sampling times,
(3) reach the target within the value's number of steps.
A deliberately weakened growth bound must break this, and the test shows it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.abstraction import (
    StaticController,
    input_grid,
    solve_reach_avoid,
    state_grid,
    unicycle_posts,
)
from controllers.abstraction.regions import avoid_mask, inner, lift
from zonoenv.dynamics import sample_motion

RADIUS = 0.1  # [m] robot disk
EPS = 0.15  # [m] precision; >= v_max tau / 2, which makes inter-sample safety follow
TAU = 0.3
SUBSTEPS = 60  # samples along each step; the check adds half their spacing as margin
WORKSPACE = shapely.box(0.0, 0.0, 2.0, 2.0)
OBSTACLE = shapely.Polygon([(0.9, 0.0), (1.2, 0.0), (1.2, 0.9), (1.05, 1.1), (0.9, 0.9)])
TARGET = shapely.box(1.5, 0.25, 1.85, 0.6)


def build(growth: float, exact_rest: bool = False) -> StaticController:
    grid = state_grid((0.0, 0.0, -math.pi), (2.0, 2.0, math.pi), (0.05, 0.05, 0.05))
    inputs = input_grid((0.0, -1.5), (1.0, 1.5), (0.1, 0.1))
    posts = unicycle_posts(grid, inputs, TAU, growth=growth, exact_rest=exact_rest)
    avoid = avoid_mask(grid, OBSTACLE, WORKSPACE, RADIUS + EPS)
    target = inner(grid, TARGET) & ~avoid
    n_t = grid.shape[2]
    result = solve_reach_avoid(posts, lift(target, n_t), lift(avoid, n_t))
    return StaticController(posts=posts, value_tyx=result.value_tyx)


SOUND = build(growth=1.0)
SOUND_EXACT_REST = build(growth=1.0, exact_rest=True)  # the controllers' mode


def closed_loop_violations(ctrl: StaticController, x0: np.ndarray) -> list[str]:
    """Run the closed loop from ``x0``; return what went wrong (empty when sound)."""
    problems: list[str] = []
    grid = ctrl.grid
    v0 = ctrl.value_at(x0)
    x = np.asarray(x0, dtype=np.float64)
    inner_ws = WORKSPACE.buffer(-RADIUS)
    for step in range(v0 + 1):
        value = ctrl.value_at(x)
        if value < 0:
            problems.append(f"step {step}: left the winning domain at {x}")
            return problems
        if value == 0:
            return problems
        u = ctrl.get_control(x)
        k = ctrl.cell(x)
        ui = int(np.flatnonzero(np.all(ctrl.posts.u == u, axis=1))[0])
        lo, hi = ctrl.posts.lo[k[2], ui], ctrl.posts.hi[k[2], ui]
        path = sample_motion(x, u, TAU, SUBSTEPS)  # (SUBSTEPS + 1, 3)
        x_next = path[-1]
        idx = grid.index(x_next)
        dt = (idx[2] - k[2] - lo[2]) % grid.shape[2]
        if not (
            k[0] + lo[0] <= idx[0] <= k[0] + hi[0]
            and k[1] + lo[1] <= idx[1] <= k[1] + hi[1]
            and dt <= hi[2] - lo[2]
        ):
            problems.append(f"step {step}: next state {x_next} outside the predicted post")
        spacing = float(np.max(np.linalg.norm(np.diff(path[:, :2], axis=0), axis=1)))
        pts = shapely.points(path[:, :2])
        clearance = shapely.distance(OBSTACLE, pts).min()
        if clearance <= RADIUS + spacing / 2:
            problems.append(f"step {step}: disk touches the obstacle (clearance {clearance:.4f})")
        if not shapely.contains(inner_ws.buffer(-spacing / 2), pts).all():
            problems.append(f"step {step}: disk leaves the workspace")
        if ctrl.value_at(x_next) > value - 1 or ctrl.value_at(x_next) < 0:
            nxt = ctrl.value_at(x_next)
            problems.append(f"step {step}: value did not decrease ({value} -> {nxt})")
        x = x_next
    if ctrl.value_at(x) != 0:
        problems.append(f"target not reached within V(x0) = {v0} steps")
    return problems


def winning_states(ctrl: StaticController, n: int, seed: int) -> np.ndarray:
    """``n`` uniformly random concrete states whose cell is winning."""
    rng = np.random.default_rng(seed)
    lo = np.array([0.0, 0.0, -math.pi])
    hi = np.array([2.0, 2.0, math.pi])
    out = []
    while len(out) < n:
        xs = rng.uniform(lo, hi, size=(4 * n, 3))
        ok = ctrl.values_at(xs) > 0
        out.extend(xs[ok])
    return np.asarray(out[:n])


def test_problem_is_non_trivial():
    assert SOUND.n_winning > 20_000
    assert int(SOUND.value.max()) >= 8


@settings(max_examples=60)
@given(seed=st.integers(0, 2**32 - 1), exact_rest=st.booleans())
def test_closed_loop_from_random_winning_states_is_sound(seed, exact_rest):
    ctrl = SOUND_EXACT_REST if exact_rest else SOUND
    x0 = winning_states(ctrl, 1, seed)[0]
    assert closed_loop_violations(ctrl, x0) == []


def test_exact_rest_posts_win_more_and_contain_the_sound_domain():
    """The exact post of v = 0 only removes spurious successors: the winning domain grows."""
    assert SOUND_EXACT_REST.n_winning > SOUND.n_winning
    assert np.all(SOUND_EXACT_REST.value[SOUND.winning] >= 0)


def test_exact_rest_closed_loop_deterministic_sample():
    for x0 in winning_states(SOUND_EXACT_REST, 300, seed=11)[:120]:
        assert closed_loop_violations(SOUND_EXACT_REST, x0) == []


def test_weakened_growth_bound_is_caught():
    """Dropping the growth term (the classic mistake) makes the same check fail."""
    weak = build(growth=0.0)
    found = []
    for x0 in winning_states(weak, 300, seed=7):
        found.extend(closed_loop_violations(weak, x0))
        if found:
            break
    assert found, "a weakened growth bound went undetected: the soundness test is too weak"


def test_sound_bound_passes_the_same_deterministic_sample():
    """The exact sample that exposes the weakened bound passes with the sound one."""
    for x0 in winning_states(SOUND, 300, seed=7)[:100]:
        assert closed_loop_violations(SOUND, x0) == []


def test_get_control_raises_and_peek_returns_none_outside():
    from controllers.errors import NotWinningError

    inside_obstacle = np.array([0.85, 0.5, 0.0])
    assert SOUND.peek_control(inside_obstacle) is None
    with pytest.raises(NotWinningError, match="outside the winning domain"):
        SOUND.get_control(inside_obstacle)
    assert SOUND.peek_control(np.array([5.0, 5.0, 0.0])) is None  # outside the grid


@pytest.mark.parametrize("exact_rest", [False, True])
def test_compiled_choice_matches_the_numpy_rule(exact_rest):
    """The pruned compiled choice equals the first of the numpy order over full posts
    (worst, mean, -|v|, |omega|, index; ``test_choice`` checks the order itself)."""
    ctrl = build(1.0, exact_rest)
    rng = np.random.default_rng(1)
    winning = np.argwhere(ctrl.value_tyx > 0)  # (k, j, i)
    checked = 0
    for k, j, i in winning[rng.choice(len(winning), size=min(300, len(winning)), replace=False)]:
        worst, _ = ctrl.post_values((i, j, k))
        want = int(ctrl.input_order((i, j, k))[0])
        assert worst[want] <= ctrl.value_tyx[k, j, i] - 1  # the value drops
        assert ctrl.input_index((i, j, k)) == want
        checked += 1
    assert checked >= 100
