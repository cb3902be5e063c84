"""zonoenv.wrappers.torchrl: TorchRL's PettingZooWrapper runs on array-only infos."""

from __future__ import annotations

import numpy as np
import pytest

import zonoenv
from zonoenv.wrappers import torchrl_env

pytest.importorskip("torchrl")


def test_rollout_replays_on_the_raw_env_and_resets_only_when_every_robot_is_done():
    import torch
    from torchrl.envs.utils import check_env_specs

    torch.set_num_threads(1)
    env = torchrl_env(scenario="crossing", max_cycles=15, seed=0)
    names = [f"robot_{i}" for i in range(4)]
    assert env.group_map == {"robot": names}
    check_env_specs(env)
    td = env.rollout(40, break_when_any_done=False)  # random actions, resets inside
    assert td["robot", "observation"].shape == (40, 4, 37)
    # oracle: the raw env stepped with the actions TorchRL sent to its live robots
    raw = zonoenv.parallel_env(scenario="crossing", max_cycles=15, array_infos=True)
    _, infos = raw.reset(seed=0)
    pose0 = np.stack([infos[a]["pose"] for a in names])
    np.testing.assert_allclose(td["robot", "info", "pose"][0].numpy(), pose0, atol=1e-5)
    resets = 0
    for t in range(40):
        mask = td["robot", "mask"][t].numpy()
        assert list(mask) == [a in raw.agents for a in names]  # dead robots masked
        act = {a: td["robot", "action"][t, i].numpy() for i, a in enumerate(names) if mask[i]}
        _, _, _, _, infos = raw.step(act)
        for i, a in enumerate(names):
            if a in infos:
                got = td["next", "robot", "info", "pose"][t, i].numpy()
                np.testing.assert_allclose(got, infos[a]["pose"], atol=1e-4)
        # the episode (and TorchRL's reset) ends only once no robot is live
        assert bool(td["next", "done"][t]) == (not raw.agents)
        if not raw.agents:
            resets += 1
            raw.reset()
    assert resets >= 1


def test_an_env_with_dict_infos_is_refused():
    with pytest.raises(ValueError, match="array_infos=True"):
        torchrl_env(zonoenv.parallel_env(scenario="crossing"))
    with pytest.raises(ValueError, match="max_cycles"):
        torchrl_env(zonoenv.parallel_env(scenario="crossing", array_infos=True), max_cycles=3)
