"""Long runs keep memory flat (no per-step growth: caches, event lists, pymunk spaces)."""

from __future__ import annotations

import gc
import tracemalloc

import numpy as np
import pytest

import zonoenv

from .env_helpers import random_actions


def _growth(env, steps, warmup, seed=0):
    """Traced memory growth [bytes] between ``warmup`` steps and the end of the run."""
    rng = np.random.default_rng(seed)
    tracemalloc.start()  # before the first reset, so that its pymunk space is traced too
    env.reset(seed=seed)
    try:
        base = None
        for k in range(steps):
            if not env.agents:
                env.reset()
            env.step(random_actions(env, rng))
            if k == warmup:
                gc.collect()
                base = tracemalloc.get_traced_memory()[0]
        gc.collect()
        end = tracemalloc.get_traced_memory()[0]
    finally:
        tracemalloc.stop()
    return end - base


def test_memory_is_flat_over_many_steps_and_resets():
    env = zonoenv.parallel_env(zonoenv.random_scenario(10, 6, seed=1))
    assert _growth(env, steps=1500, warmup=300) < 64 * 1024


@pytest.mark.slow
def test_hundred_robots_for_a_thousand_steps():
    """The scale case: all 100 robots stay live (contacts are only reported)."""
    s = zonoenv.random_scenario(100, 20, seed=2)
    env = zonoenv.parallel_env(s, terminate_on_collision=False)
    growth = _growth(env, steps=1000, warmup=200)
    assert growth < 256 * 1024, growth
