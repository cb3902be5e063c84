"""Tiny policies for the harness tests: fast, deterministic, no offline synthesis.

They run in worker processes by import path (``tests.controllers.evaluation.helpers:Name``),
so the tests run the CLI with the repository root as the working directory.
"""

from __future__ import annotations

import math
import os
import time
from typing import Any

import numpy as np


class GoStraight:
    """Each robot turns toward its goal's centre and drives there; ignores everyone."""

    def reset(self, env: Any, seed: int | None = None) -> None:
        robots = env.scenario.robots
        self.targets = {
            a: np.array(r.goal.polygon.centroid.coords[0])
            for a, r in zip(env.possible_agents, robots, strict=True)
        }
        self.v_max = {a: r.v_range[1] for a, r in zip(env.possible_agents, robots, strict=True)}
        self.w_max = {a: r.omega_range[1] for a, r in zip(env.possible_agents, robots, strict=True)}
        self.steps = 0

    def act(self, observations: dict, infos: dict) -> dict[str, np.ndarray]:
        self.steps += 1
        actions = {}
        for a in observations:
            x, y, th = infos[a]["pose"]
            dx, dy = self.targets[a] - (x, y)
            err = (math.atan2(dy, dx) - th + math.pi) % (2 * math.pi) - math.pi
            v = self.v_max[a] * max(0.0, math.cos(err)) * min(1.0, math.hypot(dx, dy))
            w = max(-self.w_max[a], min(self.w_max[a], 2.0 * err))
            actions[a] = np.array([v, w])
        return actions


class StandStill(GoStraight):
    """Never moves: every robot times out, stalled."""

    def act(self, observations: dict, infos: dict) -> dict[str, np.ndarray]:
        return {a: np.zeros(2) for a in observations}


class Raising(GoStraight):
    """Raises in its third step."""

    def act(self, observations: dict, infos: dict) -> dict[str, np.ndarray]:
        if self.steps == 2:
            raise ValueError("boom: Raising fails on purpose")
        return super().act(observations, infos)


class Crashing(GoStraight):
    """Kills its worker process in its third step (a segfault, the OOM killer)."""

    def act(self, observations: dict, infos: dict) -> dict[str, np.ndarray]:
        if self.steps == 2:
            os._exit(7)
        return super().act(observations, infos)


class Slow(GoStraight):
    """GoStraight taking 0.1 s per step (for interrupting a sweep mid-run).

    On ``circle_swap:n=2`` its robots meet head-on after about 13 steps, so an
    episode lasts about 1.3 s: six of them on two workers cannot all finish
    between the first episode file appearing and the interrupting signal.
    """

    def act(self, observations: dict, infos: dict) -> dict[str, np.ndarray]:
        time.sleep(0.1)
        return super().act(observations, infos)


class Logging(GoStraight):
    """GoStraight with an event log and off-plan counts, like the abstraction controllers."""

    def reset(self, env: Any, seed: int | None = None) -> None:
        super().reset(env, seed)
        self.log = _Log()
        self.off_plan = [0] * len(env.possible_agents)

    def act(self, observations: dict, infos: dict) -> dict[str, np.ndarray]:
        for a in observations:
            self.log.events.append({"kind": "detect", "robot": a})
        self.log.modes.append(dict.fromkeys(observations, "DET"))
        self.off_plan[0] += 1
        return super().act(observations, infos)


class _Log:
    def __init__(self) -> None:
        self.events: list[dict] = []
        self.modes: list[dict] = []


HELPERS = "tests.controllers.evaluation.helpers"


class Sticky(GoStraight):
    """Keeps the targets of the first scenario it was reset on (a stale per-object cache):
    correct only if the harness never reuses it on another layout."""

    def reset(self, env: Any, seed: int | None = None) -> None:
        if not hasattr(self, "targets"):
            super().reset(env, seed)
        self.steps = 0
