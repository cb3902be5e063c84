"""The Policy protocol: one object acts for the whole fleet, once per env step.

A policy sees the world only through what the env returns (observations and
infos) and what the scenario declares (``env.scenario``). Actions are a dict
``{agent: np.ndarray (2,) [v m/s, omega rad/s]}`` with an entry for every live
agent, ``env.agents``: PettingZoo returns observations also for agents that
terminated at the last step, and those take no action.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Policy(Protocol):
    """What the benchmark harness, the demo and user loops drive.

    ``reset`` is called after ``env.reset`` and before the first ``act``.
    """

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Prepare for a new episode of ``env`` (a zonoenv ParallelEnv)."""
        ...

    def act(
        self, observations: dict[str, np.ndarray], infos: dict[str, dict]
    ) -> dict[str, np.ndarray]:
        """Actions for every live agent, given this step's observations and infos."""
        ...


def run_episode(
    env: Any, policy: Policy, seed: int | None = None, max_steps: int | None = None
) -> dict:
    """Roll one episode of ``policy`` in ``env`` and return its per-step record.

    Returns:
        A dict with ``"poses"`` ``(T + 1, n, 3)``, ``"actions"`` ``(T, n, 2)``
        (NaN where a robot was not live), ``"final"`` (per agent, the last info
        the env gave for it: ``reached``, ``collided``, ``time``...),
        ``"collisions"`` (every collision event, with ``"agent"`` added), and
        ``"steps"`` (T).
    """
    observations, infos = env.reset(seed=seed)
    policy.reset(env, seed=seed)
    names = list(env.possible_agents)
    index = {a: i for i, a in enumerate(names)}
    poses = [env.poses.copy()]
    actions = []
    final = {a: dict(i) for a, i in infos.items()}
    collisions: list[dict] = []
    steps = 0
    while env.agents and (max_steps is None or steps < max_steps):
        act = policy.act(observations, infos)
        row = np.full((len(names), 2), np.nan)
        for a, u in act.items():
            row[index[a]] = u
        observations, _, _, _, infos = env.step(act)
        for a, info in infos.items():
            final[a] = info
            collisions.extend({"agent": a, **c} for c in info.get("collisions", ()))
        poses.append(env.poses.copy())
        actions.append(row)
        steps += 1
    return {
        "poses": np.asarray(poses),
        "actions": np.asarray(actions).reshape(-1, len(names), 2),
        "final": final,
        "collisions": collisions,
        "steps": steps,
    }
