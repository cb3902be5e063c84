"""The fine layer: nested cells, values moved between the layers rounded INNER."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.abstraction.controller import StaticController
from controllers.abstraction.grid import input_grid, state_grid, window_over
from controllers.abstraction.plan import Stage
from controllers.abstraction.posts import unicycle_posts
from controllers.abstraction.refine import Refinement, common_view, fine_layer, project
from controllers.errors import ControllerError

INPUTS = input_grid((0.0, -0.1), (0.1, 0.1), (0.1, 0.1))


def coarse_grid(x0: float = -1.03, y0: float = 0.4):
    return state_grid((x0, y0, -math.pi), (x0 + 2.0, y0 + 1.5, math.pi), (0.05, 0.05, 0.5))


def stage_on(grid, bounds, values, layer: int) -> Stage:
    """A stage whose controller has ``values`` ``(nx, ny, nt)`` on ``grid``'s window."""
    sub, offset = window_over(grid, bounds)
    posts = unicycle_posts(sub, INPUTS, 0.3)
    ctrl = StaticController(posts=posts, value_tyx=np.ascontiguousarray(values.transpose(2, 1, 0)))
    return Stage(cell=0, offset=offset, controller=ctrl, layer=layer)


@pytest.mark.parametrize("factor", [3, 5])
@pytest.mark.parametrize("x0", [-1.03, 0.0, 0.41])
def test_fine_cells_tile_their_coarse_cell(factor, x0):
    coarse = coarse_grid(x0)
    layer = fine_layer(coarse, Refinement(factor=factor), 0.3)
    h = factor // 2
    for n in (0, 3, coarse.shape[0] - 1):
        centre = coarse.first[0] + n * coarse.step[0]
        kids = (
            layer.grid.first[0]
            + (factor * n + layer.shift[0] + np.arange(-h, h + 1)) * (layer.grid.step[0])
        )
        # the children's extents tile the parent's exactly
        assert kids[0] - layer.grid.step[0] / 2 == pytest.approx(centre - coarse.step[0] / 2)
        assert kids[-1] + layer.grid.step[0] / 2 == pytest.approx(centre + coarse.step[0] / 2)
        # and a point of a child quantises to the parent on the coarse grid
        for k in kids:
            for p in (k - 0.49 * layer.grid.step[0], k, k + 0.49 * layer.grid.step[0]):
                assert math.floor((p - coarse.first[0]) / coarse.step[0] + 0.5) == n
    assert layer.eps == pytest.approx(0.2 * 0.3 / 2)


def test_values_move_between_layers_rounded_inner():
    coarse = coarse_grid()
    layer = fine_layer(coarse, Refinement(), 0.3)
    bounds = (-0.8, 0.6, 0.2, 1.5)
    sub, offset = window_over(coarse, bounds)
    rng = np.random.default_rng(3)
    values = rng.integers(-1, 9, size=sub.shape).astype(np.int32)
    parent = stage_on(coarse, bounds, values, 0)
    # a coarse stage read on the fine window: each fine cell has its parent's value
    fine_sub, fine_offset = window_over(layer.grid, bounds)
    on_fine = project(parent, fine_sub.shape, fine_offset, True, layer)
    child = stage_on(layer.grid, bounds, on_fine, 1)
    # back on the coarse window: cells whose nine children lie in the fine window keep
    # their value, the edges (children cut off by the window) lose
    back = project(child, sub.shape, offset, False, layer)
    inside = back != -1
    assert np.array_equal(back[inside], values[inside])
    assert np.array_equal(back[1:-1, 1:-1], values[1:-1, 1:-1])
    # one losing fine cell makes its coarse cell losing; a worse one raises its value
    fine = on_fine.copy()
    i = 3 * (offset[0] + 4) + layer.shift[0] - fine_offset[0]  # centre child of (4, 5)
    j = 3 * (offset[1] + 5) + layer.shift[1] - fine_offset[1]
    winning = values[4, 5] >= 0
    fine[i, j, 0] = -1
    fine[i + 1, j + 1, 1] = 99 if winning[1] else -1
    moved = project(stage_on(layer.grid, bounds, fine, 1), sub.shape, offset, False, layer)
    assert moved[4, 5, 0] == -1
    assert moved[4, 5, 1] == (99 if winning[1] else -1)
    view = common_view(stage_on(layer.grid, bounds, fine, 1), sub.shape, offset, layer)
    assert view.shape == sub.shape[::-1] and np.array_equal(view.transpose(2, 1, 0), moved)


@pytest.mark.parametrize(
    "kwargs", [{"factor": 2}, {"factor": 1}, {"factor": 3.0}, {"speed": 0.0}, {"speed": True}]
)
def test_bad_refinement_is_refused(kwargs):
    with pytest.raises(ControllerError, match="Refinement"):
        Refinement(**kwargs)
