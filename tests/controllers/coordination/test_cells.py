"""The eps-boxes of condition (9) contain the robot's swept disk."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

import zonoenv
from controllers.abstraction import state_grid
from controllers.abstraction.planner import check_precision
from controllers.coordination.cells import boxes_meet, point_boxes, swept_boxes
from controllers.coordination.prediction import cells_of
from zonoenv.dynamics import sample_motion
from zonoenv.scenario import AbstractionParams

GRID = state_grid((0, 0, -math.pi), (10, 10, math.pi), (0.05, 0.05, 0.05))
EPS = 0.2
RADIUS = 0.1
TAU = 0.3
HALF = (EPS / 0.05, EPS / 0.05)


def test_the_constants_here_are_a_precision_the_planner_accepts():
    """The box tests below use the default eps and grid, a 0.1 m robot at 1 m/s and
    1.5 rad/s, and tau 0.3 s: a setting that check_precision (the planner's own
    condition) accepts; with no room left for the sagitta it is refused."""
    params = AbstractionParams()
    assert params.eps == EPS and params.state_eta[:2] == (0.05, 0.05)
    robot = dataclasses.replace(
        zonoenv.load("paper").robots[0], radius=RADIUS, v_range=(0.0, 1.0), omega_range=(-1.5, 1.5)
    )
    assert check_precision(params, robot, TAU) == []
    tight = dataclasses.replace(params, eps=RADIUS + 0.05 / 2)
    assert any("online cells" in p for p in check_precision(tight, robot, TAU))


@given(
    x=st.floats(2, 8),
    y=st.floats(2, 8),
    th=st.floats(-math.pi, math.pi),
    v=st.floats(0, 1),
    w=st.floats(-1.5, 1.5),
)
def test_swept_box_contains_the_disk_along_the_whole_step(x, y, th, v, w):
    x0 = np.array([x, y, th])
    path = sample_motion(x0, np.array([v, w]), TAU, 50)
    cells = cells_of(GRID, path[[0, -1]])
    box = swept_boxes(cells[None], HALF)[0, 0]  # grid units
    lo = GRID.first[:2] + np.array([box[0], box[2]]) * 0.05
    hi = GRID.first[:2] + np.array([box[1], box[3]]) * 0.05
    assert np.all(path[:, 0] - RADIUS >= lo[0] - 1e-12) and np.all(
        path[:, 0] + RADIUS <= hi[0] + 1e-12
    )
    assert np.all(path[:, 1] - RADIUS >= lo[1] - 1e-12) and np.all(
        path[:, 1] + RADIUS <= hi[1] + 1e-12
    )


def test_boxes_meet_is_closed_and_symmetric():
    a = point_boxes(np.array([10, 10]), HALF)
    b = point_boxes(np.array([18, 10]), HALF)  # exactly 2 eps apart: touching counts
    c = point_boxes(np.array([19, 10]), HALF)
    assert boxes_meet(a, b) and boxes_meet(b, a)
    assert not boxes_meet(a, c) and not boxes_meet(c, a)


def test_disjoint_boxes_mean_no_collision():
    """Two robots whose swept boxes never meet stay more than 2 r apart."""
    rng = np.random.default_rng(1)
    checked = 0
    for _ in range(300):
        p = rng.uniform([3, 3, -3], [7, 7, 3], size=(2, 3))
        u = rng.uniform([0, -1.5], [1, 1.5], size=(2, 2))
        paths = sample_motion(p, u, TAU, 40)
        boxes = [swept_boxes(cells_of(GRID, paths[[0, -1], i])[None], HALF)[0, 0] for i in range(2)]
        if not boxes_meet(boxes[0], boxes[1]):
            checked += 1
            d = np.linalg.norm(paths[:, 0, :2] - paths[:, 1, :2], axis=1).min()
            assert d >= 2 * RADIUS
    assert checked > 50
