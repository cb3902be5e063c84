"""Generator scenarios in the ParallelEnv: a new layout per ``reset(seed)``, reproducible,
one layout with ``fixed_layout=True`` or ``seed=``; reset options honoured, refused or named
in a warning, never ignored silently."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import zonoenv
from zonoenv.errors import OptionError


def _layouts(env, seeds) -> list[str]:
    names = []
    for seed in seeds:
        env.reset(seed=seed)
        names.append(env.scenario.fingerprint())
    return names


@pytest.mark.parametrize("spec", ["random:n_robots=4", "maze:n_robots=3", "junction:n_robots=4"])
def test_each_reset_draws_a_new_layout_reproducibly(spec):
    env = zonoenv.parallel_env(spec)
    first = _layouts(env, [3, None, None])
    assert len(set(first)) == 3  # a new map every episode
    assert _layouts(zonoenv.parallel_env(spec), [3, None, None]) == first  # the seed decides
    assert _layouts(env, [3]) == first[:1]  # a seed restarts the stream
    assert _layouts(env, [4]) != first[:1]


def test_fixed_layout_and_an_inline_seed_keep_one_layout():
    fixed = zonoenv.parallel_env("random:n_robots=4", fixed_layout=True)
    assert len(set(_layouts(fixed, [0, 1, None]))) == 1
    seeded = zonoenv.parallel_env("random:n_robots=4,seed=7")
    assert len(set(_layouts(seeded, [0, 1, None]))) == 1
    assert seeded.scenario.name.endswith("_s7")
    once = zonoenv.parallel_env("crossing")  # a fixed scenario, as ever
    assert len(set(_layouts(once, [0, 1]))) == 1


def test_the_episode_is_the_seeded_layouts_episode():
    # the rule of zonoenv.layout_stream: reset seed -> (layout seed, episode seed)
    env = zonoenv.parallel_env("random:n_robots=4", start_noise=0.05)
    obs, _ = env.reset(seed=9)
    layout_seed, episode_seed = (int(x) for x in np.random.default_rng(9).integers(0, 2**31 - 1, 2))
    ref = zonoenv.parallel_env(f"random:n_robots=4,seed={layout_seed}", start_noise=0.05)
    ref_obs, _ = ref.reset(seed=episode_seed)
    assert env.scenario == ref.scenario
    for a in ref_obs:
        np.testing.assert_array_equal(obs[a], ref_obs[a])


def test_the_spaces_stay_the_same_objects_across_layouts():
    env = zonoenv.parallel_env("maze:n_robots=3")
    spaces = [env.observation_space(a) for a in env.possible_agents]
    for seed in (0, 1, 2):
        obs, _ = env.reset(seed=seed)
        assert [env.observation_space(a) for a in env.possible_agents] == spaces
        assert all(
            env.observation_space(a) is s for a, s in zip(env.possible_agents, spaces, strict=True)
        )
        assert all(spaces[i].contains(obs[a]) for i, a in enumerate(env.possible_agents))


def test_the_layout_seed_option_is_honoured():
    env = zonoenv.parallel_env("maze:n_robots=3")
    env.reset(seed=0, options={"layout_seed": 12})
    assert env.scenario == zonoenv.scenario.load("maze:n_robots=3,seed=12")


@pytest.mark.parametrize("bad", [-1, 2**31, 1.5, True, "3"])
def test_a_bad_layout_seed_is_refused_and_changes_nothing(bad):
    env = zonoenv.parallel_env("maze:n_robots=3")
    env.reset(seed=0)
    before = (env.scenario, env.poses.copy())
    with pytest.raises(OptionError, match="layout_seed"):
        env.reset(seed=1, options={"layout_seed": bad})
    assert env.scenario == before[0]
    np.testing.assert_array_equal(env.poses, before[1])


def test_an_option_the_env_cannot_honour_is_refused():
    env = zonoenv.parallel_env("crossing")  # one layout
    env.reset(seed=0)
    before = env.poses.copy()
    with pytest.raises(OptionError, match="one layout"):
        env.reset(seed=1, options={"layout_seed": 3})
    np.testing.assert_array_equal(env.poses, before)


def test_unknown_options_are_named_in_a_warning_not_ignored_silently():
    env = zonoenv.parallel_env("crossing")
    with pytest.warns(UserWarning, match=r"\['reset_mask'\] are not options of this env"):
        env.reset(seed=1, options={"reset_mask": True})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.reset(seed=1, options={})  # an empty dict is no option
        env.reset(seed=1, options=None)
    with pytest.raises(TypeError, match="options must be a dict"):
        env.reset(options=[1])


def test_the_aec_env_draws_layouts_too():
    aec = zonoenv.env("random:n_robots=3")
    aec.reset(seed=1)
    a = aec.unwrapped.scenario.fingerprint()
    aec.reset(seed=2)
    assert aec.unwrapped.scenario.fingerprint() != a


def test_a_task_generator_rebuilds_its_automata_with_each_layout():
    env = zonoenv.parallel_env("tasks:n_robots=2")
    assert _layouts(env, [0, 1]) == _layouts(env, [0, 1]) and len(set(_layouts(env, [0, 1]))) == 2
    targets = []
    for seed in (0, 1):
        obs, infos = env.reset(seed=seed)
        a = env.possible_agents[0]
        assert env.observation_space(a).contains(obs[a])
        assert infos[a]["task_state"] >= 0
        x, y = infos[a]["task_target"]
        regions = {r.name: r.region for r in env.scenario.regions}  # this layout's regions
        assert regions["wp_0"].contains(x, y) or regions["goal_0"].contains(x, y)
        targets.append((x, y))
    assert targets[0] != targets[1]
