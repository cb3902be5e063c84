"""One route cell's reach-avoid problem, against masks built cell by cell with shapely here."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import shapely

from controllers.abstraction.grid import input_grid, state_grid, window_over
from controllers.abstraction.local_problem import local_problem, mask_digest
from controllers.abstraction.posts import unicycle_posts

GRID = state_grid((0.0, 0.0, -math.pi), (4.0, 4.0, math.pi), (0.1, 0.1, 0.4))
POSTS = unicycle_posts(GRID, input_grid((0.0, -1.0), (0.4, 1.0), (0.2, 0.5)), 0.3)


def _boxes(grid):
    xs, ys = grid.axis(0), grid.axis(1)
    hx, hy = grid.step[0] / 2, grid.step[1] / 2
    return [[shapely.box(x - hx, y - hy, x + hx, y + hy) for y in ys] for x in xs], xs, ys


def test_window_covers_the_box_and_sits_on_the_common_grid():
    window, (i0, j0) = window_over(GRID, (1.02, 0.55, 2.37, 1.91))
    np.testing.assert_allclose(window.axis(0), GRID.axis(0)[i0 : i0 + window.shape[0]])
    np.testing.assert_allclose(window.axis(1), GRID.axis(1)[j0 : j0 + window.shape[1]])
    assert window.axis(0)[0] <= 1.02 and window.axis(0)[-1] >= 2.37
    assert window.axis(1)[0] <= 0.55 and window.axis(1)[-1] >= 1.91
    assert window.axis(0)[1] > 1.02 and window.axis(0)[-2] < 2.37  # no more than needed
    clipped, offset = window_over(GRID, (-1.0, -1.0, 0.5, 0.5))
    assert offset == (0, 0) and clipped.axis(0)[0] == GRID.axis(0)[0]


def test_avoid_and_target_are_rounded_outward_and_inward():
    cell = shapely.Polygon([(1.0, 0.5), (2.5, 1.0), (2.0, 2.2), (0.8, 1.8)])
    window, _ = window_over(GRID, cell.bounds)
    workspace = shapely.box(0, 0, 4, 4)
    wall = shapely.box(1.6, 0.0, 1.7, 1.2)
    exit_region = shapely.box(1.8, 1.4, 2.4, 2.0)
    margin = 0.15
    posts = replace(POSTS, grid=window)
    problem = local_problem(posts, wall, workspace, margin, cell, exit_region, None)
    boxes, xs, ys = _boxes(window)
    grown = wall.buffer(margin, quad_segs=16)
    inside = workspace.buffer(-margin, join_style="mitre")
    nt = window.shape[2]
    for i, x in enumerate(xs):
        for j, y in enumerate(ys):
            b = boxes[i][j]
            centre_out = not cell.covers(shapely.Point(x, y))
            avoid = b.intersects(grown) or not inside.covers(b) or centre_out
            column = problem.avoid_cells[i, j]
            assert column.all() == avoid and column.any() == avoid
            target = exit_region.covers(b) and not avoid
            assert bool(problem.target[i, j, 0]) == target and problem.target.shape[2] == nt
    assert problem.target.any() and problem.avoid_cells.any()
    assert problem.producer["target"] == mask_digest(problem.target)
    assert problem.producer["grid"] == window.to_dict()
    cut = np.zeros_like(problem.target)
    cut[: cut.shape[0] // 2] = True  # the next stage wins only the left half
    again = local_problem(posts, wall, workspace, margin, cell, exit_region, cut)
    np.testing.assert_array_equal(again.target, problem.target & cut)
    assert (problem.target & ~cut).any()  # the cut removed targets: another controller
    assert again.producer["target"] != problem.producer["target"]
