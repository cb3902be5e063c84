"""The env under hostile use: the AEC form's per-agent checks, the name ``zonoenv.env``,
typed option errors, and array-only infos for tensor libraries."""

from __future__ import annotations

import subprocess
import sys
import types

import numpy as np
import pytest

import zonoenv
from zonoenv.errors import ActionError, OptionError, ZonoEnvError

from .env_helpers import box_scenario


def _cycle(aec, actions: dict) -> None:
    for a in list(aec.agents):
        assert aec.agent_selection == a
        aec.step(actions[a])


def test_aec_rejects_a_bad_action_at_its_own_step_and_allows_a_retry():
    aec, fresh = zonoenv.env("crossing"), zonoenv.env("crossing")
    aec.reset(seed=0)
    fresh.reset(seed=0)
    assert aec.agent_selection == "robot_0"
    poses = aec.unwrapped.poses.copy()
    for bad in (np.array([np.nan, 0.0]), [1.0], "go", np.array([5.0, 0.0])):
        with pytest.raises(ActionError, match="robot_0"):
            aec.step(bad)
        assert aec.agent_selection == "robot_0" and aec.unwrapped.step_count == 0
        np.testing.assert_array_equal(aec.unwrapped.poses, poses)
    good = {a: np.array([0.5, 0.2], dtype=np.float32) for a in aec.agents}
    _cycle(aec, good)
    _cycle(fresh, good)  # never saw the bad actions
    assert aec.unwrapped.step_count == 1
    np.testing.assert_array_equal(aec.unwrapped.poses, fresh.unwrapped.poses)
    for a in aec.agents:
        np.testing.assert_array_equal(aec.observe(a), fresh.observe(a))


def test_aec_rejects_a_bad_action_of_a_later_agent_without_losing_earlier_ones():
    aec = zonoenv.env("crossing")
    aec.reset(seed=1)
    first, second = aec.agents[0], aec.agents[1]
    aec.step(np.zeros(2, dtype=np.float32))
    assert aec.agent_selection == second
    with pytest.raises(ActionError, match=second):
        aec.step(np.array([0.0, np.inf]))
    assert aec.agent_selection == second and aec.unwrapped.step_count == 0
    for _ in aec.agents[1:]:
        aec.step(np.zeros(2, dtype=np.float32))
    assert aec.unwrapped.step_count == 1
    assert first in aec.agents


def test_aec_finished_agent_must_pass_none():
    s = box_scenario(
        [
            {"start": (1.0, 1.0, 0.0), "goal": (0.8, 1.5, 0.8, 1.2)},  # starts in its goal
            {"start": (5.0, 5.0, 0.0), "goal": (8.0, 9.0, 8.0, 9.0)},
        ]
    )
    aec = zonoenv.env(s)
    aec.reset(seed=0)
    aec.step(np.zeros(2, dtype=np.float32))
    aec.step(np.zeros(2, dtype=np.float32))
    assert aec.terminations["robot_0"] and aec.agent_selection == "robot_0"
    with pytest.raises(ActionError, match="must be None"):
        aec.step(np.zeros(2, dtype=np.float32))
    aec.step(None)
    assert aec.agent_selection == "robot_1"


_ORDERS = {
    "package first": "import zonoenv; f = zonoenv.env; import zonoenv.env",
    "submodule first": "import zonoenv.env",
    "from the old module": "from zonoenv.env import ZonoEnv, parallel_env; import zonoenv",
    "from the package": "from zonoenv import env; import zonoenv.env; assert env is zonoenv.env",
    "module of the env": "import zonoenv.environment; import zonoenv",
    "module of the AEC form": "import zonoenv.aec; import zonoenv",
}


@pytest.mark.parametrize("order", list(_ORDERS))
def test_zonoenv_env_is_the_factory_in_every_import_order(order):
    code = (
        _ORDERS[order]
        + "\nimport types, pydoc, zonoenv.aec as m"
        + "\nassert zonoenv.env is m.env, zonoenv.env"
        + "\nassert isinstance(zonoenv.env, types.FunctionType)"
        + "\ndoc = pydoc.render_doc(zonoenv.env)"
        + "\nassert 'function env in module' in doc.split(chr(10))[0], doc[:200]"
        + "\nassert 'AEC' in doc"
        + "\nassert zonoenv.env('crossing').possible_agents[0] == 'robot_0'"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr


def test_zonoenv_env_is_a_function_here_too():
    assert isinstance(zonoenv.env, types.FunctionType)
    assert "env" in dir(zonoenv) and "ZonoEnv" in dir(zonoenv)


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("max_cycles", 0),
        ("clip_actions", "yes"),
        ("lidar_range", float("inf")),
        ("start_noise", [0.1, 0.1]),
        ("array_infos", 1),
        ("render_mode", "ansi"),
    ],
)
def test_bad_option_values_are_typed(option, value):
    with pytest.raises(OptionError, match=option) as info:
        zonoenv.parallel_env("paper", **{option: value})
    assert isinstance(info.value, ZonoEnvError) and isinstance(info.value, ValueError)


def _collision_scenario():
    return box_scenario(
        [
            {"start": (1.0, 1.0, 0.0), "goal": (8.0, 9.0, 8.0, 9.0)},
            {"start": (1.5, 1.0, np.pi), "goal": (8.0, 9.0, 1.0, 2.0)},
            {"start": (0.2, 5.0, np.pi), "goal": (8.0, 9.0, 4.0, 5.0)},
            {"start": (5.0, 8.0, 0.0), "goal": (1.0, 2.0, 8.0, 9.0)},
        ],
        obstacles=[(4.0, 6.0, 4.0, 6.0)],
    )


def test_array_infos_have_fixed_shapes_and_agree_with_the_dict_form():
    torch = pytest.importorskip("torch")
    s = _collision_scenario()
    kw = {"terminate_on_collision": False, "max_cycles": 12}
    envs = [zonoenv.parallel_env(s, **kw), zonoenv.parallel_env(s, array_infos=True, **kw)]
    dict_infos = envs[0].reset(seed=3)[1]
    arr_infos = envs[1].reset(seed=3)[1]
    names = envs[0].possible_agents
    n = len(names)
    u = {a: np.array([1.0, 0.3]) for a in names}
    shapes = None
    seen_contact = {"robot": False, "boundary": False}
    for _ in range(12):
        for a in names:
            d, r = dict_infos[a], arr_infos[a]
            cur = {k: np.shape(v) for k, v in r.items()}
            shapes = shapes or cur
            assert cur == shapes  # the same keys and shapes for every agent and step
            assert r["neighbors"].shape == (n - 1,) and r["collisions"].shape == (n + 2,)
            for v in r.values():
                torch.as_tensor(v)  # what TorchRL's PettingZooWrapper does with each value
            np.testing.assert_array_equal(r["pose"], d["pose"])
            k = r["neighbor_count"]
            assert [names[j] for j in r["neighbors"][:k]] == list(d["neighbors"])
            assert (r["neighbors"][k:] == -1).all()
            np.testing.assert_array_equal(r["neighbor_poses"][:k], d["neighbor_poses"])
            np.testing.assert_array_equal(r["neighbor_finished"][:k], d["neighbor_finished"])
            first = {}
            for e in d["collisions"]:
                first.setdefault(e["other"], e["time"])
            labels = [*names, "obstacle", "boundary"]
            hit = {labels[j]: r["collision_times"][j] for j in np.flatnonzero(r["collisions"])}
            assert hit == pytest.approx(first)
            assert np.isnan(r["collision_times"][~r["collisions"]]).all()
            seen_contact["robot"] |= any(o in names for o in first)
            seen_contact["boundary"] |= "boundary" in first
            for key in ("time", "active", "reached", "collided", "clipped"):
                assert r[key] == d[key]
        dict_infos = envs[0].step(u)[4]
        arr_infos = envs[1].step(u)[4]
        if not envs[0].agents:
            break
    assert all(seen_contact.values())  # the comparison covered both kinds of contact
