"""The PPO data split: training layouts never share a seed with the bench's or the evaluation's."""

from __future__ import annotations

import importlib.util
import itertools
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import zonoenv
from controllers.baselines.ppo_split import (
    BENCH_SEEDS,
    EVAL_SEEDS,
    HELD_OUT_FAMILIES,
    TRAIN_FAMILIES,
    TRAIN_SEEDS,
    draw_layouts_from,
    eval_specs,
    layout_seed_of,
)
from controllers.evaluation import episodes
from controllers.evaluation.episodes import episode_seed, layout_seed

ROOT = Path(__file__).resolve().parents[3]


def _script():
    spec = importlib.util.spec_from_file_location("train_ppo_split", ROOT / "examples/train_ppo.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def _seed_in_name(env) -> int:
    """The layout seed as the generator wrote it into the scenario's name (``..._s<seed>``)."""
    return int(re.search(r"_s(\d+)$", env.scenario.name).group(1))


def test_the_three_seed_ranges_are_disjoint_and_the_bench_range_is_the_benchs() -> None:
    ranges = sorted([BENCH_SEEDS, TRAIN_SEEDS, EVAL_SEEDS])
    assert all(a[1] <= b[0] for a, b in itertools.pairwise(ranges))
    assert BENCH_SEEDS == (0, episodes._SEED_MODULUS)  # the modulus of episode_seed
    assert not set(TRAIN_FAMILIES) & set(HELD_OUT_FAMILIES) and len(HELD_OUT_FAMILIES) >= 3


@given(
    st.integers(0, 2**40),
    st.sampled_from(["random:n_robots=10", "maze:n_robots=6"]),
    st.integers(0, 10**6),
)
def test_every_bench_layout_seed_is_below_the_training_range(sweep, label, index) -> None:
    s = layout_seed(label, episode_seed(sweep, label, index))
    assert s is not None and BENCH_SEEDS[0] <= s < BENCH_SEEDS[1] <= TRAIN_SEEDS[0]


def test_training_copies_draw_their_layouts_from_the_training_seeds() -> None:
    script = _script()
    args = script.parse_args(
        ["--families", "random", "maze", "--robots", "2", "--held-out", "doorways", "--seed", "4"]
    )
    venv = script.make_vec_env(args)
    try:
        seen = []
        for _ in range(3):
            venv.reset()  # every copy draws a new layout
            for env in venv.venv.layouts.envs:
                seen.append((layout_seed_of(env), _seed_in_name(env)))
    finally:
        venv.close()
    assert len(seen) == 6 and len({s for s, _ in seen}) == 6
    for ours, generators in seen:
        assert ours == generators  # the generator made the layout of that seed
        assert TRAIN_SEEDS[0] <= generators < TRAIN_SEEDS[1]


def test_without_the_split_the_vector_env_draws_in_the_bench_range() -> None:
    """What draw_layouts_from prevents (the check above would fail without it)."""
    plain = zonoenv.vector_env(["random:n_robots=2"], 1, autoreset_mode="disabled")
    plain.reset(seed=4)
    assert _seed_in_name(plain.layouts.envs[0]) < BENCH_SEEDS[1]
    draw_layouts_from(plain.layouts)
    plain.reset(seed=4)
    assert _seed_in_name(plain.layouts.envs[0]) >= TRAIN_SEEDS[0]
    plain.close()
    with pytest.raises(ValueError, match="lo >= 2"):
        draw_layouts_from(plain.layouts, (5, 10))


def test_evaluation_layouts_have_fixed_seeds_in_their_own_range() -> None:
    specs = eval_specs(["maze", "doorways"], [3, 6], 2)
    assert len(specs) == 8
    seeds = [int(s.rsplit("seed=", 1)[1]) for s in specs]
    assert all(EVAL_SEEDS[0] <= s < EVAL_SEEDS[1] for s in seeds)
    assert sorted(set(seeds)) == [EVAL_SEEDS[0], EVAL_SEEDS[0] + 1]
    with pytest.raises(ValueError, match="EVAL_SEEDS"):
        eval_specs(["maze"], [3], 2**21)
    env = zonoenv.ZonoEnv(specs[0])
    assert _seed_in_name(env) == seeds[0] and env.scenario.n_robots == 3
    assert np.isfinite(env.scenario.max_time)
