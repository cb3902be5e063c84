"""Wrappers that let third-party RL libraries drive zonoenv's strict ParallelEnv.

* :func:`~zonoenv.wrappers.supersuit.black_death` / :func:`~zonoenv.wrappers.supersuit.sb3_vec_env`:
  SuperSuit's route to stable-baselines3, with the dead-agent handling fixed.
* :func:`~zonoenv.wrappers.torchrl.torchrl_env`: TorchRL's ``PettingZooWrapper`` on an
  env with array-only infos (``array_infos=True``, on by default there).

Each wrapper imports its library only when it is used.
"""

from __future__ import annotations

from zonoenv.wrappers.supersuit import BlackDeath, black_death, sb3_vec_env
from zonoenv.wrappers.torchrl import torchrl_env

__all__ = ["BlackDeath", "black_death", "sb3_vec_env", "torchrl_env"]
