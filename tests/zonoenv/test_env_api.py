"""PettingZoo's own API tests on every shipped scenario, and the constructor contract."""

from __future__ import annotations

import functools
import types
import warnings

import numpy as np
import pytest
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, render_test

import zonoenv
import zonoenv.aec
from zonoenv.scenario import available

from .env_helpers import env_module

SCENARIOS = available()


@pytest.fixture(autouse=True)
def _no_warnings_from_the_env():
    """PettingZoo's tests report problems as warnings: make the env's own ones errors."""
    with warnings.catch_warnings():
        warnings.filterwarnings("error", module="zonoenv")
        # PettingZoo's API tests probe reset with options={"options": 1}: the env names
        # the key in a warning (tests/zonoenv/test_env_layouts.py), which is right here
        warnings.filterwarnings("ignore", message=r".*\['options'\] are not options of this env")
        yield


def test_every_shipped_scenario_is_tested():
    assert {"paper", "scots_vehicle", "corridor_swap", "crossing", "circle_swap", "random"} <= set(
        SCENARIOS
    )


def _flag(w: warnings.WarningMessage) -> bool:
    """A warning PettingZoo's test raised itself (not the env's answer to its options probe)."""
    return "are not options of this env" not in str(w.message)


@pytest.mark.parametrize("name", SCENARIOS)
def test_parallel_api(name, recwarn):
    env = zonoenv.parallel_env(name)
    parallel_api_test(env, num_cycles=300)
    # PettingZoo flags soft violations with warnings (dead agents given data, ...).
    assert not [w for w in recwarn if "pettingzoo" in str(w.filename) and _flag(w)], [
        str(w.message) for w in recwarn
    ]


@pytest.mark.parametrize("name", SCENARIOS)
def test_aec_api(name):
    api_test(zonoenv.env(name), num_cycles=60)


@pytest.mark.parametrize("name", SCENARIOS)
def test_max_cycles(name):
    # PettingZoo's test assumes agents live 4 random steps; in scots_vehicle the robot
    # starts 0.3 m from a wall, so collisions only get reported here.
    mod = types.SimpleNamespace(
        parallel_env=functools.partial(zonoenv.parallel_env, name, terminate_on_collision=False),
        env=functools.partial(zonoenv.env, name, terminate_on_collision=False),
    )
    max_cycles_test(mod)


def test_max_cycles_on_the_package_itself():
    """``zonoenv`` has the ``parallel_env`` / ``env`` pair PettingZoo's test expects."""
    max_cycles_test(zonoenv)


@pytest.mark.parametrize("name", SCENARIOS)
def test_render(name):
    render_test(functools.partial(zonoenv.env, name))


def test_spaces_are_built_once_and_finite():
    env = zonoenv.parallel_env("paper", n_lidar=8, k_neighbors=2)
    for a in env.possible_agents:
        assert env.observation_space(a) is env.observation_space(a)
        assert env.action_space(a) is env.action_space(a)
        obs_space = env.observation_space(a)
        assert obs_space.dtype == np.float32
        assert obs_space.shape == (5 + 4 * 2 + 8,)
        assert np.all(np.isfinite(obs_space.low)) and np.all(np.isfinite(obs_space.high))
        act = env.action_space(a)
        assert act.dtype == np.float32
        np.testing.assert_array_equal(act.low, [0.0, -1.5])
        np.testing.assert_array_equal(act.high, [1.0, 1.5])
    assert env.state_space.shape == (8 * 3,)


def test_agents_in_scenario_order():
    env = zonoenv.parallel_env("crossing")
    env.reset(seed=0)
    assert env.possible_agents == [f"robot_{i}" for i in range(env.scenario.n_robots)]
    assert env.agents == env.possible_agents
    np.testing.assert_array_equal(env.poses[:, :2], [r.start[:2] for r in env.scenario.robots])


def test_scenario_by_name_path_and_object(tmp_path):
    from zonoenv.scenario import dump, load

    s = load("paper")
    path = dump(s, tmp_path / "mine.toml")
    for arg in ("paper", str(path), path, s):
        env = zonoenv.parallel_env(arg)
        assert env.scenario == s
    assert zonoenv.parallel_env("circle_swap:n=3").scenario.n_robots == 3


def test_metadata():
    env = zonoenv.parallel_env()
    md = env.metadata
    assert md["render_modes"] == ["human", "rgb_array"]
    assert md["is_parallelizable"] is True
    assert md["name"] == "zonoenv_v0"
    assert md["render_fps"] == pytest.approx(1 / env.scenario.tau)


def test_unknown_option_is_named():
    with pytest.raises(TypeError, match="lidar_rays"):
        zonoenv.parallel_env("paper", lidar_rays=8)
    with pytest.raises(TypeError, match="bogus"):
        zonoenv.env("paper", bogus=1)


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("max_cycles", 0),
        ("max_cycles", 2.5),
        ("clip_actions", "yes"),
        ("terminate_on_collision", 1),
        ("n_lidar", -1),
        ("lidar_range", 0.0),
        ("lidar_range", float("inf")),
        ("k_neighbors", 1.5),
        ("goal_reward", float("nan")),
        ("start_noise", -0.1),
        ("start_noise", [0.1, 0.1]),
        ("start_time_jitter", -1.0),
    ],
)
def test_bad_option_values_are_named(option, value):
    with pytest.raises(ValueError, match=option):
        zonoenv.parallel_env("paper", **{option: value})


def test_bad_render_mode():
    with pytest.raises(ValueError, match="render_mode"):
        zonoenv.parallel_env("paper", render_mode="ansi")


def test_env_name_is_the_factory():
    """``zonoenv.env`` is the AEC factory (import orders: test_env_hostile.py)."""
    aec = zonoenv.env("paper")
    assert aec.possible_agents == ["robot_0", "robot_1", "robot_2"]
    assert zonoenv.env is zonoenv.aec.env
    assert isinstance(aec.env, zonoenv.aec.ZonoAECEnv)
    assert env_module.ZonoEnv is zonoenv.ZonoEnv


def test_state_is_in_state_space():
    env = zonoenv.parallel_env("paper")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(30):
        if not env.agents:
            break
        st = env.state()
        assert env.state_space.contains(st)
        env.step({a: env.action_space(a).sample() for a in env.agents})
    st = env.state().reshape(3, 8)
    np.testing.assert_allclose(st[:, :3], env.poses, rtol=1e-6, atol=1e-5)
    del rng
