"""Baseline policies for the benchmark, each a :class:`controllers.base.Policy`.

* :class:`GoToGoal` — pure pursuit along each robot's zonotope route path,
  ignoring the other robots (:mod:`controllers.baselines.gotogoal`);
* :class:`CBFController` — the same through a control-barrier-function safety
  filter, one exact two-variable QP per robot per step
  (:mod:`controllers.baselines.cbf`, :mod:`controllers.baselines.qp`);
* :class:`PPOPolicy` — one stable-baselines3 PPO network shared by all robots,
  trained by ``examples/train_ppo.py`` through
  :class:`~controllers.baselines.vec_env.ParallelVecEnv`
  (:mod:`controllers.baselines.ppo`);
* :class:`ORCAPolicy` — RVO2's ORCA velocities (``pyrvo``, extra ``baselines``)
  tracked by a heading controller (:mod:`controllers.baselines.orca`);
* :class:`SafePPO` — ``PPOPolicy``'s actions through the CBF filter (``ppo+cbf``,
  :mod:`controllers.baselines.safe_ppo`).

The names load lazily, so ``import controllers.baselines`` imports neither
torch nor stable-baselines3 (and ``PPOPolicy`` with its ``.npz`` checkpoint
never does).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from controllers.baselines.cbf import CBFController
    from controllers.baselines.gotogoal import GoToGoal
    from controllers.baselines.orca import ORCAPolicy
    from controllers.baselines.ppo import PPOPolicy
    from controllers.baselines.safe_ppo import SafePPO
    from controllers.baselines.sb3_vector import VectorVecEnv
    from controllers.baselines.vec_env import ParallelVecEnv

_WHERE = {
    "GoToGoal": "controllers.baselines.gotogoal",
    "CBFController": "controllers.baselines.cbf",
    "PPOPolicy": "controllers.baselines.ppo",
    "ORCAPolicy": "controllers.baselines.orca",
    "SafePPO": "controllers.baselines.safe_ppo",
    "ParallelVecEnv": "controllers.baselines.vec_env",
    "VectorVecEnv": "controllers.baselines.sb3_vector",
}

__all__ = [
    "CBFController",
    "GoToGoal",
    "ORCAPolicy",
    "PPOPolicy",
    "ParallelVecEnv",
    "SafePPO",
    "VectorVecEnv",
]


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        value = getattr(importlib.import_module(_WHERE[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'controllers.baselines' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(list(globals()) + list(_WHERE))
