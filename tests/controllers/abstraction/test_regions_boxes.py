"""The cell boxes of a grid are made once and shared: the same shapes, never changed."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from controllers.abstraction import regions
from controllers.abstraction.grid import state_grid


def _grid(x0: float):
    return state_grid((x0, 0.0, -np.pi), (x0 + 1.0, 0.6, np.pi), (0.05, 0.05, 0.3))


def test_boxes_are_the_cells_extents_and_shared():
    grid = _grid(0.0)
    boxes = regions.cell_boxes(grid)
    xs, ys = grid.axis(0), grid.axis(1)
    assert boxes.shape == (len(xs), len(ys))
    i, j = 3, 5
    expect = shapely.box(xs[i] - 0.025, ys[j] - 0.025, xs[i] + 0.025, ys[j] + 0.025)
    assert boxes[i, j].equals_exact(expect, 1e-12)
    assert regions.cell_boxes(_grid(0.0)) is boxes  # an equal grid: the same array
    with pytest.raises(ValueError):
        boxes[0, 0] = None  # shared, so read-only


def test_the_box_memory_is_bounded(monkeypatch):
    monkeypatch.setattr(regions, "BOX_GRIDS", 2)
    monkeypatch.setattr(regions, "_boxes", type(regions._boxes)())
    first = regions.cell_boxes(_grid(0.0))
    regions.cell_boxes(_grid(1.0))
    regions.cell_boxes(_grid(2.0))
    assert len(regions._boxes) == 2
    assert regions.cell_boxes(_grid(0.0)) is not first  # forgotten, made again
