"""The controller's promise, checked by an independent oracle on every scenario family.

``AbstractionController`` over maze, doorways, corridor, junction, packed and
staggered maps, several robot counts and seeds, with the benchmark's episode
variation (start noise 0.02 m / 0.02 m / 0.02 rad, start-time jitter 0.5 s).
Every episode the controller accepts must have no contact of any kind, as
:mod:`.oracle` measures it from the recorded poses and actions (its own flow,
20 samples a step, shapely), whatever the env's collision flags say. A map the
controller refuses must be refused at ``reset``, with a ``ControllerError``
that names the precondition (``sensing_radius`` or ``eps``), before any step.

The default run is a handful of small maps (about 30 s); the sweep is ``slow``.
"""

from __future__ import annotations

import numpy as np
import pytest

import zonoenv
from controllers import AbstractionController, run_episode
from controllers.abstraction.store import ControllerCache
from controllers.errors import ControllerError
from zonoenv.scenario import load

from .oracle import find_contacts

ENV_OPTIONS = {"start_noise": (0.02, 0.02, 0.02), "start_time_jitter": 0.5}


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return ControllerCache(tmp_path_factory.mktemp("families"))


def check_episode(label: str, seed: int, cache: ControllerCache, **options) -> dict:
    """Run one episode of ``label``; assert no contact, or a proper refusal at reset.

    Args:
        options: keyword arguments of ``AbstractionController``.

    Returns the episode record (``{}`` when the controller refused the map).
    """
    scenario = load(label)
    env = zonoenv.parallel_env(scenario, **ENV_OPTIONS)
    policy = AbstractionController(cache=cache, progress=False, **options)
    env.reset(seed=seed)
    start = env.poses.copy()
    try:
        policy.reset(env, seed=seed)
    except ControllerError as err:
        message = str(err)
        assert "sensing_radius" in message or "eps" in message, (label, seed, message)
        assert env.time == 0.0 and np.array_equal(env.poses, start)  # nothing was stepped
        return {}
    rec = run_episode(env, policy, seed=seed)
    report = find_contacts(scenario, rec["poses"], rec["actions"], env.start_times)
    where = f"{label} seed={seed}"
    assert report.contacts == [], f"{where}: {report.contacts[:5]}"
    assert report.mismatches == [], f"{where}: env moves disagree with the flow"
    assert rec["collisions"] == [], f"{where}: the env saw {rec['collisions'][:3]}"
    return rec


SMOKE = [
    ("maze:n_robots=3,size=8", 0),
    ("doorways:n_robots=3,size=8", 0),
    ("corridor:n_robots=2", 1),
    ("junction:n_robots=3,kind=t", 0),
    ("packed:n_robots=4,size=6", 3),
    ("staggered:n_robots=4,size=6", 0),
]


@pytest.mark.parametrize("label, seed", SMOKE)
def test_no_contact_on_small_family_maps(label, seed, cache):
    check_episode(label, seed, cache)


FAMILIES = ["maze", "doorways", "corridor", "junction", "packed", "staggered"]
SWEEP = [
    (f"{family}:n_robots={n},seed={layout}", seed)
    for family in FAMILIES
    for n, layout, seed in ((2, 1, 11), (4, 2, 12), (6, 3, 13))
]


@pytest.mark.slow
@pytest.mark.parametrize("label, seed", SWEEP)
def test_no_contact_over_the_families(label, seed, cache):
    check_episode(label, seed, cache)


@pytest.mark.slow
@pytest.mark.parametrize(
    "label, seed",
    [
        ("maze:n_robots=5,size=12,seed=0", 0),  # issue 9: robot_2 and robot_4 at t = 14.2 s
        ("maze:n_robots=5,size=12,seed=0,sensing_radius=1.0", 1),  # issue 9's R = 1 m
        ("packed:n_robots=6,spacing=0.21,seed=3", 3),  # issue 9: six robots 0.21 m apart
    ],
)
def test_no_contact_on_the_maps_of_issue_9(label, seed, cache):
    check_episode(label, seed, cache)


def test_a_sensing_radius_too_small_is_refused_at_reset_or_safe(cache):
    """R = 0.5 m lets two robots close from out of range to contact in one step; the
    controller must refuse the map at reset (naming sensing_radius) or stay contact-free."""
    check_episode("staggered:n_robots=4,size=6,sensing_radius=0.5", 0, cache)


@pytest.mark.slow
def test_the_speed_cap_keeps_a_small_sensing_radius_safe(cache):
    rec = check_episode(
        "packed:n_robots=4,size=6,sensing_radius=0.5", 3, cache, strict=True, speed_cap=True
    )
    assert rec, "with speed_cap the map is accepted"
