"""PettingZoo's ``max_cycles_test`` on every shipped scenario, and ``max_cycles`` itself.

``max_cycles_test`` steps uniformly random actions and asserts that the episode
lasts exactly ``max_cycles = 4`` steps and that most agents live through it. In
a tight map (``scots_vehicle`` starts 0.35 m from a wall, ``packed`` starts
robots side by side) random actions make a robot collide within four steps,
and by the env's documented semantics a contact terminates it; with one robot
the episode is then over, so the test's count of steps is short. That is the
test's premise (agents survive random play), not a failure to honour
``max_cycles``. So the test runs with ``terminate_on_collision=False`` (contacts
are only reported, nothing ends but the truncation), which is exactly what it
checks; and :func:`test_max_cycles_truncates_every_live_agent_with_default_semantics`
checks the default semantics directly: every agent either finishes early for a
documented reason (goal or contact) or is truncated at step ``max_cycles``.
"""

from __future__ import annotations

import functools
import types

import numpy as np
import pytest
from pettingzoo.test import max_cycles_test

import zonoenv
from zonoenv.scenario import available


def _seeded(factory, seed: int):
    """A factory whose envs sample actions from seeded spaces (so the test is repeatable)."""

    def make(**kwargs):
        env = factory(**kwargs)
        for k, agent in enumerate(env.possible_agents):
            env.action_space(agent).seed(seed + k)
        return env

    return make


@pytest.mark.parametrize("name", available())
def test_pettingzoo_max_cycles_test(name):
    mod = types.SimpleNamespace(
        parallel_env=_seeded(
            functools.partial(zonoenv.parallel_env, name, terminate_on_collision=False), 0
        ),
        env=_seeded(functools.partial(zonoenv.env, name, terminate_on_collision=False), 0),
    )
    max_cycles_test(mod)


@pytest.mark.parametrize("name", available())
def test_max_cycles_truncates_every_live_agent_with_default_semantics(name):
    max_cycles = 4
    env = zonoenv.parallel_env(name, max_cycles=max_cycles)
    env.reset(seed=0)
    for k, agent in enumerate(env.possible_agents):
        env.action_space(agent).seed(k)
    steps = 0
    while env.agents:
        live = list(env.agents)
        _, _, term, trunc, infos = env.step({a: env.action_space(a).sample() for a in live})
        steps += 1
        assert steps <= max_cycles
        for a in live:
            if steps < max_cycles:
                assert not trunc[a]
                if term[a]:  # an early end has a documented reason
                    assert infos[a]["reached"] or infos[a]["collided"]
            else:
                assert trunc[a] or term[a]
    assert steps <= max_cycles
    if steps < max_cycles:  # every agent finished early: by goal or contact
        assert not env.agents
    env.reset(seed=1)
    assert env.agents == env.possible_agents


def test_max_cycles_counts_aec_cycles():
    aec = zonoenv.env("crossing", max_cycles=3, terminate_on_collision=False)
    aec.reset(seed=0)
    counts = dict.fromkeys(aec.possible_agents, 0)
    for a in aec.agent_iter():
        counts[a] += 1
        done = aec.terminations[a] or aec.truncations[a]
        aec.step(None if done else np.zeros(2, dtype=np.float32))
    assert set(counts.values()) == {4}  # three live steps and the dead step
    assert aec.unwrapped.step_count == 3
