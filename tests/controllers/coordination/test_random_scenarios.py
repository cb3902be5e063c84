"""Never a collision: the online controller over random scenarios (hypothesis).

Robots that do not arrive must be reported (deadlocked, timed out or not
realisable), never crash the run.
"""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import zonoenv
from controllers import AbstractionController, run_episode
from controllers.abstraction.store import ControllerCache

OUTCOMES = {"reached", "deadlocked", "timeout", "unrealisable"}


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return ControllerCache(tmp_path_factory.mktemp("random"))


@pytest.mark.slow
@settings(
    max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    seed=st.integers(0, 100_000),
    n_robots=st.integers(2, 5),
    n_obstacles=st.integers(0, 5),
)
def test_no_collision_on_random_scenarios(seed, n_robots, n_obstacles, cache):
    scenario = zonoenv.random_scenario(n_robots, n_obstacles, size=8.0, seed=seed)
    env = zonoenv.parallel_env(scenario, start_noise=(0.02, 0.02, 0.05), start_time_jitter=1.0)
    policy = AbstractionController(cache=cache, progress=False)
    rec = run_episode(env, policy, seed=seed)
    assert rec["collisions"] == [], rec["collisions"][:3]
    outcomes = policy.outcomes(rec["final"])
    assert set(outcomes) == set(env.possible_agents)
    assert set(outcomes.values()) <= OUTCOMES
    assert "collided" not in outcomes.values()


def test_random_scenario_smoke(cache):
    """One small case in the default run, so the property is exercised on every run."""
    scenario = zonoenv.random_scenario(3, 3, size=8.0, seed=11)
    policy = AbstractionController(cache=cache, progress=False)
    rec = run_episode(zonoenv.parallel_env(scenario), policy, seed=0)
    assert rec["collisions"] == []
    assert set(policy.outcomes(rec["final"]).values()) <= OUTCOMES


@pytest.mark.slow
@pytest.mark.parametrize("seed", [585775147, 1612216367])
def test_regression_layouts_that_once_crashed(seed, cache):
    """585775147: a GEOS overlay failure in the route graph's opening; 1612216367: an
    off-plan robot with nobody near searched without a constraint object."""
    scenario = zonoenv.random_scenario(10, seed=seed)
    env = zonoenv.parallel_env(scenario, start_noise=(0.02, 0.02, 0.02), start_time_jitter=0.5)
    policy = AbstractionController(cache=cache, progress=False)
    rec = run_episode(env, policy, seed=seed)
    assert rec["collisions"] == []
    assert set(policy.outcomes(rec["final"]).values()) <= OUTCOMES
