"""Grids place points like SCOTS; posts are sound boxes of cell offsets."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from controllers.abstraction import input_grid, state_grid, unicycle_posts
from controllers.abstraction.grid import UniformGrid
from zonoenv.dynamics import flow


def test_points_are_multiples_of_eta_inside_bounds():
    g = UniformGrid((0.0, 0.0, -math.pi), (1.0, 1.0, math.pi), (0.05, 0.05, 0.05))
    assert g.shape == (21, 21, 125)
    np.testing.assert_allclose(g.axis(2)[[0, -1]], [-3.10, 3.10])
    g2 = UniformGrid((0.01,), (0.33,), (0.1,))
    np.testing.assert_allclose(g2.axis(0), [0.1, 0.2, 0.3])


def test_periodic_theta_tiles_the_circle():
    g = state_grid((0, 0, -math.pi), (1, 1, math.pi), (0.05, 0.05, 0.05))
    assert g.shape[2] == 126  # ceil(2 pi / 0.05)
    assert g.step[2] <= 0.05
    assert math.isclose(g.step[2] * g.shape[2], 2 * math.pi)
    # wrapping: theta and theta + 2 pi fall in the same cell
    a = g.index([0.5, 0.5, 3.1])
    b = g.index([0.5, 0.5, 3.1 - 2 * math.pi])
    assert tuple(a) == tuple(b)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"lower": (0, 0), "upper": (1, 1), "eta": (0.1, 0)}, "eta"),
        ({"lower": (0, 1), "upper": (1, 1), "eta": (0.1, 0.1)}, "lower < upper"),
        ({"lower": (0, float("nan")), "upper": (1, 1), "eta": (0.1, 0.1)}, "finite"),
        ({"lower": (0,), "upper": (1, 1), "eta": (0.1, 0.1)}, "one entry per dimension"),
    ],
)
def test_bad_grids_name_the_field(kwargs, word):
    with pytest.raises(ValueError, match=word):
        UniformGrid(**kwargs)


def test_bad_posts_arguments():
    g = state_grid((0, 0, -math.pi), (1, 1, math.pi), (0.05, 0.05, 0.05))
    u = input_grid((0, -1), (1, 1), (0.5, 0.5))
    with pytest.raises(ValueError, match="tau"):
        unicycle_posts(g, u, 0.0)


GRID = state_grid((0.0, 0.0, -math.pi), (2.0, 2.0, math.pi), (0.05, 0.05, 0.05))
INPUTS = input_grid((0.0, -1.5), (1.0, 1.5), (0.1, 0.1))
POSTS = unicycle_posts(GRID, INPUTS, 0.3)


@given(
    i=st.integers(8, 30),
    j=st.integers(8, 30),
    k=st.integers(0, GRID.shape[2] - 1),
    u=st.integers(0, INPUTS.size - 1),
    frac=st.tuples(*[st.floats(-0.4999, 0.4999)] * 3),
)
def test_post_box_contains_the_flow_of_every_state_of_the_cell(i, j, k, u, frac):
    """The growth bound is sound: any state of the cell lands inside the post box."""
    centre = GRID.center([i, j, k])
    x0 = centre + np.asarray(frac) * GRID.step
    x1 = flow(x0, POSTS.u[u], 0.3)
    idx = GRID.index(x1)
    lo, hi = POSTS.lo[k, u], POSTS.hi[k, u]
    assert i + lo[0] <= idx[0] <= i + hi[0]
    assert j + lo[1] <= idx[1] <= j + hi[1]
    dt = (idx[2] - k - lo[2]) % GRID.shape[2]
    assert dt <= hi[2] - lo[2]


def test_posts_do_not_depend_on_position():
    """One flow per (orientation, input): the offsets are the same for every cell."""
    k, u = 17, 200
    lo, hi = POSTS.lo[k, u], POSTS.hi[k, u]
    for i, j in [(5, 5), (20, 31), (37, 9)]:
        c = GRID.center([i, j, k])
        x1 = flow(c, POSTS.u[u], 0.3)
        idx = GRID.index(x1)
        assert i + lo[0] <= idx[0] <= i + hi[0] and j + lo[1] <= idx[1] <= j + hi[1]
