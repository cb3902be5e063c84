"""The Policy protocol and the one rollout loop: one object acts for the whole fleet per step.

A policy sees the world only through what the env returns (observations and
infos) and what the scenario declares (``env.scenario``). Actions are a dict
``{agent: np.ndarray (2,) [v m/s, omega rad/s]}`` with an entry for every live
agent, ``env.agents``. PettingZoo returns observations also for agents that
terminated at the last step, which take no action; :func:`rollout`, the loop of
:func:`run_episode` and of the benchmark, gives a policy the live agents' only.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass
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


@dataclass(frozen=True)
class Step:
    """One yield of :func:`rollout`: the reset (``number`` 0) or one env step.

    Attributes:
        number: 0 for the reset, then 1, 2, ... (one per control period ``tau``).
        live: the agents that acted (``env.agents`` before the step); empty at the reset.
        seen_infos: the infos the policy was given for this step (the env's previous
            return, live agents only); empty at the reset.
        actions: the policy's actions ``{agent: (2,)}``; empty at the reset.
        seconds: [s] wall time of ``policy.reset`` (step 0) or ``policy.act``.
        terminations: what ``env.step`` returned (empty at the reset).
        truncations: what ``env.step`` returned (empty at the reset).
        infos: what ``env.step`` returned; at the reset, what ``env.reset`` returned.
    """

    number: int
    live: tuple[str, ...]
    seen_infos: dict[str, dict]
    actions: dict[str, np.ndarray]
    seconds: float
    terminations: dict[str, bool]
    truncations: dict[str, bool]
    infos: dict[str, dict]


def rollout(
    env: Any, policy: Policy, seed: int | None = None, max_steps: int | None = None
) -> Iterator[Step]:
    """The one step loop: reset ``env`` then ``policy`` with ``seed``, and act until the end.

    Every runner of the project drives episodes through this loop (:func:`run_episode`,
    the benchmark's :func:`controllers.evaluation.runner.rollout`, the demo), so a policy
    sees the same thing everywhere: at each step, the observations and infos that the
    env returned last, for the live agents (``env.agents``) only, which are the agents
    it acts for (PettingZoo also returns them for agents that terminated at the last
    step; the loop leaves those out). The env checks the actions.

    Yields:
        The reset as step 0, then one :class:`Step` per ``env.step``, each right after
        the env moved (read ``env.poses`` then), until ``env.agents`` is empty or
        ``max_steps`` steps were taken.
    """
    observations, infos = env.reset(seed=seed)
    t0 = time.perf_counter()
    policy.reset(env, seed=seed)
    yield Step(0, (), {}, {}, time.perf_counter() - t0, {}, {}, infos)
    steps = 0
    while env.agents and (max_steps is None or steps < max_steps):
        live = tuple(env.agents)
        seen = {a: infos[a] for a in live}
        t0 = time.perf_counter()
        actions = policy.act({a: observations[a] for a in live}, seen)
        seconds = time.perf_counter() - t0
        observations, _, terminations, truncations, infos = env.step(actions)
        steps += 1
        yield Step(steps, live, seen, actions, seconds, terminations, truncations, infos)


def run_episode(
    env: Any, policy: Policy, seed: int | None = None, max_steps: int | None = None
) -> dict:
    """Roll one episode of ``policy`` in ``env`` (:func:`rollout`) and return its record.

    Returns:
        A dict with ``"poses"`` ``(T + 1, n, 3)``, ``"actions"`` ``(T, n, 2)``
        (NaN where a robot was not live), ``"final"`` (per agent, the last info
        the env gave for it: ``reached``, ``collided``, ``time``...),
        ``"collisions"`` (every collision event, with ``"agent"`` added), and
        ``"steps"`` (T).
    """
    names = list(env.possible_agents)
    index = {a: i for i, a in enumerate(names)}
    poses, actions = [], []
    final: dict[str, dict] = {}
    collisions: list[dict] = []
    for step in rollout(env, policy, seed, max_steps):
        poses.append(env.poses.copy())
        if step.number == 0:
            final = {a: dict(i) for a, i in step.infos.items()}
            continue
        row = np.full((len(names), 2), np.nan)
        for a, u in step.actions.items():
            row[index[a]] = u
        for a, info in step.infos.items():
            final[a] = info
            collisions.extend({"agent": a, **c} for c in info.get("collisions", ()))
        actions.append(row)
    return {
        "poses": np.asarray(poses),
        "actions": np.asarray(actions).reshape(-1, len(names), 2),
        "final": final,
        "collisions": collisions,
        "steps": len(actions),
    }


__all__ = ["Policy", "Step", "rollout", "run_episode"]
