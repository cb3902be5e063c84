"""Issue 23's scenario cases: generator parameters over their limits, an overflowing
``state_eta``, goals too small to reach. Each is one typed ScenarioError naming the field,
before anything of the asked size exists."""

from __future__ import annotations

import time
import tracemalloc

import pytest

from zonoenv import limits
from zonoenv.errors import ScenarioError
from zonoenv.scenario import SCENARIO_DIR, load, loads

PAPER = (SCENARIO_DIR / "paper.toml").read_text()
SMALL = 50 * 2**20  # [B] traced peak allowed while refusing


def _sub(old: str, new: str) -> str:
    assert old in PAPER, old
    return PAPER.replace(old, new, 1)


@pytest.mark.parametrize(
    ("name", "field", "limit"),
    [
        ("random:size=1e300", "random_scenario.size", "max_generated_size"),  # GEOSException
        ("random:n_obstacles=1000000", "random_scenario.n_obstacles", "max_generated_obstacles"),
        ("random:n_robots=10000", "random_scenario.n_robots", "max_generated_robots"),
        ("packed:n_robots=9999", "packed.n_robots", "max_generated_robots"),  # a 763 MiB matrix
        ("staggered:n_robots=9999", "staggered.n_robots", "max_generated_robots"),
        ("doorways:size=1e300", "doorways.size", "max_generated_size"),
        ("circle_swap:n=100000", "circle_swap.n", "max_generated_robots"),
    ],
)
def test_generator_parameters_over_their_limit_are_refused_at_once(name, field, limit):
    tracemalloc.start()
    t0 = time.process_time()
    try:
        with pytest.raises(ScenarioError) as info:
            load(name)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert info.value.field == field and limit in str(info.value)
    assert peak < SMALL
    assert time.process_time() - t0 < 10.0  # a guard: 10,000 robots did not answer in 60 s


def test_generators_at_their_limits_answer():
    """At the limits a generator answers (a scenario or a ScenarioError) in seconds."""
    lim = limits.current()
    n = lim.max_generated_robots
    t0 = time.process_time()
    assert load("random", n_robots=n, n_obstacles=10, size=200.0).n_robots == n
    assert load("packed", n_robots=n).n_robots == n
    assert time.process_time() - t0 < 60.0  # a guard (a few seconds on a loaded machine)


def test_generator_limits_can_be_raised():
    with limits.override(max_generated_robots=300), pytest.raises(ScenarioError) as info:
        load("random:n_robots=301")
    assert "<= 300" in str(info.value)
    with limits.override(max_generated_robots=300):
        assert load("random:n_robots=250,size=200").n_robots == 250


@pytest.mark.parametrize(
    "eta", ["[0.05, 5e-324, 0.05]", "[5e-324, 0.05, 0.05]", "[0.05, 0.05, 5e-324]"]
)
def test_a_subnormal_state_eta_is_a_scenario_error_not_an_overflow(eta):
    """``math.ceil(inf)`` raised OverflowError in the grid-cell count."""
    with pytest.raises(ScenarioError) as info:
        loads(_sub("state_eta = [0.05, 0.05, 0.05]", f"state_eta = {eta}"))
    assert info.value.field == "abstraction.state_eta"


@pytest.mark.parametrize(
    "goal",
    [
        "{ box = [14.0, 14.0000001, 8.0, 8.0000001] }",  # 1e-14 m^2
        "{ box = [14.0, 15.0, 8.0, 8.000001] }",  # 1 m long, 1 um wide
        "{ polygon = [[14.0, 8.0], [15.0, 8.0], [14.5, 8.000001]] }",  # a sliver
    ],
)
def test_a_goal_too_small_to_reach_is_refused(goal):
    with pytest.raises(ScenarioError, match="too small") as info:
        loads(_sub("goal = { box = [14.0, 15.0, 8.0, 9.0] }", f"goal = {goal}"))
    assert info.value.field == "robots[0].goal"


def test_a_goal_of_the_least_size_is_accepted():
    """The least goal holds a disk of 1 % of the robot's radius (1 mm for 0.1 m)."""
    s = loads(
        _sub(
            "goal = { box = [14.0, 15.0, 8.0, 9.0] }", "goal = { box = [14.0, 14.002, 8.0, 8.002] }"
        )
    )
    assert s.robots[0].goal.coords == (14.0, 14.002, 8.0, 8.002)
