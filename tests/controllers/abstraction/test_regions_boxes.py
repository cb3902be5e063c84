"""Cell boxes: made once per grid and shared; the region sets test only the doubtful cells."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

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


# -- only the doubtful cells get boxes: the same sets as testing every box ----------------


@st.composite
def region(draw, grid):
    """A union of boxes and triangles whose corners are often exactly on cell edges."""
    x0, x1, y0, y1 = regions._extents(grid)
    xs, ys = np.concatenate([x0, x1]), np.concatenate([y0, y1])

    def coord(edges):
        on_edge = st.sampled_from(edges.tolist())
        return draw(st.one_of(on_edge, st.floats(edges.min() - 0.2, edges.max() + 0.2)))

    parts = []
    for _ in range(draw(st.integers(1, 4))):
        a, b = sorted((coord(xs), coord(xs)))
        c, d = sorted((coord(ys), coord(ys)))
        if b - a < 1e-3 or d - c < 1e-3:
            continue
        if draw(st.booleans()):
            parts.append(shapely.box(a, c, b, d))
        else:
            parts.append(shapely.Polygon([(a, c), (b, c), (a, d)]))
    return shapely.union_all(parts) if parts else shapely.box(0.2, 0.2, 0.4, 0.4)


def _every_box(grid, test, geom):
    shapely.prepare(geom)
    return test(geom, regions.cell_boxes(grid))


@settings(max_examples=80)
@given(st.data(), st.sampled_from([0.0, 0.05, 0.13]), st.sampled_from([0.0, 0.37]))
def test_candidate_cells_give_the_sets_of_every_box(data, margin, x0):
    grid = _grid(x0)
    geom = data.draw(region(grid))
    grown = geom.buffer(margin, quad_segs=16) if margin > 0 else geom
    assert (regions.outer(grid, geom, margin) == _every_box(grid, shapely.intersects, grown)).all()
    assert (regions.inner(grid, geom) == _every_box(grid, shapely.covers, geom)).all()
    ex = regions._extents(grid)
    ws = shapely.box(ex[0][2], ex[2][1], ex[1][-3], ex[3][-2])  # flush with cell edges
    for shape in (ws, ws.difference(geom)):  # a rectangle, and not one
        if shape.is_empty:
            continue
        shrunk = shape.buffer(-margin, join_style="mitre") if margin > 0 else shape
        expect = ~_every_box(grid, shapely.covers, shrunk) if not shrunk.is_empty else True
        assert (regions.outside(grid, shape, margin) == expect).all()
