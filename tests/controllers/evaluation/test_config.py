"""Episode seeds, scenario labels, and the checks of bad sweep settings."""

from __future__ import annotations

import pytest

from controllers.evaluation import BenchError, SweepConfig
from controllers.evaluation.config import split_names
from controllers.evaluation.episodes import episode_seed, layout_seed, resolve_scenario, slug
from controllers.evaluation.policies import make_policy, policy_factory
from tests.controllers.evaluation.helpers import HELPERS

GO = f"{HELPERS}:GoStraight"


def test_episode_seeds_are_the_same_for_every_policy():
    config = SweepConfig(
        scenarios=("paper", "circle_swap:n=4"), policies=("a:X", "b:Y"), episodes=3
    )
    seeds: dict[tuple, set] = {}
    for spec in config.specs():
        seeds.setdefault((spec.scenario, spec.index), set()).add(spec.seed)
    assert all(len(s) == 1 for s in seeds.values())
    distinct = {next(iter(s)) for s in seeds.values()}
    assert len(distinct) == 6  # differ across scenarios and indices


def test_episode_seed_is_stable_and_depends_on_all_inputs():
    assert episode_seed(0, "paper", 0) == episode_seed(0, "paper", 0)
    assert episode_seed(0, "paper", 0) == 654_133_172  # fixed forever: stored sweeps resume
    others = {
        episode_seed(1, "paper", 0),
        episode_seed(0, "crossing", 0),
        episode_seed(0, "paper", 1),
    }
    assert episode_seed(0, "paper", 0) not in others
    assert all(0 <= s < 2**31 for s in others)


def test_specs_are_grouped_by_scenario_then_policy():
    config = SweepConfig(scenarios=("s1", "s2"), policies=("p", "q"), episodes=2, trajectories=1)
    keys = [s.key for s in config.specs()]
    assert keys == [(sc, p, i) for sc in ("s1", "s2") for p in ("p", "q") for i in range(2)]
    assert [s.keep_trajectory for s in config.specs()][:2] == [True, False]


def test_random_layouts_follow_the_episode_seed_unless_fixed():
    assert layout_seed("random:n_robots=3,size=6", 42) == 42
    assert layout_seed("random", 42) == 42
    assert layout_seed("random:n_robots=3,seed=5", 42) is None
    assert layout_seed("circle_swap:n=4", 42) is None
    a = resolve_scenario("random:n_robots=3,n_obstacles=2,size=6", 1)
    b = resolve_scenario("random:n_robots=3,n_obstacles=2,size=6", 2)
    assert a.fingerprint() != b.fingerprint()
    fixed = [resolve_scenario("random:n_robots=3,n_obstacles=2,size=6,seed=7", s) for s in (1, 2)]
    assert fixed[0].fingerprint() == fixed[1].fingerprint()


def test_split_names_keeps_inline_parameters_together():
    assert split_names("paper, random:n_robots=10,seed=3,crossing") == (
        "paper",
        "random:n_robots=10,seed=3",
        "crossing",
    )
    assert split_names(["paper", "circle_swap:n=8"]) == ("paper", "circle_swap:n=8")
    assert split_names(None) == ()


def test_slugs_are_safe_and_distinct():
    assert slug("paper") == "paper"
    assert slug("circle_swap:n=8") == "circle_swap@n=8"
    assert slug("random:n_robots=10,seed=3") == "random@n_robots=10+seed=3"
    a, b = slug("dir/a b.toml"), slug("dir/a_b.toml")
    assert "/" not in a and a != b


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"episodes": 0}, "--episodes must be an integer >= 1, got 0"),
        ({"workers": 0}, "--workers must be an integer >= 1, got 0"),
        ({"seed": -1}, "--seed must be an integer >= 0, got -1"),
        ({"backend": "dask"}, "--backend must be 'process' or 'ray', got 'dask'"),
        ({"address": "ray://h:1"}, "--address 'ray://h:1' needs --backend ray"),
        ({"collisions": "bounce"}, "--collisions must be 'stop' or 'continue', got 'bounce'"),
        ({"start_noise": (0.1, -1.0, 0.0)}, "--start-noise must be 3 finite numbers >= 0"),
        ({"start_time_jitter": float("nan")}, "--start-time-jitter must be a finite number"),
        ({"max_cycles": 0}, "--max-cycles must be an integer >= 1, got 0"),
        ({"scenarios": ()}, "--scenarios must name at least one"),
        ({"policies": (GO, GO)}, "--policies names"),
        ({"scenarios": ("nowhere",)}, "--scenarios: 'nowhere' does not load"),
        ({"scenarios": ("circle_swap:n=1",)}, "--scenarios: 'circle_swap:n=1' does not load"),
        ({"policies": ("nonsense",)}, "--policies: unknown policy 'nonsense'"),
        ({"policies": ("no.such.module:X",)}, "needs module 'no.such.module'"),
        ({"policies": (f"{HELPERS}:Nope",)}, "has no callable 'Nope'"),
    ],
)
def test_bad_settings_name_the_option_and_value(changes, message):
    base = {"scenarios": ("paper",), "policies": (GO,), "episodes": 1}
    with pytest.raises(BenchError, match=message.replace("[", r"\[").replace("(", r"\(")):
        SweepConfig(**{**base, **changes}).validate()


def test_builtin_and_import_path_policies_resolve():
    assert callable(policy_factory("offline"))
    assert type(make_policy(GO)).__name__ == "GoStraight"
    with pytest.raises(BenchError, match="is not a Policy"):
        make_policy(f"{HELPERS}:_Log")
