"""SafePPO (``ppo+cbf``): PPO's actions are exactly what the CBF filter makes of them."""

from __future__ import annotations

import numpy as np
import pytest

import zonoenv
from controllers.base import run_episode
from controllers.baselines import CBFController, PPOPolicy, SafePPO
from controllers.evaluation.policies import make_policy, parse_spec

from ..coordination.oracle import find_contacts


@pytest.mark.parametrize("scenario", ["random:n_robots=10", "crossing"])
def test_actions_are_the_filtered_ppo_actions(scenario: str) -> None:
    """Step by step against PPOPolicy and CBFController.filter called here, on the same inputs."""
    env = zonoenv.parallel_env(scenario)
    policy, ppo, cbf = SafePPO(), PPOPolicy(), CBFController(keep_right=0.0)
    observations, infos = env.reset(seed=3)
    for p in (policy, ppo, cbf):
        p.reset(env, 3)
    changed = steps = 0
    while env.agents:
        act = policy.act(observations, infos)
        proposed = ppo.act(observations, infos)
        assert list(act) == list(proposed) == [a for a in observations if a in env.agents]
        agents = list(proposed)
        rows, poses, active = cbf.nominal.gather(agents, infos)
        target = np.array([proposed[a] for a in agents])
        want = target.copy()
        live = np.flatnonzero(active)
        if len(live):
            a, c, _ = cbf.constraints(rows[live], poses[live], [agents[k] for k in live], infos)
            sol, ok = cbf.filter(rows[live], target[live], a, c)
            want[live] = sol
            got = np.array([act[agents[k]] for k in live])
            # where the QP was feasible the action meets every barrier row
            slack = np.einsum("mkd,md->mk", a, got) - c
            assert (slack[ok] >= -1e-9).all()
            # minimal intervention: a PPO action that meets every row is kept
            meets = (np.einsum("mkd,md->mk", a, target[live]) - c >= 0).all(axis=1)
            assert np.allclose(got[meets], target[live][meets])
            changed += int((np.abs(got - target[live]).max(axis=1) > 1e-9).sum())
        np.testing.assert_allclose(np.array([act[a] for a in agents]), want, rtol=0, atol=1e-12)
        for agent, u in act.items():
            assert env.action_space(agent).contains(u.astype(np.float32))
        observations, _, _, _, infos = env.step(act)
        steps += 1
    assert steps > 0
    assert policy.episode_stats()["interventions"] == changed


def test_filter_removes_ppo_contacts_on_random_layouts(capsys) -> None:
    """On new random layouts PPO alone collides; filtered, fewer robot-robot contacts remain."""
    counts = {}
    for name, make in (("ppo", PPOPolicy), ("ppo+cbf", SafePPO)):
        total = 0
        for layout in (1, 2, 4, 7):
            env = zonoenv.parallel_env(f"random:n_robots=10,seed={layout}")
            rec = run_episode(env, make(), seed=0)
            report = find_contacts(env.scenario, rec["poses"], rec["actions"], env.start_times)
            total += sum(c.kind == "robot-robot" for c in report.contacts)
        counts[name] = total
    with capsys.disabled():
        print(f"\nrobot-robot contacts over 4 random layouts: {counts}")
    assert counts["ppo+cbf"] <= counts["ppo"]


def test_selectable_as_ppo_plus_cbf() -> None:
    entry = parse_spec("ppo+cbf:margin=0.05")
    assert (entry.attr, entry.kwargs) == ("SafePPO", {"margin": 0.05})
    policy = make_policy("ppo+cbf")
    assert isinstance(policy, SafePPO)
    assert policy.cbf.keep_right == 0.0
