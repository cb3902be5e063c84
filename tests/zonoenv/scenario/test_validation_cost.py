"""Validation whose cost is bounded by the file: the cases of issue 23, counted in work.

The work (vertices buffered, per radius class and exact radius) is what the
validator bounds, and what these tests check; wall-clock bounds are generous
guards only (the machine is shared). The scenarios are built here, as text.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from zonoenv import limits
from zonoenv.errors import ScenarioError
from zonoenv.geometry import free_space
from zonoenv.scenario import loads
from zonoenv.scenario.connectivity import (
    HULL_VERTICES,
    WorkCounter,
    polygon_work,
    reflex_counts,
    unreachable_goal,
)
from zonoenv.scenario.validate import last_work

HEAD = 'name = "cost"\ntau = 0.3\nmax_time = 60.0\nsensing_radius = 1.0\n'


def _robot(x: float, y: float, gx: float, gy: float, radius: float = 0.1) -> str:
    goal = f"[{gx - 0.3:.4f}, {gx + 0.3:.4f}, {gy - 0.3:.4f}, {gy + 0.3:.4f}]"
    return f"[[robots]]\nstart = [{x:.4f}, {y:.4f}, 0.0]\ngoal = {{ box = {goal} }}\n" + (
        f"radius = {radius!r}\n"
    )


def distinct_radii(n: int) -> str:
    """``n`` triangles and ``n`` robots of ``n`` distinct radii (issue 23: 800 took 238 s)."""
    cols = math.ceil(math.sqrt(n))
    parts = [HEAD, f"[workspace]\nbounds = [[0.0, {2.0 * cols}], [0.0, {2.0 * cols}]]\n"]
    for k in range(n):
        x, y = 2.0 * (k % cols), 2.0 * (k // cols)
        tri = f"[[{x + 0.2}, {y + 0.2}], [{x + 0.8}, {y + 0.2}], [{x + 0.5}, {y + 0.7}]]"
        parts.append(f"[[obstacles]]\npolygon = {tri}\n")
    for k in range(n):
        g = (k + 1) % n
        x, y = 2.0 * (k % cols) + 1.5, 2.0 * (k // cols) + 1.5
        gx, gy = 2.0 * (g % cols) + 1.5, 2.0 * (g // cols) + 1.5
        parts.append(_robot(x, y, gx, gy, radius=round(0.1 + 1e-4 * k, 6)))
    return "\n".join(parts)


def star(vertices: int, robots: str | None = None, inner: float = 2.5) -> str:
    """One jagged star (radii 3 and ``inner`` m alternating) in a 20 m square."""
    pts = []
    for k in range(vertices):
        t = 2 * math.pi * k / vertices
        r = 3.0 if k % 2 == 0 else inner
        pts.append(f"[{10 + r * math.cos(t):.6f}, {10 + r * math.sin(t):.6f}]")
    body = robots or _robot(2.0, 10.0, 18.0, 10.0) + _robot(10.0, 2.0, 10.0, 18.0, 0.15)
    return (
        f"{HEAD}[workspace]\nbounds = [[0.0, 20.0], [0.0, 20.0]]\n"
        f"[[obstacles]]\npolygon = [{', '.join(pts)}]\n{body}"
    )


def boxes(n: int, radii: int) -> str:
    """``n`` small boxes on a lattice and 8 robots of ``radii`` distinct radii."""
    cols = math.ceil(math.sqrt(n))
    side = float(cols + 2)
    parts = [HEAD, f"[workspace]\nbounds = [[0.0, {side}], [0.0, {side}]]\n"]
    for k in range(n):
        x, y = 1.0 + k % cols, 1.0 + k // cols
        parts.append(f"[[obstacles]]\nbox = [{x:.1f}, {x + 0.2:.1f}, {y:.1f}, {y + 0.2:.1f}]\n")
    for k in range(8):
        x = 1.6 + 3 * k
        parts.append(_robot(x, 1.6, x, side - 1.4, radius=0.1 + 0.01 * (k % radii)))
    return "\n".join(parts)


def _timed_load(text: str) -> tuple[object, float]:
    t0 = time.process_time()
    s = loads(text)
    return s, time.process_time() - t0


def test_distinct_radii_cost_one_free_space_per_radius_class():
    s, cpu = _timed_load(distinct_radii(800))
    assert s.n_robots == 800
    # radii 0.1 .. 0.18 m fall in 8 classes of 2^(1/8); 2,400 triangle vertices each
    classes = {math.floor(8 * math.log2(r.radius)) for r in s.robots}
    assert len(classes) == 8 and last_work() == 8 * 2_400
    assert cpu < 60.0  # a guard: 238 s before, one free space per distinct radius


def test_a_jagged_polygon_costs_its_hull():
    s, cpu = _timed_load(star(16_000))
    assert len(s.obstacles) == 1
    assert last_work() < 2 * 16_000  # two radius classes of the hull (at most 16,000 vertices)
    assert cpu < 60.0  # a guard: 26-57 s before (the buffer of the jagged polygon itself)


@pytest.mark.slow
def test_a_larger_jagged_polygon_costs_its_hull():
    _, cpu = _timed_load(star(40_000))
    assert last_work() < 2 * 40_000
    assert cpu < 120.0


def _in_a_spike_gap(vertices: int, radius: float) -> str:
    """A robot of ``radius`` between the star's tips 0 and 2, near radius 2.9 (the hull
    cannot decide it), going to the far corner."""
    t = 2 * math.pi * 1.0 / vertices
    return _robot(10 + 2.9 * math.cos(t), 10 + 2.9 * math.sin(t), 18.0, 18.0, radius=radius)


def test_exact_work_over_the_budget_is_a_scenario_error_before_it_is_done():
    """A goal in a spike gap of a star whose 1,000 thin spikes all meet in its centre
    (inner radius 1 cm): the hull cannot decide, and the exact free space at 0.1 m costs
    about the square of the vertices (the offsets of every two spikes cross: 23 s of CPU,
    to find the goal unreachable)."""
    t = 2 * math.pi / 2_000
    gx, gy = 10 + 2.9 * math.cos(t), 10 + 2.9 * math.sin(t)  # between the tips 0 and 2
    goal = f"[{gx - 0.004:.6f}, {gx + 0.004:.6f}, {gy - 0.004:.6f}, {gy + 0.004:.6f}]"
    robot = f"[[robots]]\nstart = [2.0, 10.0, 0.0]\nradius = 0.1\ngoal = {{ box = {goal} }}\n"
    t0 = time.process_time()
    with pytest.raises(ScenarioError, match="max_validation_work") as info:
        loads(star(2_000, robots=robot, inner=0.01))
    assert info.value.field == "robots[0].goal"
    assert "exact radius 0.1 m" in str(info.value)
    assert "obstacles[0] alone, 2000 vertices (1000 reflex): at least" in str(info.value)
    assert time.process_time() - t0 < 30.0  # a guard: about 0.4 s (the count stops early)
    with limits.override(max_validation_work=100), pytest.raises(ScenarioError) as info:
        loads(distinct_radii(40))  # 120 vertices in its one radius class
    assert "more than the limit of 100" in str(info.value)


def test_a_jagged_polygon_whose_edges_keep_apart_costs_its_near_pairs():
    """A start in a spike gap of the star of radii 3 and 2.5 m, at 10 um: its edges come
    within 20 um only of their neighbours, so the exact buffer is cheap (about 0.02 s)
    and is counted so, not as the square of its 8,000 vertices (the count before
    2026-12-25, ``V * (1 + V // 64)`` = 1,008,000, refused it)."""
    s, cpu = _timed_load(star(8_000, robots=_in_a_spike_gap(8_000, 1e-5)))
    assert s.n_robots == 1
    assert last_work() < 400_000  # (272,056: mostly the envelopes met while counting)
    assert cpu < 60.0


def test_many_small_concave_polygons_are_counted_by_their_near_pairs():
    """1,500 stars of 64 vertices (radii 5 and 1 cm), each small enough to be buffered as
    it is in the fast check, all of whose edges come within a robot's radius of each
    other: 7 s of CPU per radius class, counted 96,000 before 2026-12-25, now refused."""
    parts = [HEAD, "[workspace]\nbounds = [[0.0, 40.0], [0.0, 41.0]]\n"]
    for k in range(1_500):
        cx, cy = 0.5 + k % 39, 1.5 + k // 39
        pts = [
            (cx + r * math.cos(2 * math.pi * i / 64), cy + r * math.sin(2 * math.pi * i / 64))
            for i in range(64)
            for r in [0.05 if i % 2 else 0.01]
        ]
        poly = ", ".join(f"[{x:.5f}, {y:.5f}]" for x, y in pts)
        parts.append(f"[[obstacles]]\npolygon = [{poly}]\n")
    parts.append(_robot(1.0, 0.5, 39.0, 0.5, radius=0.3))
    t0 = time.process_time()
    with pytest.raises(ScenarioError, match="max_validation_work") as info:
        loads("\n".join(parts))
    assert "radius class 0.3 m" in str(info.value)
    assert "64 vertices (32 reflex)" in str(info.value)
    assert time.process_time() - t0 < 60.0  # a guard: about 3 s, most of it parsing


def test_reflex_vertices_and_the_work_of_convex_polygons():
    ell = shapely.Polygon([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)])
    polys = np.array(
        [
            shapely.box(0, 0, 1, 1),
            ell,
            shapely.Polygon(list(ell.exterior.coords)[::-1]),  # clockwise: the same vertex
            shapely.Polygon([(0, 0), (1, 0), (2, 0), (2, 2)]),  # a straight vertex: not reflex
            shapely.Polygon([(0, 0), (4, 0), (4, 4), (3, 1), (2, 4), (1, 1), (0, 4)]),
        ],
        dtype=object,
    )
    assert list(reflex_counts(polys)) == [0, 1, 1, 0, 2]
    convex = np.array([shapely.box(0, 0, 1, 1), shapely.Point(0, 0).buffer(1.0)], dtype=object)
    for grow in (1e-6, 0.3, 100.0):  # a convex polygon costs its vertices, at any distance
        counted = polygon_work(convex, grow)
        assert counted.work == 4 + 64 and counted.complete and counted.candidates == 0


def _offset_crossings(poly: shapely.Polygon, grow: float) -> int:
    """Pairs of the polygon's edges, each moved out by ``grow``, that cross or touch."""
    xy = np.asarray(poly.exterior.coords)
    if not poly.exterior.is_ccw:
        xy = xy[::-1]
    a, b = xy[:-1], xy[1:]
    d = b - a
    out = np.c_[d[:, 1], -d[:, 0]] / np.hypot(d[:, 0], d[:, 1])[:, None]
    segs = shapely.linestrings(np.stack([a + grow * out, b + grow * out], axis=1))
    i, j = np.triu_indices(len(segs), 1)
    return int(shapely.intersects(segs[i], segs[j]).sum())


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(st.floats(0.0, 1.0), st.floats(0.2, 2.0)), min_size=4, max_size=40),
    st.floats(0.01, 1.5),
    st.booleans(),
)
def test_the_pairs_counted_bound_the_crossings_of_the_offset_edges(vertices, grow, clockwise):
    """Two offset edges cross only where their edges come within ``2 * grow`` and lie on
    two convex chains: every crossing is a pair counted (the count is an upper bound)."""
    turns = sorted(2 * math.pi * t for t, _ in vertices)
    gaps = np.diff([*turns, turns[0] + 2 * math.pi])
    assume(gaps.min() > 1e-3 and gaps.max() < math.pi)  # star-shaped about 0: simple
    pts = [(r * math.cos(t), r * math.sin(t)) for t, (_, r) in zip(turns, vertices, strict=True)]
    poly = shapely.Polygon(pts[::-1] if clockwise else pts)
    assume(poly.is_valid)
    counted = polygon_work(np.array([poly], dtype=object), grow)
    assert counted.pairs[0] >= _offset_crossings(poly, grow)


@pytest.mark.slow
def test_many_boxes_cost_once_per_radius_class():
    _timed_load(boxes(25_000, 1))
    assert last_work() == 100_000
    _, cpu_two = _timed_load(boxes(25_000, 2))
    assert last_work() == 200_000
    assert cpu_two < 120.0  # a guard: about 30 s per distinct radius before


def _reachable_oracle(
    ws: shapely.Polygon, obstacles: list, start: tuple, radius: float, goal: shapely.Polygon
) -> bool:
    """The plain computation: the free space at the robot's own radius, its components."""
    union = shapely.union_all(obstacles) if obstacles else shapely.GeometryCollection()
    parts = list(shapely.get_parts(free_space(ws, union, radius)))
    p = shapely.Point(start)
    comp = next((g for g in parts if g.distance(p) <= 1e-9), None)
    return comp is not None and comp.intersects(goal)


@st.composite
def scenes(draw):
    n_obs = draw(st.integers(0, 12))
    obstacles = []
    for _ in range(n_obs):
        x, y = draw(st.floats(0.5, 8.0)), draw(st.floats(0.5, 8.0))
        w, h = draw(st.floats(0.1, 3.0)), draw(st.floats(0.1, 3.0))
        if draw(st.booleans()):
            obstacles.append(shapely.box(x, y, min(x + w, 9.5), min(y + h, 9.5)))
        else:  # a jagged comb: more than HULL_VERTICES vertices, concave
            teeth = HULL_VERTICES // 2 + 2
            xs = np.linspace(x, min(x + w, 9.5), teeth)
            top = [(float(a), y + h if k % 2 else y + 0.1) for k, a in enumerate(xs)]
            obstacles.append(shapely.Polygon([(xs[0], y), (xs[-1], y), *top[::-1]]))
    robots = []
    for _ in range(draw(st.integers(1, 6))):
        r = draw(st.floats(0.05, 0.6))
        sx, sy = draw(st.floats(r, 10 - r)), draw(st.floats(r, 10 - r))
        gx, gy = draw(st.floats(0.0, 9.0)), draw(st.floats(0.0, 9.0))
        robots.append((r, (sx, sy), shapely.box(gx, gy, gx + 1.0, gy + 1.0)))
    return obstacles, robots


@settings(max_examples=30, deadline=None)
@given(scenes())
def test_reachability_is_what_the_plain_free_space_says(scene):
    """Classes, hulls and the slack argument change the cost, not the answer."""
    obstacles, robots = scene
    ws = shapely.box(0, 0, 10, 10)
    union = shapely.union_all(obstacles) if obstacles else shapely.GeometryCollection()
    robots = [(r, p, g) for r, p, g in robots if union.distance(shapely.Point(p)) > r + 1e-6]
    if not robots:
        return
    radii = np.array([r for r, _, _ in robots])
    starts = np.array([p for _, p, _ in robots])
    goals = [g for _, _, g in robots]
    for i in range(len(robots)):  # one robot at a time: the first unreachable is that one
        got = unreachable_goal(ws, obstacles, starts[i : i + 1], radii[i : i + 1], goals[i : i + 1])
        want = _reachable_oracle(ws, obstacles, tuple(starts[i]), radii[i], goals[i])
        assert (got is None) == want
    counter = WorkCounter(10**9)
    first = unreachable_goal(ws, obstacles, starts, radii, goals, counter)
    oracle = [_reachable_oracle(ws, obstacles, tuple(p), r, g) for r, p, g in robots]
    assert first == next((k for k, ok in enumerate(oracle) if not ok), None)
    assert counter.fast <= len({math.floor(8 * math.log2(r)) for r in radii})
