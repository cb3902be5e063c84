"""Scenario generators: circle_swap and random_scenario."""

from __future__ import annotations

import json
import math
import re
import time
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Point

from zonoenv.errors import ScenarioError
from zonoenv.scenario import Scenario, dumps, load
from zonoenv.scenarios import circle_swap, random_scenario

TOL = 1e-4  # [m] coordinates are written with 4 decimals

# --------------------------------------------------------------------------- random_scenario


def assert_random_layout(s: Scenario, clearance: float = 0.45, goal_size: float = 0.8) -> None:
    """What random_scenario promises, checked from the scenario alone."""
    assert isinstance(s, Scenario)  # built, hence validated
    starts = np.array([r.start[:2] for r in s.robots])
    # Starts at least 1 m apart.
    if len(starts) > 1:
        d = np.linalg.norm(starts[:, None] - starts[None], axis=2)
        assert d[np.triu_indices(len(starts), 1)].min() >= 1.0 - TOL
    goals = [r.goal.polygon for r in s.robots]
    # Goals disjoint from each other and from every start disk.
    tree = shapely.STRtree(goals)
    pairs = tree.query(goals, predicate="intersects")
    assert (pairs[0] == pairs[1]).all(), "two goals intersect"
    disks = shapely.buffer(shapely.points(starts), s.robots[0].radius)
    assert len(tree.query(disks, predicate="intersects")[0]) == 0, "a goal meets a start"
    # Goals are squares of the stated size.
    for g in goals:
        x0, y0, x1, y1 = g.bounds
        assert (x1 - x0, y1 - y0) == pytest.approx((goal_size, goal_size), abs=2 * TOL)
    # Starts and whole goals at the clearance from obstacles and walls.
    inner = s.workspace.buffer(-clearance + TOL, join_style="mitre")
    assert shapely.covers(inner, shapely.points(starts)).all()
    assert all(inner.covers(g) for g in goals)
    if s.obstacles:
        union = s.obstacle_union
        assert shapely.distance(union, shapely.points(starts)).min() >= clearance - TOL
        assert min(union.distance(g) for g in goals) >= clearance - TOL


@settings(max_examples=40)
@given(
    n_robots=st.integers(1, 30),
    n_obstacles=st.integers(0, 15),
    seed=st.integers(0, 2**32 - 1),
    extra=st.none() | st.floats(0, 10),
)
def test_random_scenarios_are_always_valid(n_robots, n_obstacles, seed, extra):
    size = None if extra is None else round(max(10.0, 4 * math.sqrt(n_robots)) + extra, 2)
    s = random_scenario(n_robots, n_obstacles, size, seed)
    assert s.n_robots == n_robots and len(s.obstacles) == n_obstacles
    if size is not None:
        assert s.bounds == ((0.0, size), (0.0, size))
    assert_random_layout(s)


random_arguments = {
    "n_robots": st.integers(1, 30),
    "n_obstacles": st.integers(0, 15),
    "size": st.floats(4, 40),
    "seed": st.integers(0, 2**16),
    "clearance": st.floats(0.1, 1.0),
    "goal_size": st.floats(0.2, 1.5),
}


def valid_or_says_it_cannot(**kwargs) -> None:
    """Crowded arguments may not fit; then a ValueError says so, never an invalid scenario."""
    try:
        s = random_scenario(**kwargs)
    except ScenarioError:  # pragma: no cover - the failure these tests are for
        raise
    except ValueError as err:
        assert "could not place" in str(err) and "size" in str(err)
        return
    assert_random_layout(s, kwargs["clearance"], kwargs["goal_size"])


@settings(max_examples=8)
@given(**random_arguments)
def test_any_arguments_give_a_valid_scenario_or_say_it_cannot(**kwargs):
    valid_or_says_it_cannot(**kwargs)


@pytest.mark.slow
@settings(max_examples=200)
@given(**random_arguments)
def test_any_arguments_give_a_valid_scenario_or_say_it_cannot_many(**kwargs):
    valid_or_says_it_cannot(**kwargs)


def test_random_scenarios_are_deterministic():
    for args in [(10, 8, None, 7), (3, 0, 6.0, 0), (25, 15, None, 12345)]:
        a, b = random_scenario(*args), random_scenario(*args)
        assert a == b and dumps(a) == dumps(b)
    assert random_scenario(10, 8, seed=1) != random_scenario(10, 8, seed=2)
    assert load("random:n_robots=10,n_obstacles=8,seed=7") == random_scenario(10, 8, None, 7)


@pytest.mark.parametrize("n_robots, n_obstacles", [(50, 10), (100, 20)])
def test_fleet_scale_scenarios_generate_in_seconds(n_robots, n_obstacles):
    t0 = time.perf_counter()
    s = random_scenario(n_robots, n_obstacles, seed=3)
    elapsed = time.perf_counter() - t0
    assert s.n_robots == n_robots
    assert elapsed < 5.0, f"{elapsed:.1f} s"
    assert_random_layout(s)


def test_concave_obstacles_appear():
    kinds = {"box": 0, "convex polygon": 0, "concave polygon": 0}
    for seed in range(5):
        for o in random_scenario(5, 15, seed=seed).obstacles:
            if o.kind == "box":
                kinds["box"] += 1
            elif o.polygon.convex_hull.area > o.polygon.area + 1e-9:
                kinds["concave polygon"] += 1
            else:
                kinds["convex polygon"] += 1
    assert all(kinds.values()), kinds


def test_default_size_grows_with_the_fleet():
    assert random_scenario(4, 0).bounds[0] == (0.0, 10.0)
    assert random_scenario(100, 0).bounds[0] == (0.0, 40.0)


def test_too_many_robots_for_the_size_is_a_value_error_that_says_so():
    with pytest.raises(ValueError, match="could not place 40 robots") as info:
        random_scenario(40, 0, size=5.0)
    assert not isinstance(info.value, ScenarioError)


@pytest.mark.parametrize(
    "kwargs, argument",
    [
        ({"n_robots": 0}, "n_robots"),
        ({"n_robots": -3}, "n_robots"),
        ({"n_robots": 2.0}, "n_robots"),
        ({"n_robots": True}, "n_robots"),
        ({"n_robots": "5"}, "n_robots"),
        ({"n_obstacles": -1}, "n_obstacles"),
        ({"n_obstacles": 1.5}, "n_obstacles"),
        ({"size": 3.9}, "size"),
        ({"size": float("nan")}, "size"),
        ({"size": float("inf")}, "size"),
        ({"size": "big"}, "size"),
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
        ({"seed": None}, "seed"),
        ({"clearance": 0.05}, "clearance"),
        ({"clearance": float("nan")}, "clearance"),
        ({"goal_size": 0.0}, "goal_size"),
        ({"goal_size": -1.0}, "goal_size"),
    ],
)
def test_random_scenario_rejects_bad_arguments_by_name(kwargs, argument):
    with pytest.raises(ValueError) as info:
        random_scenario(**kwargs)
    assert not isinstance(info.value, ScenarioError)
    assert re.match(rf"random_scenario: {argument} must be .*, got ", str(info.value))


def test_numpy_integers_are_accepted():
    assert random_scenario(np.int64(3), np.int32(2), seed=np.uint8(4)) == random_scenario(
        3, 2, seed=4
    )


# --------------------------------------------------------------------------- circle_swap


@pytest.mark.parametrize("n", range(2, 17))
def test_circle_swap_goals_are_the_antipodes(n):
    s = circle_swap(n)
    assert s.n_robots == n and s.obstacles == ()
    (x0, x1), (y0, y1) = s.bounds
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    radii = [math.hypot(r.start[0] - cx, r.start[1] - cy) for r in s.robots]
    assert radii == pytest.approx([4.0] * n, abs=1e-5)
    angles = sorted(math.atan2(r.start[1] - cy, r.start[0] - cx) % (2 * math.pi) for r in s.robots)
    assert np.diff(angles) == pytest.approx([2 * math.pi / n] * (n - 1), abs=1e-5)  # evenly
    for r in s.robots:
        g = r.goal.polygon
        assert g.centroid.x == pytest.approx(2 * cx - r.start[0], abs=1e-5)
        assert g.centroid.y == pytest.approx(2 * cy - r.start[1], abs=1e-5)
        assert g.area == pytest.approx(0.6**2, abs=1e-5)
        # Each robot starts facing the centre.
        heading = math.atan2(cy - r.start[1], cx - r.start[0])
        assert math.cos(r.start[2] - heading) == pytest.approx(1.0, abs=1e-9)
    assert load(f"circle_swap:n={n}") == s == load("circle_swap", n=n)


def test_circle_swap_parameters():
    s = circle_swap(6, radius=2.0, goal_size=1.0, sensing_radius=0.5, max_time=30.0)
    assert s.bounds == ((0.0, 7.0), (0.0, 7.0))
    assert (s.sensing_radius, s.max_time) == (0.5, 30.0)
    assert s.robots[0].goal.polygon.area == pytest.approx(1.0)


def test_circle_swap_says_how_many_robots_fit():
    with pytest.raises(ValueError) as info:
        circle_swap(200)  # (within max_generated_robots: the fit message)
    n_max = int(re.search(r"at most (\d+)", str(info.value)).group(1))
    circle_swap(n_max)  # the stated maximum is valid
    with pytest.raises(ValueError, match="n must be at most"):
        circle_swap(n_max + 1)


@pytest.mark.parametrize(
    "kwargs, argument",
    [
        ({"n": 1}, "n"),
        ({"n": 0}, "n"),
        ({"n": 2.5}, "n"),
        ({"n": True}, "n"),
        ({"radius": 0.0}, "radius"),
        ({"radius": float("nan")}, "radius"),
        ({"radius": float("inf")}, "radius"),
        ({"radius": 0.05}, "radius"),
        ({"goal_size": 0.0}, "goal_size"),
        ({"goal_size": 3.5}, "goal_size"),
        ({"sensing_radius": -1.0}, "sensing_radius"),
        ({"max_time": 0.0}, "max_time"),
    ],
)
def test_circle_swap_rejects_bad_arguments_by_name(kwargs, argument):
    with pytest.raises(ValueError) as info:
        circle_swap(**kwargs)
    assert not isinstance(info.value, ScenarioError)
    assert re.match(rf"circle_swap: {argument} must be .*, got ", str(info.value))


def test_generators_load_by_name_and_fail_as_scenario_errors():
    assert load("random:n_robots=5,seed=3") == random_scenario(5, seed=3)
    for bad in ("circle_swap:n=1", "random:n_robots=0", "random:seed=-2", "random:colour=3"):
        with pytest.raises(ScenarioError) as info:
            load(bad)
        assert info.value.field == "<params>"


def test_start_headings_point_somewhere_sensible():
    s = random_scenario(20, 5, seed=9)
    assert all(-math.pi <= r.start[2] <= math.pi for r in s.robots)
    assert all(Point(r.start[:2]).within(s.workspace) for r in s.robots)


FINGERPRINTS = Path(__file__).with_name("random_scenario_fingerprints.json")
N_PINNED_FAILURES = 23  # argument sets of the pins that cannot be placed (a ValueError)


def _fingerprint(kwargs: dict) -> str:
    """The scenario's fingerprint (a sha256 of its whole content), or its ValueError."""
    try:
        s = random_scenario(**kwargs)
    except ValueError as e:
        return f"ValueError: {e}"
    return s.fingerprint()


def test_random_scenarios_are_the_pinned_ones():
    """202 argument sets (the vector env's seeds, many sizes, failures) against stored hashes.

    The layouts were pinned with the grid generator of issue 21 (the generator before it
    drew other starts and goals; its pins were replaced then). A change that moves them
    moves every layout trained on and benchmarked: regenerate only on purpose, saying why.
    """
    rows = json.loads(FINGERPRINTS.read_text(encoding="utf-8"))
    n_fail = sum(r["sha256"].startswith("ValueError") for r in rows)
    assert len(rows) == 202 and n_fail == N_PINNED_FAILURES
    bad = [r["args"] for r in rows if _fingerprint(r["args"]) != r["sha256"]]
    assert not bad, f"{len(bad)} layouts changed, e.g. {bad[:3]}"


def regenerate_fingerprints() -> None:  # pragma: no cover - run by hand, on purpose
    """Rewrite the pins with the current generator (the same 202 argument sets)."""
    rows = json.loads(FINGERPRINTS.read_text(encoding="utf-8"))
    for r in rows:
        r["sha256"] = _fingerprint(r["args"])
    FINGERPRINTS.write_text(json.dumps(rows, indent=1) + "\n", encoding="utf-8")
    print(sum(r["sha256"].startswith("ValueError") for r in rows), "failures")


if __name__ == "__main__":  # pragma: no cover
    regenerate_fingerprints()
