"""The PPO actor as numpy: the observation features it reads, its MLP and its action map.

See :mod:`controllers.baselines.ppo` for how training and acting use them.
:class:`RawObservations` is the identity for a network trained on the env's
observations as they are (no :class:`ObservationFeatures`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike, NDArray

_ACTIVATIONS = {"Tanh": np.tanh, "ReLU": lambda x: np.maximum(x, 0.0)}


@dataclass(frozen=True)
class ObservationFeatures:
    """The map from a robot's env observation to the network's input (see the module).

    Args:
        k_neighbors: K, neighbour slots in the env observation.
        n_lidar: L, lidar rays in the env observation.
        lidar_range: [m] the env's lidar range.
        goal_scale: [m] goal distances are divided by this and capped at 1.
        neighbor_scale: [m] neighbour offsets are divided by this and clipped to ``[-1, 1]``.
        task_states: size of the one-hot automaton state an env with LTLf tasks appends
            to its observation (its ``task_obs_states``; 0 for reach-avoid envs); passed
            through as the last features.
    """

    k_neighbors: int = 4
    n_lidar: int = 16
    lidar_range: float = 3.0
    goal_scale: float = 5.0
    neighbor_scale: float = 1.5
    task_states: int = 0

    def __post_init__(self) -> None:
        for name in ("k_neighbors", "n_lidar", "task_states"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                raise ValueError(f"ObservationFeatures: {name} must be an integer >= 0, got {v!r}")
        for name in ("lidar_range", "goal_scale", "neighbor_scale"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise ValueError(f"ObservationFeatures: {name} must be positive, got {v!r}")

    @classmethod
    def for_env(cls, env: Any, **scales: float) -> ObservationFeatures:
        """The features of a zonoenv env's observation layout (its K, L and lidar range)."""
        tasks = int(getattr(env, "task_states", 0))
        return cls(
            int(env.k_neighbors), int(env.n_lidar), float(env.lidar_range), task_states=tasks,
            **scales,
        )  # fmt: skip

    @property
    def obs_dim(self) -> int:
        """Size of the env observation these features read: ``5 + 4 K + L (+ S)``."""
        return 5 + 4 * self.k_neighbors + self.n_lidar + self.task_states

    @property
    def dim(self) -> int:
        """Size of the feature vector: ``3 + 5 K + L (+ S)``."""
        return 3 + 5 * self.k_neighbors + self.n_lidar + self.task_states

    @property
    def space(self) -> spaces.Box:
        """The feature space, ``Box(-1, 1, (dim,), float32)``."""
        return spaces.Box(-1.0, 1.0, (self.dim,), dtype=np.float32)

    def check_env(self, env: Any) -> None:
        """Raise ValueError unless ``env``'s observation layout is the one these features read."""
        tasks = int(getattr(env, "task_states", 0))
        got = (int(env.k_neighbors), int(env.n_lidar), float(env.lidar_range), tasks)
        want = (self.k_neighbors, self.n_lidar, self.lidar_range, getattr(self, "task_states", 0))
        if got != want:
            raise ValueError(
                "ObservationFeatures: the env's (k_neighbors, n_lidar, lidar_range, task states) "
                f"{got} differ from the network's {want}; make the env with those options"
            )

    def __call__(self, obs: ArrayLike) -> NDArray[np.float32]:
        """Features ``(m, dim)`` float32 of env observations ``(m, obs_dim)``."""
        o = np.asarray(obs, dtype=np.float64)
        if o.ndim != 2 or o.shape[1] != self.obs_dim:
            raise ValueError(
                f"ObservationFeatures: observations must have shape (m, {self.obs_dim}), "
                f"got {o.shape}"
            )
        m, k = len(o), self.k_neighbors
        out = np.empty((m, self.dim), dtype=np.float32)
        g = o[:, 3:5]
        d = np.hypot(g[:, 0], g[:, 1])
        safe = np.where(d > 1e-9, d, 1.0)
        out[:, 0] = np.where(d > 1e-9, g[:, 0] / safe, 1.0)
        out[:, 1] = np.where(d > 1e-9, g[:, 1] / safe, 0.0)
        out[:, 2] = np.minimum(d / self.goal_scale, 1.0)
        if k:
            nb = o[:, 5 : 5 + 4 * k].reshape(m, k, 4)
            mask = nb[..., 3]
            f = np.empty((m, k, 5))
            f[..., :2] = np.clip(nb[..., :2] / self.neighbor_scale, -1.0, 1.0)
            f[..., 2] = np.cos(nb[..., 2]) * mask
            f[..., 3] = np.sin(nb[..., 2]) * mask
            f[..., 4] = mask
            out[:, 3 : 3 + 5 * k] = f.reshape(m, 5 * k)
        n_l = self.n_lidar
        if n_l:
            lidar = o[:, 5 + 4 * k : 5 + 4 * k + n_l]
            out[:, 3 + 5 * k : 3 + 5 * k + n_l] = np.clip(lidar / self.lidar_range, 0.0, 1.0)
        if self.task_states:
            out[:, 3 + 5 * k + n_l :] = o[:, 5 + 4 * k + n_l :]
        return out


def to_box(a: ArrayLike, low: ArrayLike, high: ArrayLike) -> NDArray[np.float64]:
    """Map network actions onto boxes: clip to ``[-1, 1]``, then affinely onto ``[low, high]``.

    Args:
        a: ``(m, 2)`` actions.
        low: ``(m, 2)`` or ``(2,)`` lower bounds.
        high: same shape as ``low``, upper bounds.

    Returns:
        ``(m, 2)`` float64 inputs, inside ``[low, high]``.
    """
    a = np.clip(np.asarray(a, dtype=np.float64), -1.0, 1.0)
    low = np.asarray(low, dtype=np.float64)
    high = np.asarray(high, dtype=np.float64)
    u = low + (a + 1.0) * 0.5 * (high - low)
    return np.minimum(np.maximum(u, low), high)


class Actor:
    """The deterministic actor (an MLP's mean action) as numpy arrays.

    Args:
        weights: the layers' ``(out, in)`` weight matrices, hidden layers first, the
            action layer last.
        biases: their ``(out,)`` biases.
        activation: ``"Tanh"`` or ``"ReLU"`` (after every hidden layer).
    """

    def __init__(self, weights: list[NDArray], biases: list[NDArray], activation: str):
        if activation not in _ACTIVATIONS:
            raise ValueError(
                f"Actor: activation must be one of {list(_ACTIVATIONS)}, got {activation!r}"
            )
        if not weights or len(weights) != len(biases):
            raise ValueError("Actor: needs one bias per weight matrix, at least one layer")
        for k in range(1, len(weights)):
            if weights[k].shape[1] != weights[k - 1].shape[0]:
                raise ValueError(f"Actor: layer {k} does not fit layer {k - 1}")
        self.weights = [np.asarray(w, dtype=np.float32) for w in weights]
        self.biases = [np.asarray(b, dtype=np.float32) for b in biases]
        self.activation = activation
        self._act = _ACTIVATIONS[activation]

    @property
    def in_dim(self) -> int:
        """Input size."""
        return int(self.weights[0].shape[1])

    def __call__(self, x: ArrayLike) -> NDArray[np.float32]:
        """Mean actions ``(m, out)`` of inputs ``(m, in_dim)``."""
        h = np.asarray(x, dtype=np.float32)
        last = len(self.weights) - 1
        for k, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = h @ w.T + b
            if k < last:
                h = self._act(h)
        return h


@dataclass(frozen=True)
class RawObservations:
    """The identity features: a network that reads the env's observation as it is.

    Args:
        k_neighbors: K, neighbour slots in the env observation.
        n_lidar: L, lidar rays in the env observation.
        lidar_range: [m] the env's lidar range.
    """

    k_neighbors: int = 4
    n_lidar: int = 16
    lidar_range: float = 3.0

    @classmethod
    def for_env(cls, env: Any) -> RawObservations:
        """The raw observation layout of a zonoenv env."""
        return cls(int(env.k_neighbors), int(env.n_lidar), float(env.lidar_range))

    @property
    def obs_dim(self) -> int:
        """Size of the env observation: ``5 + 4 K + L``."""
        return 5 + 4 * self.k_neighbors + self.n_lidar

    @property
    def dim(self) -> int:
        """Size of the network input: the observation's."""
        return self.obs_dim

    def check_env(self, env: Any) -> None:
        """Raise ValueError unless ``env``'s observation layout is this one."""
        ObservationFeatures.check_env(self, env)  # same three fields

    def __call__(self, obs: ArrayLike) -> NDArray[np.float32]:
        """The observations ``(m, obs_dim)`` as float32."""
        o = np.asarray(obs, dtype=np.float32)
        if o.ndim != 2 or o.shape[1] != self.obs_dim:
            raise ValueError(
                f"RawObservations: observations must have shape (m, {self.obs_dim}), got {o.shape}"
            )
        return o
