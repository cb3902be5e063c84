"""The bit-packed reach-avoid solver against an explicit-transition oracle.

The oracle shares nothing with the solver but the offset boxes of
:func:`unicycle_posts`: it lists every cell's successors under every input
(no bits, no erosion, no pruning of inputs, no frontier) and iterates the
Bellman operator ``V(c) = min_u 1 + max_{c' in post(c, u)} V(c')`` to its
least fixed point. Grids up to 150 cells wide cover posts that straddle
words of the packed rows; periodic and bounded theta, the controllers'
exact rest posts and random avoid and target sets cover the rest.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controllers.abstraction import input_grid, solve_reach_avoid, state_grid, unicycle_posts

INF = np.iinfo(np.int64).max


def oracle_value(posts, target, avoid) -> np.ndarray:
    """``(n_theta, n_y, n_x)`` minimal worst-case steps, -1 unreachable, by plain iteration."""
    grid = posts.grid
    nx, ny, nt = grid.shape
    tgt = np.transpose(target, (2, 1, 0))
    avd = np.transpose(avoid, (2, 1, 0))
    value = np.where(tgt & ~avd, 0, INF).astype(np.int64)
    kk, jj, ii = np.meshgrid(np.arange(nt), np.arange(ny), np.arange(nx), indexing="ij")
    while True:
        best = value.copy()
        for u in range(posts.n_inputs):
            lo, hi = posts.lo[:, u], posts.hi[:, u]  # (nt, 3)
            ok = posts.theta_ok[:, u][kk]  # (nt, ny, nx)
            x0, x1 = ii + lo[kk, 0], ii + hi[kk, 0]
            y0, y1 = jj + lo[kk, 1], jj + hi[kk, 1]
            ok &= (x0 >= 0) & (x1 < nx) & (y0 >= 0) & (y1 < ny)
            worst = np.zeros_like(value)
            for dt in range(int((hi[:, 2] - lo[:, 2]).max()) + 1):
                t = lo[kk, 2] + np.minimum(dt, hi[kk, 2] - lo[kk, 2])
                t = (kk + t) % nt if grid.periodic[2] else np.clip(t, 0, nt - 1)
                for dy in range(int((hi[:, 1] - lo[:, 1]).max()) + 1):
                    y = np.clip(y0 + np.minimum(dy, y1 - y0), 0, ny - 1)
                    for dx in range(int((hi[:, 0] - lo[:, 0]).max()) + 1):
                        x = np.clip(x0 + np.minimum(dx, x1 - x0), 0, nx - 1)
                        worst = np.maximum(worst, value[t, y, x])
            cand = np.where(ok & (worst < INF), worst + 1, INF)
            best = np.minimum(best, cand)
        best[avd] = INF
        if np.array_equal(best, value):
            return np.where(value == INF, -1, value)
        value = best


def _problem(nx, ny, nt, periodic, exact_rest, seed, inputs=None):
    eta = 0.05
    grid = state_grid(
        (0.0, 0.0, -math.pi),
        ((nx - 1) * eta, (ny - 1) * eta, math.pi),
        (eta, eta, 2 * math.pi / nt),
        periodic_theta=periodic,
    )
    inputs = inputs or input_grid((0.0, -1.0), (0.6, 1.0), (0.2, 0.5))
    posts = unicycle_posts(grid, inputs, 0.3, exact_rest=exact_rest)
    rng = np.random.default_rng(seed)
    shape = grid.shape
    avoid = rng.random(shape[:2]) < 0.06
    target = np.zeros(shape[:2], dtype=bool)
    cx, cy = rng.integers(0, shape[0]), rng.integers(0, shape[1])
    target[max(0, cx - 2) : cx + 3, max(0, cy - 2) : cy + 3] = True
    target3 = np.repeat(target[:, :, None], shape[2], axis=2)
    avoid3 = np.repeat(avoid[:, :, None], shape[2], axis=2)
    avoid3 |= rng.random(shape) < 0.02  # some cells blocked at one orientation only
    return posts, target3, avoid3


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    nx=st.sampled_from([5, 9, 33, 64, 65, 80]),
    ny=st.integers(3, 5),
    nt=st.sampled_from([20, 24, 32]),
    periodic=st.booleans(),
    exact_rest=st.booleans(),
    seed=st.integers(0, 2**31 - 1),
)
def test_value_equals_the_explicit_oracle(nx, ny, nt, periodic, exact_rest, seed):
    posts, target, avoid = _problem(nx, ny, nt, periodic, exact_rest, seed)
    got = solve_reach_avoid(posts, target, avoid).value_tyx
    expected = oracle_value(posts, target, avoid)
    bad = np.argwhere(got != expected)
    assert len(bad) == 0, f"{len(bad)} cells differ, first [theta, y, x] {bad[:3].tolist()}"


@pytest.mark.parametrize("seed", [3, 7])
def test_long_games_equal_the_oracle(seed):
    """Periodic theta and exact rest (the controllers' mode): games of 25+ levels."""
    posts, target, avoid = _problem(9, 6, 24, True, True, seed=seed)
    got = solve_reach_avoid(posts, target, avoid)
    assert got.levels >= 20
    np.testing.assert_array_equal(got.value_tyx, oracle_value(posts, target, avoid))


@pytest.mark.slow
def test_three_words_wide_equals_the_oracle():
    posts, target, avoid = _problem(130, 6, 32, True, True, seed=2)
    got = solve_reach_avoid(posts, target, avoid)
    assert got.levels >= 30
    np.testing.assert_array_equal(got.value_tyx, oracle_value(posts, target, avoid))


@pytest.mark.slow
def test_fast_posts_straddling_words():
    """v up to 3 m/s: posts about 20 cells away in x, read across 64-bit word boundaries."""
    fast = input_grid((0.0, -1.0), (3.0, 1.0), (1.0, 1.0))
    posts, target, avoid = _problem(150, 8, 24, True, True, seed=7, inputs=fast)
    target[:] = False
    target[60:70] = True  # a band across the first word boundary, all y and theta
    avoid[:] = False
    avoid[20:23, 3:5] = True
    assert posts.hi[..., 0].max() >= 17 and posts.lo[..., 0].min() <= -17
    got = solve_reach_avoid(posts, target, avoid).value_tyx
    np.testing.assert_array_equal(got, oracle_value(posts, target, avoid))
    assert got.max() > 20  # not a trivial game
    assert (got[:, :, 130:] > 0).sum() > 500  # won in the third word, from the first two


def test_max_levels_truncates_the_same_value():
    posts, target, avoid = _problem(70, 5, 24, True, True, seed=3)
    full = solve_reach_avoid(posts, target, avoid)
    assert full.levels > 3
    part = solve_reach_avoid(posts, target, avoid, max_levels=3)
    assert part.levels == 3
    np.testing.assert_array_equal(part.value_tyx, np.where(full.value_tyx <= 3, full.value_tyx, -1))


def test_progress_counts_the_cells_won():
    posts, target, avoid = _problem(40, 5, 24, False, False, seed=11)
    seen = []
    res = solve_reach_avoid(posts, target, avoid, progress=lambda *a: seen.append(a))
    assert [s[0] for s in seen] == list(range(1, res.levels + 1))
    assert seen[-1][1] == int((res.value_tyx >= 0).sum())
    assert all(s[2] == res.value_tyx.size for s in seen)


def test_empty_target_and_all_avoid():
    posts, target, avoid = _problem(20, 5, 6, True, True, seed=1)
    none = solve_reach_avoid(posts, np.zeros_like(target), avoid)
    assert none.levels == 0 and (none.value_tyx == -1).all()
    blocked = solve_reach_avoid(posts, target, np.ones_like(avoid))
    assert (blocked.value_tyx == -1).all()


def test_wrong_mask_shape_is_refused():
    posts, target, avoid = _problem(20, 5, 6, True, True, seed=1)
    with pytest.raises(ValueError, match="target must have the grid's shape"):
        solve_reach_avoid(posts, target[:-1], avoid)
