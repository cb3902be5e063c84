"""``PPOPolicy``: one PPO network shared by every robot (parameter sharing), deterministic.

The network is trained by ``examples/train_ppo.py`` with stable-baselines3 PPO
through :class:`~controllers.baselines.vec_env.ParallelVecEnv`, one vector slot
per robot. This module holds what the network sees and what it outputs, so
training and acting agree:

* **Features** (:class:`ObservationFeatures`): each robot's env observation,
  made invariant to where the robot is and which way it faces, scaled to
  about ``[-1, 1]``: the goal's bearing ``(cos, sin)`` and distance
  ``min(d / goal_scale, 1)``; per neighbour slot ``dx, dy`` in the robot frame
  over ``neighbor_scale`` (clipped), ``cos, sin`` of the relative heading and the
  mask; each lidar range over ``lidar_range``. The absolute pose (indices 0-2)
  is dropped, so one network serves every workspace of the training mix.
* **Actions** (:func:`to_box`): the network's mean ``a`` ``(2,)`` is *clipped* to
  ``[-1, 1]`` (what SB3 does to a Box action) and mapped affinely onto the robot's
  own ``U``: ``u = low + (a + 1) / 2 (high - low)``. Deterministic: the mean is used,
  no sampling.

The checkpoint a :class:`PPOPolicy` loads by default is an ``.npz`` in the
project's numpy format, with the actor's weights and its feature settings
(:func:`export_actor` writes it from an SB3 model), so acting needs numpy only:
no torch import, no torch threads, a few microseconds per robot, and no code
from the file is ever run. The SB3 ``.zip`` is shipped beside it for users who
want to resume training or use SB3's own ``predict``. ``PPOPolicy`` loads a
``.zip`` (the shipped one, or a model you trained) only with ``trusted=True``:
SB3 unpickles it, which runs any code the file holds; see
:mod:`controllers.baselines.ppo_checkpoint`, which also converts a trusted zip
to the numpy format once.

The pieces live in :mod:`controllers.baselines.ppo_actor` (features, actor,
action map) and :mod:`controllers.baselines.ppo_checkpoint` (files); their
names are re-exported here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from controllers.baselines.ppo_actor import (
    Actor,
    ObservationFeatures,
    RawObservations,
    to_box,
)
from controllers.baselines.ppo_checkpoint import (
    FORMAT,
    actor_from_sb3,
    convert_checkpoint,
    export_actor,
    features_for_env,
    load_actor,
)

CHECKPOINT_DIR = Path(__file__).parent / "checkpoints"
DEFAULT_CHECKPOINT = CHECKPOINT_DIR / "ppo_zonoenv.npz"

__all__ = [
    "CHECKPOINT_DIR",
    "DEFAULT_CHECKPOINT",
    "FORMAT",
    "Actor",
    "ObservationFeatures",
    "PPOPolicy",
    "RawObservations",
    "actor_from_sb3",
    "convert_checkpoint",
    "export_actor",
    "load_actor",
    "to_box",
]


class PPOPolicy:
    """A :class:`~controllers.base.Policy`: the shared PPO actor for every robot.

    Args:
        checkpoint: a checkpoint in the numpy format (``.npz``); default the shipped
            ``controllers/baselines/checkpoints/ppo_zonoenv.npz``. An SB3 ``.zip`` (the
            shipped one or a model you trained, e.g. through
            :class:`~controllers.baselines.vec_env.ParallelVecEnv`) needs ``trusted=True``.
        trusted: allow an SB3 ``.zip``. SB3 loads it by unpickling, and unpickling runs
            whatever code the file holds, so pass True only for a file you made or
            trust; without it a ``.zip`` raises
            :class:`~controllers.errors.UntrustedCheckpointError`. Loading one needs the
            ``rl`` extra (``pip install 'zonoenv[rl]'``). A ``.zip`` needs no features
            file: without a JSON beside it the features are derived from the env at
            ``reset`` (see :mod:`controllers.baselines.ppo_checkpoint`).

    Attributes:
        actor: the network.
        features: its observation features (None until ``reset`` for a ``.zip``
            without a features JSON); the env must have their K, L and lidar range
            (checked at ``reset``).
        meta: what the checkpoint records about its training.

    Raises:
        CheckpointNotFoundError, CheckpointError, UntrustedCheckpointError,
        DependencyNotInstalled: see :func:`load_actor`.
    """

    def __init__(self, checkpoint: str | Path | None = None, trusted: bool = False):
        self.checkpoint = Path(checkpoint) if checkpoint is not None else DEFAULT_CHECKPOINT
        self.actor, self.features, self.meta = load_actor(self.checkpoint, trusted=trusted)
        self._derived = self.features is None
        self._env: Any = None

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Check the env's observation layout and read the robots' input bounds."""
        if self._derived:
            self.features = features_for_env(self.actor, env, str(self.checkpoint))
        self.features.check_env(env)
        robots = env.scenario.robots
        self._low = np.array([[r.v_range[0], r.omega_range[0]] for r in robots])
        self._high = np.array([[r.v_range[1], r.omega_range[1]] for r in robots])
        self._index = {a: i for i, a in enumerate(env.possible_agents)}
        self._env = env

    def act(self, observations: dict, infos: dict) -> dict[str, np.ndarray]:
        """Network inputs ``(2,)`` float64 for every live agent; zero (in U) before its start."""
        if self._env is None:
            raise RuntimeError("PPOPolicy: act() called before reset()")
        live = set(self._env.agents)
        agents = [a for a in observations if a in live]
        if not agents:
            return {}
        rows = np.array([self._index[a] for a in agents], dtype=np.intp)
        lo, hi = self._low[rows], self._high[rows]
        u = np.minimum(np.maximum(0.0, lo), hi)
        active = np.array([bool(infos[a]["active"]) for a in agents], dtype=bool)
        if active.any():
            k = np.flatnonzero(active)
            obs = np.stack([observations[agents[i]] for i in k])
            a = self.actor(self.features(obs))
            u[k] = to_box(a, lo[k], hi[k])
        return dict(zip(agents, u, strict=True))
