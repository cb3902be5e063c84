"""The grid placement of random_scenario against shapely, an oracle independent of it."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from zonoenv.errors import ScenarioError
from zonoenv.scenario import Region, RobotSpec, Scenario
from zonoenv.scenario import validate as validate_module
from zonoenv.scenario.validate import reachable_by_construction
from zonoenv.scenarios import random_scenario
from zonoenv.scenarios.generators import _random_obstacles
from zonoenv.scenarios.random_layout import (
    CELL,
    ROUND,
    _square_far,
    free_cells,
    largest_component,
    obstacle_arrays,
)

TOL = 1e-4  # [m] coordinates are written with 4 decimals
SEGS = 64  # quarter-circle segments of the oracle's buffers


def grown(union, d: float):
    """``union`` grown by a polygon drawn around the disk of radius ``d`` (contains it)."""
    return union.buffer(d / math.cos(math.pi / (4 * SEGS)), quad_segs=SEGS)


def oracle_free(s: Scenario, clearance: float):
    """The components of the points at least ``clearance`` from every obstacle and wall."""
    free = s.workspace.buffer(-clearance, join_style="mitre")
    if s.obstacles:
        free = free.difference(grown(s.obstacle_union, clearance))
    return list(shapely.get_parts(free))


def assert_reachable(s: Scenario, clearance: float) -> None:
    """Each start and its goal's centre lie in one component of the free space kept at
    ``clearance`` (less the 4-decimal rounding): a path at that clearance joins them."""
    parts = oracle_free(s, clearance - TOL)
    for i, r in enumerate(s.robots):
        x0, x1, y0, y1 = r.goal.coords
        start, goal = shapely.Point(r.start[:2]), shapely.Point((x0 + x1) / 2, (y0 + y1) / 2)
        mine = [k for k, p in enumerate(parts) if p.covers(start)]
        assert mine, f"robot {i}'s start is not in the free space"
        assert parts[mine[0]].covers(goal), f"robot {i}'s goal is not reachable at {clearance}"


@settings(max_examples=25, deadline=None)
@given(
    n_robots=st.integers(1, 20),
    n_obstacles=st.integers(0, 14),
    extra=st.floats(0, 6),
    seed=st.integers(0, 2**31 - 2),
    clearance=st.floats(0.1, 0.9),
    goal_size=st.floats(0.2, 1.2),
)
def test_every_goal_is_reachable_from_its_start_at_the_clearance(
    n_robots, n_obstacles, extra, seed, clearance, goal_size
):
    size = round(max(10.0, 4 * math.sqrt(n_robots)) + extra, 2)
    try:
        s = random_scenario(n_robots, n_obstacles, size, seed, clearance, goal_size)
    except ValueError as err:
        assert "could not place" in str(err)
        return
    assert_reachable(s, clearance)


@pytest.mark.parametrize("seed", range(6))
def test_the_default_layouts_are_reachable_at_the_clearance(seed):
    assert_reachable(random_scenario(10, 8, seed=seed), 0.45)


def _obstacles(seed: int, n: int, size: float):
    regions, rings = _random_obstacles(np.random.default_rng(seed), n, size)
    union = shapely.union_all([r.polygon for r in regions]) if regions else shapely.Polygon()
    return rings, union


@pytest.mark.parametrize("seed", range(4))
def test_free_cells_keep_the_clearance_with_all_their_points(seed):
    """A cell marked 2 is at the clearance with all its points (shapely's distance from the
    whole cell), a cell marked 1 with its centre only; a cell marked 0 has its centre closer."""
    size, clearance, m = 10.0, 0.45, 80
    rings, union = _obstacles(seed, 10, size)
    cells = free_cells(*obstacle_arrays(rings), size, m, clearance)
    c = size / m
    jj, ii = np.mgrid[0:m, 0:m]
    boxes = shapely.box(ii * c, jj * c, (ii + 1) * c, (jj + 1) * c).ravel()
    centres = shapely.points(((ii + 0.5) * c).ravel(), ((jj + 0.5) * c).ravel())
    walls = shapely.box(0, 0, size, size).exterior
    to_obstacle = shapely.distance(union, boxes)
    to_wall = shapely.distance(walls, boxes)
    flat = cells.ravel()
    whole = (to_obstacle >= clearance) & (to_wall >= clearance)
    assert whole[flat == 2].all()
    at_centre = (shapely.distance(union, centres) >= clearance) & (
        shapely.distance(walls, centres) >= clearance
    ) & shapely.within(centres, shapely.box(0, 0, size, size))  # fmt: skip
    assert (at_centre == (flat >= 1)).all()
    # the grid is conservative by at most the cell's diagonal
    far = (to_obstacle >= clearance + math.sqrt(2) * c) & (to_wall >= clearance + math.sqrt(2) * c)
    assert (flat[far] == 2).all()


def test_the_largest_component_is_4_connected_and_largest():
    rng = np.random.default_rng(3)
    free = (rng.random((30, 30)) < 0.62).astype(np.int8) * 2
    comp, area = largest_component(free)
    from scipy import ndimage

    labels, _ = ndimage.label(free == 2)
    sizes = np.bincount(labels.ravel())[1:]
    assert len(comp) == sizes.max() and area == len(comp)
    assert len(set(labels.ravel()[comp])) == 1


@settings(max_examples=200, deadline=None)
@given(
    seed=st.integers(0, 1000),
    gx=st.floats(0.0, 6.0),
    gy=st.floats(0.0, 6.0),
    h=st.floats(0.05, 0.8),
    d=st.floats(0.0, 1.0),
)
def test_the_square_test_is_shapelys_distance(seed, gx, gy, h, d):
    rings, union = _obstacles(seed, 4, 6.0)
    verts, offs, boxes = obstacle_arrays(rings)
    square = shapely.box(gx - h, gy - h, gx + h, gy + h)
    dist = union.distance(square)
    if abs(dist - d) < 1e-9:
        return  # a tie: either answer is within rounding
    assert _square_far(gx, gy, h, verts, offs, boxes, d) == (dist >= d)


def test_the_cells_are_small_and_the_rounding_margin_kept():
    assert CELL <= 0.125 and ROUND >= TOL


def _revalidated(s: Scenario) -> Scenario:
    """A copy of ``s`` validated in full, the reachability check at the radius included."""
    validate_module._LAST_WORK = None  # the check sets it: it ran
    copy = s.replace(name=s.name + "_copy")
    assert validate_module.last_work() is not None
    return copy


@settings(max_examples=15, deadline=None)
@given(
    n_robots=st.integers(1, 14),
    n_obstacles=st.integers(0, 14),
    seed=st.integers(0, 2**31 - 2),
    clearance=st.floats(0.1, 0.7),
)
def test_the_reachability_check_the_generator_skips_passes(n_robots, n_obstacles, seed, clearance):
    """random_scenario validates its scenario without the reachability check (its grid
    guarantees it): the same scenario validated in full passes it."""
    try:
        s = random_scenario(n_robots, n_obstacles, None, seed, clearance)
    except ValueError as err:
        assert "could not place" in str(err)
        return
    _revalidated(s)


def test_only_the_reachability_check_is_skipped_and_only_inside_the_block():
    walled = dict(
        name="walled",
        tau=0.3,
        max_time=30.0,
        sensing_radius=1.5,
        bounds=((0.0, 6.0), (0.0, 4.0)),
        obstacles=(Region.box(2.9, 3.1, 0.0, 4.0),),  # a wall from side to side
        robots=(RobotSpec(start=(1.0, 2.0, 0.0), goal=Region.box(4.5, 5.0, 1.5, 2.0)),),
    )
    with pytest.raises(ScenarioError, match="not connected"):
        Scenario(**walled)
    with reachable_by_construction():
        s = Scenario(**walled)  # the one check skipped
        bad = {
            **walled,
            "robots": (RobotSpec(start=(3.0, 2.0, 0.0), goal=walled["robots"][0].goal),),
        }
        with pytest.raises(ScenarioError, match="inside an obstacle"):
            Scenario(**bad)  # every other check runs
    with pytest.raises(ScenarioError, match="not connected"):
        s.replace(name="again")  # outside the block: in full


def test_the_generator_skips_the_check_and_a_copy_runs_it():
    validate_module._LAST_WORK = None
    s = random_scenario(10, 8, seed=4)
    assert validate_module.last_work() is None  # skipped: the grid guarantees it
    _revalidated(s)
