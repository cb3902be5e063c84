"""The one rollout loop: what a policy is given, when it is asked, and the episode record."""

from __future__ import annotations

import numpy as np

import zonoenv
from controllers.base import Policy, rollout, run_episode


class Recorder:
    """Drives every robot straight ahead at half speed and notes what it was given."""

    def reset(self, env, seed=None) -> None:
        self.env = env
        self.calls: list[tuple[set, set, set]] = []
        robots = zip(env.possible_agents, env.scenario.robots, strict=True)
        self.v = {a: 0.5 * r.v_range[1] for a, r in robots}

    def act(self, observations, infos):
        self.calls.append((set(observations), set(infos), set(self.env.agents)))
        return {a: np.array([self.v[a], 0.0]) for a in observations}


def test_the_policy_is_given_the_live_agents_only_and_acts_for_them():
    env = zonoenv.parallel_env("crossing")
    policy = Recorder()
    assert isinstance(policy, Policy)
    steps = list(rollout(env, policy, seed=0, max_steps=400))
    assert steps[0].number == 0 and steps[0].actions == {} and steps[0].infos
    assert [s.number for s in steps] == list(range(len(steps)))
    assert len(policy.calls) == len(steps) - 1 > 0
    for (obs, infos, live), step in zip(policy.calls, steps[1:], strict=True):
        assert obs == infos == live == set(step.live) == set(step.actions)
        assert set(step.seen_infos) == live
    assert not env.agents or len(steps) == 401  # ran to the end (or the cap)
    finished = [s for s in steps[1:] if set(s.infos) - set(env.agents)]
    assert finished  # some robot left on the way: it was not offered again
    assert steps[0].seconds >= 0 and all(s.seconds >= 0 for s in steps)


def test_max_steps_caps_the_episode_and_the_record_matches_it():
    env = zonoenv.parallel_env("crossing")
    rec = run_episode(env, Recorder(), seed=1, max_steps=5)
    n = len(env.possible_agents)
    assert rec["steps"] == 5
    assert rec["poses"].shape == (6, n, 3) and rec["actions"].shape == (5, n, 2)
    np.testing.assert_array_equal(rec["poses"][-1], env.poses)
    assert set(rec["final"]) == set(env.possible_agents)


def test_run_episode_is_the_rollout_recorded():
    env = zonoenv.parallel_env("crossing")
    rec = run_episode(env, Recorder(), seed=2)
    again = zonoenv.parallel_env("crossing")
    poses, live = [], []
    for step in rollout(again, Recorder(), seed=2):
        poses.append(again.poses.copy())
        if step.number:
            live.append([a in step.live for a in again.possible_agents])
    np.testing.assert_array_equal(rec["poses"], np.asarray(poses))
    np.testing.assert_array_equal(~np.isnan(rec["actions"][:, :, 0]), np.asarray(live))
    assert rec["steps"] == len(live)
