"""The input choice of the refined controller: which of the inputs that realise the
value it takes (``controllers.abstraction.choice``).

Every input whose post's worst value is ``V - 1`` keeps the guarantee; the tie-break
decides how fast the robot goes. These tests pin the order (least worst, least mean,
largest ``|v|``, least ``|omega|``, index) against a plain Python oracle, and show what
it is for: on a straight corridor the closed loop drives at full speed, where the old
tie-break (least *sum* over the post, which favours the small posts of slow inputs) went
at ~0.8 of it, weaving.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import shapely

from controllers.abstraction import (
    StaticController,
    input_grid,
    solve_reach_avoid,
    state_grid,
    unicycle_posts,
)
from controllers.abstraction.regions import avoid_mask, inner, lift
from zonoenv.dynamics import flow_one

TAU = 0.3  # [s]
V_MAX = 1.0  # [m/s]


def corridor_controller() -> StaticController:
    """Reach-avoid on a 4.2 m x 1 m corridor into a box at its far end (radius 0.1 m,
    eps 0.15 m, the shipped grid steps and inputs)."""
    grid = state_grid((0.0, 0.0, -math.pi), (4.2, 1.0, math.pi), (0.05, 0.05, 0.05))
    inputs = input_grid((0.0, -1.5), (V_MAX, 1.5), (0.1, 0.1))
    posts = unicycle_posts(grid, inputs, TAU, growth=1.0, exact_rest=True)
    workspace = shapely.box(0.0, 0.0, 4.2, 1.0)
    avoid = avoid_mask(grid, shapely.Polygon(), workspace, 0.25)
    target = inner(grid, shapely.box(3.6, 0.3, 3.95, 0.7)) & ~avoid
    n_t = grid.shape[2]
    result = solve_reach_avoid(posts, lift(target, n_t), lift(avoid, n_t))
    return StaticController(posts=posts, value_tyx=result.value_tyx)


CORRIDOR = corridor_controller()


def oracle_choice(ctrl: StaticController, idx: tuple[int, int, int]) -> int:
    """The input the rule picks at cell ``idx``, from full posts in plain Python (exact
    means as fractions)."""
    worst, total = ctrl.post_values(idx)
    lo, hi = ctrl.posts.lo[idx[2]], ctrl.posts.hi[idx[2]]
    cells = np.prod(hi - lo + 1, axis=1)
    u = ctrl.posts.u
    ok = [w for w in range(len(u)) if worst[w] <= ctrl.value_tyx[idx[2], idx[1], idx[0]] - 1]
    return min(
        ok,
        key=lambda w: (
            int(worst[w]),
            Fraction(int(total[w]), int(cells[w])),
            -abs(float(u[w, 0])),
            abs(float(u[w, 1])),
            w,
        ),
    )


def test_compiled_choice_is_the_documented_order():
    """Least worst, then least mean, then fastest, then least turn, then index."""
    ctrl = CORRIDOR
    rng = np.random.default_rng(3)
    winning = np.argwhere(ctrl.value_tyx > 0)  # (k, j, i)
    for k, j, i in winning[rng.choice(len(winning), size=200, replace=False)]:
        want = oracle_choice(ctrl, (int(i), int(j), int(k)))
        assert ctrl.input_index((i, j, k)) == want
        assert list(ctrl.input_order((i, j, k))[:1]) == [want]  # the numpy order agrees


def test_straight_corridor_is_driven_at_full_speed():
    """From the corridor's start, heading along it, the closed loop reaches the target
    in the steps full speed needs (plus one), every step inside the value's bound. With
    the sum tie-break it took 14 steps, at a mean speed of 0.81 m/s."""
    x = np.array([0.3, 0.5, 0.0])
    bound = CORRIDOR.value_at(x)
    speeds = []
    while CORRIDOR.value_at(x) > 0:
        assert len(speeds) < bound  # the value drops every step (the guarantee)
        u = CORRIDOR.get_control(x)
        speeds.append(float(u[0]))
        x = np.asarray(flow_one(*x, *u, TAU))
    full_speed_steps = math.ceil((3.6 - 0.3) / (V_MAX * TAU))
    assert len(speeds) <= full_speed_steps + 1
    assert np.mean(speeds) >= 0.95 * V_MAX
