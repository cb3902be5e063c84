"""Env and vector-env options: bounded by zonoenv.limits and checked before allocating;
seeds and agent names: one typed error each (issue 23)."""

from __future__ import annotations

import time
import tracemalloc

import numpy as np
import pytest

import zonoenv
from zonoenv import limits
from zonoenv.errors import OptionError, SeedError, UnknownAgentError, ZonoEnvError


class _Peak:
    """Peak traced allocation [bytes] and the seconds of the block."""

    def __enter__(self) -> _Peak:
        tracemalloc.start()
        self.t0 = time.perf_counter()
        return self

    def __exit__(self, *exc: object) -> None:
        self.seconds = time.perf_counter() - self.t0
        self.bytes = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: zonoenv.parallel_env(n_lidar=10**9), "n_lidar must be <= 1024.*max_lidar"),
        (lambda: zonoenv.parallel_env(k_neighbors=10**8), "k_neighbors must be <= 256"),
        (lambda: zonoenv.vector_env(k_neighbors=10**8), "k_neighbors must be <= 256"),
        (lambda: zonoenv.vector_env(n_lidar=10**9), "n_lidar"),
        (lambda: zonoenv.vector_env(max_robots=10**5), "max_robots must be <= 10000"),
        (lambda: zonoenv.vector_env(max_robots="x"), "max_robots must be an integer >= 1"),
        (lambda: zonoenv.vector_env(max_robots=4.7), r"max_robots must be an integer.*4\.7"),
        (lambda: zonoenv.vector_env(max_robots=0), "max_robots must be an integer >= 1"),
        (lambda: zonoenv.vector_env(num_envs=10**6), "num_envs must be <= 65536.*max_envs"),
        (lambda: zonoenv.vector_env(num_envs=2.0), "num_envs must be an integer"),
        (
            lambda: zonoenv.vector_env(num_envs=64, max_robots=2_000),
            "pairwise arrays.*max_env_bytes",
        ),
        (
            lambda: zonoenv.parallel_env("depot", task_obs_states=10**9),
            "task_obs_states must be <= 4096.*max_task_states",
        ),
        (
            lambda: zonoenv.parallel_env(start_time_jitter=1e308),
            "start_time_jitter must be <= the scenario's max_time",
        ),
    ],
)
def test_options_over_their_limit_are_refused_before_allocating(make, match):
    with _Peak() as peak, pytest.raises(OptionError, match=match) as info:
        make()
    assert isinstance(info.value, ZonoEnvError) and isinstance(info.value, ValueError)
    assert peak.bytes < 50e6  # the old code asked for GBs (22 GB for n_lidar=10**9)
    assert peak.seconds < 30.0  # a guard; num_envs=10**6 ran 43 s before its MemoryError


def test_a_max_robots_inside_the_limits_still_works():
    env = zonoenv.vector_env(num_envs=2, max_robots=5)
    obs, _ = env.reset(seed=0)
    assert obs.shape[:2] == (2, 5)


def test_option_limits_can_be_raised():
    with limits.override(max_lidar=2048):
        env = zonoenv.parallel_env(n_lidar=2000)
    assert env.n_lidar == 2000


@pytest.mark.parametrize("seed", [-1, 1.5, 3.0, True, "3", [3]])
def test_bad_seeds_are_one_typed_error(seed):
    env = zonoenv.parallel_env()
    with pytest.raises(SeedError, match="seed must be None or an integer >= 0"):
        env.reset(seed=seed)
    venv = zonoenv.vector_env(num_envs=2)
    with pytest.raises(SeedError):
        venv.reset(seed=seed if not isinstance(seed, list) else [seed, 0])


def test_numpy_integer_seeds_are_seeds():
    """A numpy integer is an integer: np.int64(3) seeds exactly as 3 does."""
    runs = []
    for seed in (3, np.int64(3), np.uint8(3)):
        env = zonoenv.parallel_env(start_noise=0.05, start_time_jitter=1.0)
        env.reset(seed=seed)
        runs.append((env.poses.copy(), env.start_times))
    for poses, times in runs[1:]:
        np.testing.assert_array_equal(poses, runs[0][0])
        np.testing.assert_array_equal(times, runs[0][1])
    venv = zonoenv.vector_env(num_envs=2, start_noise=0.05)
    a, _ = venv.reset(seed=np.int64(5))
    b, _ = venv.reset(seed=5)
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("agent", ["robot_99", "robot_-1", None, 0, ["robot_0"]])
def test_spaces_of_an_unknown_agent_are_a_typed_error(agent):
    env = zonoenv.parallel_env()
    for space in (env.observation_space, env.action_space):
        with pytest.raises(UnknownAgentError, match="unknown agent") as info:
            space(agent)
        assert isinstance(info.value, KeyError)  # PettingZoo's envs raise KeyError here
        assert "robot_0 ... robot_2" in str(info.value)
    assert env.observation_space("robot_0") is env.observation_space("robot_0")
