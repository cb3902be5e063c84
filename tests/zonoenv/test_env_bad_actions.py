"""Bad actions to the env: each raises, names the agent and the value, and changes nothing."""

from __future__ import annotations

import math

import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence

import zonoenv
from zonoenv.errors import ActionError, EnvStateError

from .env_helpers import box_scenario

# numerical trouble (overflow, division by zero, invalid values) is a bug here
pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")

ZERO = np.zeros(2, dtype=np.float32)


# ----------------------------------------------------------------------------- bad input


def _twins(**opts):
    a, b = zonoenv.parallel_env("paper", **opts), zonoenv.parallel_env("paper", **opts)
    a.reset(seed=0)
    b.reset(seed=0)
    go = np.array([0.5, 0.2], dtype=np.float32)
    for _ in range(8):  # robot_1 is active now, robot_2 is not
        a.step(dict.fromkeys(a.agents, go))
        b.step(dict.fromkeys(b.agents, go))
    return a, b


def _good(env):
    return {ag: np.array([0.4, -0.3], dtype=np.float32) for ag in env.agents}


BAD = {
    "nan": lambda g: {**g, "robot_1": np.array([np.nan, 0.0])},
    "inf": lambda g: {**g, "robot_0": np.array([0.5, np.inf])},
    "neg_inf_list": lambda g: {**g, "robot_0": [0.5, -math.inf]},
    "shape3": lambda g: {**g, "robot_0": np.zeros(3)},
    "shape12": lambda g: {**g, "robot_0": np.zeros((1, 2))},
    "scalar": lambda g: {**g, "robot_0": 0.5},
    "list3": lambda g: {**g, "robot_0": [0.1, 0.2, 0.3]},
    "string": lambda g: {**g, "robot_0": ["0.5", 0.0]},
    "bool": lambda g: {**g, "robot_0": np.array([True, False])},
    "v_high": lambda g: {**g, "robot_2": np.array([1.5, 0.0])},
    "v_low": lambda g: {**g, "robot_0": np.array([-0.1, 0.0])},
    "omega": lambda g: {**g, "robot_1": np.array([0.5, -1.6])},
    "unknown": lambda g: {**g, "robot_9": np.array([0.5, 0.0])},
    "missing": lambda g: {k: v for k, v in g.items() if k != "robot_2"},
    "not_a_dict": lambda g: list(g.values()),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_actions_raise_and_leave_the_env_unchanged(case):
    env, twin = _twins()
    before = (env.poses.copy(), env.step_count, list(env.agents), env.state().copy())
    with pytest.raises(ActionError) as err:
        env.step(BAD[case](_good(env)))
    msg = str(err.value)
    if case in ("nan", "omega"):
        assert "robot_1" in msg
    if case in ("v_high",):
        assert "robot_2" in msg and "1.5" in msg and "v" in msg
    if case == "unknown":
        assert "robot_9" in msg
    if case == "missing":
        assert "robot_2" in msg
    after = (env.poses.copy(), env.step_count, list(env.agents), env.state().copy())
    assert data_equivalence(before, after)
    # and the future is the same as for an env that never saw the bad call
    assert data_equivalence(env.step(_good(env)), twin.step(_good(twin)))


def test_action_for_a_finished_agent_is_an_error():
    s = box_scenario(
        [
            {"start": (0.3, 5.0, math.pi), "goal": (8, 9, 8, 9)},
            {"start": (5.0, 5.0, 0.0), "goal": (8, 9, 1, 2)},
        ]
    )
    env = zonoenv.parallel_env(s)
    env.reset(seed=0)
    env.step({"robot_0": np.array([1.0, 0.0]), "robot_1": ZERO})  # robot_0 hits the wall
    assert env.agents == ["robot_1"]
    with pytest.raises(ActionError, match=r"robot_0.*finished"):
        env.step({"robot_0": ZERO, "robot_1": ZERO})


def test_step_before_reset():
    env = zonoenv.parallel_env("paper")
    with pytest.raises(EnvStateError, match="reset"):
        env.step({"robot_0": ZERO})
    with pytest.raises(EnvStateError):
        _ = env.poses


def test_float64_lists_tuples_and_bound_values_are_accepted():
    env, twin = _twins()
    acts = {
        "robot_0": [0.4, -0.3],
        "robot_1": (0.4, -0.3),
        "robot_2": np.array([0.4, -0.3], dtype=np.float64),
    }
    ref = {a: np.array([0.4, -0.3]) for a in twin.agents}
    assert data_equivalence(env.step(acts), twin.step(ref))
    highs = {a: env.action_space(a).high for a in env.agents}
    lows = {a: env.action_space(a).low for a in env.agents}
    env.step(highs)
    env.step(lows)


def test_clip_actions_clips_and_reports():
    env, twin = _twins(clip_actions=True)
    _, _, _, _, infos = env.step({**_good(env), "robot_1": np.array([3.0, -2.0])})
    assert infos["robot_1"]["clipped"] and not infos["robot_0"]["clipped"]
    twin.step({**_good(twin), "robot_1": np.array([1.0, -1.5])})
    np.testing.assert_array_equal(env.poses, twin.poses)
    with pytest.raises(ActionError):
        env.step({**_good(env), "robot_1": np.array([np.nan, 0.0])})
