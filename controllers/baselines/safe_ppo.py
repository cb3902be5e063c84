"""``SafePPO`` (``ppo+cbf``): the PPO policy's actions through the CBF safety filter.

The usual safe-RL baseline: a learned policy proposes, a control-barrier-function
filter minimally corrects. Per step, :class:`~controllers.baselines.ppo.PPOPolicy`
gives every live robot its action ``u_ppo`` ``(2,)``; for the robots that have
started, :class:`~controllers.baselines.cbf.CBFController` builds its barrier
rows at their exact poses (obstacle edges, workspace walls, neighbours within
R, see :mod:`controllers.baselines.cbf`) and solves its QP with ``u_ppo`` as the
target (:meth:`CBFController.filter <controllers.baselines.cbf.CBFController.filter>`,
the relaxed QP where the full one is infeasible). Robots that have not started
keep PPO's action (the env ignores it). The CBF's keep-right rule does not apply:
it rotates :class:`GoToGoal`'s carrot, and here PPO is the nominal.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from controllers.baselines.cbf import CBFController
from controllers.baselines.ppo import PPOPolicy


class SafePPO:
    """A :class:`~controllers.base.Policy`: :class:`PPOPolicy` filtered by :class:`CBFController`.

    Args:
        checkpoint, trusted: as :class:`PPOPolicy` (default the shipped checkpoint).
        offset, gamma, margin, max_edges, max_neighbors: as :class:`CBFController`.

    Attributes:
        ppo: the learned policy.
        cbf: the filter (its nominal :class:`GoToGoal` only supplies the live agents
            and their poses).
        infeasible, interventions: ``(n,)`` per robot, this episode's steps with an
            infeasible QP and with a changed action.
    """

    def __init__(
        self,
        checkpoint: str | Path | None = None,
        trusted: bool = False,
        offset: float = 0.1,
        gamma: float | None = None,
        margin: float = 0.02,
        max_edges: int = 8,
        max_neighbors: int = 8,
    ):
        self.ppo = PPOPolicy(checkpoint, trusted=trusted)
        self.cbf = CBFController(
            offset=offset,
            gamma=gamma,
            margin=margin,
            max_edges=max_edges,
            max_neighbors=max_neighbors,
            keep_right=0.0,
        )
        self.infeasible = np.zeros(0, dtype=np.int64)
        self.interventions = np.zeros(0, dtype=np.int64)

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Reset both halves for a new episode of ``env``."""
        self.ppo.reset(env, seed)
        self.cbf.reset(env, seed)
        n = env.scenario.n_robots
        self.infeasible = np.zeros(n, dtype=np.int64)
        self.interventions = np.zeros(n, dtype=np.int64)

    def act(self, observations: dict, infos: dict) -> dict[str, np.ndarray]:
        """Filtered inputs ``(2,)`` float64 ``[v m/s, omega rad/s]`` for every live agent."""
        proposed = self.ppo.act(observations, infos)
        agents = list(proposed)
        if not agents:
            return {}
        rows, poses, active = self.cbf.nominal.gather(agents, infos)
        u = np.array([proposed[a] for a in agents], dtype=np.float64).reshape(-1, 2)
        live = np.flatnonzero(active)
        if len(live):
            r = rows[live]
            a, c, _ = self.cbf.constraints(r, poses[live], [agents[k] for k in live], infos)
            sol, ok = self.cbf.filter(r, u[live], a, c)
            np.add.at(self.infeasible, r, ~ok)
            np.add.at(self.interventions, r, np.abs(sol - u[live]).max(axis=1) > 1e-9)
            u[live] = sol
        return dict(zip(agents, u, strict=True))

    def episode_stats(self) -> dict[str, int]:
        """This episode's filter counts, for the benchmark's per-episode rows."""
        return {
            "infeasible_steps": int(self.infeasible.sum()),
            "interventions": int(self.interventions.sum()),
        }


__all__ = ["SafePPO"]
