"""AbstractionController (the online REG/DET controller) in the environment: no collision,
every robot arrives, messages only within R, whole episodes reproducible."""

from __future__ import annotations

import numpy as np
import pytest

import zonoenv
from controllers import AbstractionController, OfflineController, run_episode
from controllers.abstraction.store import ControllerCache
from controllers.coordination import agent as agent_module


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return ControllerCache(tmp_path_factory.mktemp("controllers"))


def outcome(rec):
    final = rec["final"]
    reached = sum(bool(i["reached"]) for i in final.values())
    robot_hits = [c for c in rec["collisions"] if c["other"] not in ("obstacle", "boundary")]
    other_hits = [c for c in rec["collisions"] if c["other"] in ("obstacle", "boundary")]
    return reached, robot_hits, other_hits


def test_offline_collides_online_does_not_on_paper(cache):
    # crossing: four robots on their roads' centre lines meet in the middle. (On paper
    # the offline routes collided while the offline controller drove at ~0.8 of its top
    # speed; at full speed they pass at seed 0.)
    offline = OfflineController(cache=cache, progress=False)
    rec = run_episode(zonoenv.parallel_env("crossing"), offline, seed=0)
    reached, robot_hits, other_hits = outcome(rec)
    assert robot_hits, "the robots' offline routes must collide when they ignore each other"
    assert not other_hits
    offline = OfflineController(cache=cache, progress=False)
    online = AbstractionController(offline=offline)
    rec = run_episode(zonoenv.parallel_env("paper"), online, seed=0)
    reached, robot_hits, other_hits = outcome(rec)
    assert reached == 3 and not robot_hits and not other_hits
    assert online.log.count("resolve") >= 1, "at least one DET resolution on paper"
    assert online.log.count("detect") >= 1
    # modes are logged per step for every live robot
    assert len(online.log.modes) == rec["steps"]
    assert set(online.log.modes[0]) == {"robot_0", "robot_1", "robot_2"}


@pytest.mark.parametrize(
    "name",
    [
        "corridor_swap",
        "crossing",
        "circle_swap:n=4",
        pytest.param("circle_swap:n=8", marks=pytest.mark.slow),
    ],
)
def test_shipped_scenarios_collision_free_and_complete(name, cache):
    env = zonoenv.parallel_env(name)
    policy = AbstractionController(cache=cache, progress=False)
    rec = run_episode(env, policy, seed=0)
    reached, robot_hits, other_hits = outcome(rec)
    assert not robot_hits and not other_hits, rec["collisions"][:3]
    assert reached == env.scenario.n_robots, policy.log.events[-5:]


@pytest.mark.parametrize("seed", [1618177527, 1368429499])
def test_corridor_refuge_in_the_way_home_is_left(seed, cache):
    """Regression (bench episodes with start noise): a robot waiting in a refuge once
    compared its whole first route, not the part ahead of it, with the blocker's, and
    waited forever next to the bay the other robot sheltered in."""
    env = zonoenv.parallel_env("corridor_swap", start_noise=[0.02] * 3, start_time_jitter=0.5)
    policy = AbstractionController(cache=cache, progress=False)
    rec = run_episode(env, policy, seed=seed)
    reached, robot_hits, other_hits = outcome(rec)
    assert not robot_hits and not other_hits
    assert reached == 2, policy.log.events[-5:]


def test_messages_only_between_robots_within_R(cache, monkeypatch):
    """Every neighbour an agent hears from is within the sensing radius at that step."""
    env = zonoenv.parallel_env("circle_swap:n=4")
    heard = []
    original = agent_module.CoordinationAgent.decide

    def spy(self, state, prediction, neighbours):
        for nb in neighbours:
            heard.append((state.pose[:2].copy(), nb.pose[:2].copy()))
        return original(self, state, prediction, neighbours)

    monkeypatch.setattr(agent_module.CoordinationAgent, "decide", spy)
    run_episode(env, AbstractionController(cache=cache, progress=False), seed=0)
    assert heard, "robots on a circle swap must talk"
    d = np.array([np.linalg.norm(a - b) for a, b in heard])
    assert np.all(d <= env.scenario.sensing_radius + 1e-9)


def test_broadcast_boxes_are_the_eps_boxes_of_the_prediction(cache, monkeypatch):
    """The sender's (scalar, cached) boxes equal swept_boxes / point_boxes of its cells."""
    from controllers.coordination.cells import point_boxes, swept_boxes

    sent = []
    original = agent_module.CoordinationAgent.message

    def spy(self, final):
        msg = original(self, final)
        sent.append((msg, self.half))
        return msg

    monkeypatch.setattr(agent_module.CoordinationAgent, "message", spy)
    run_episode(zonoenv.parallel_env("crossing"), AbstractionController(cache=cache), seed=0)
    assert len(sent) > 50
    for msg, half in sent:
        np.testing.assert_array_equal(msg.swept, swept_boxes(msg.cells, half))
        np.testing.assert_array_equal(msg.box0, point_boxes(msg.cells[0], half))
        assert msg.stationary == bool(np.all(msg.cells == msg.cells[0]))


def test_deterministic_over_whole_episodes(cache):
    recs = [
        run_episode(
            zonoenv.parallel_env("crossing"),
            AbstractionController(cache=cache, progress=False),
            seed=3,
        )
        for _ in range(2)
    ]
    np.testing.assert_array_equal(recs[0]["poses"], recs[1]["poses"])


def test_too_small_eps_is_refused(cache):
    from controllers.errors import ControllerError
    from zonoenv.scenario import AbstractionParams

    env = zonoenv.parallel_env("circle_swap:n=2")
    policy = AbstractionController(
        params=AbstractionParams(eps=0.05, zonotopes=36), cache=cache, progress=False
    )
    with pytest.raises(ControllerError, match="eps"):
        env.reset(seed=0)
        policy.reset(env)
