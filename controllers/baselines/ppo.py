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

The checkpoint a :class:`PPOPolicy` loads is an ``.npz`` with the actor's weights
and its feature settings (:func:`export_actor` writes it from an SB3 model), so
acting needs numpy only: no torch import, no torch threads, a few microseconds
per robot. The SB3 ``.zip`` is shipped beside it for users who want to resume
training or use SB3's own ``predict``; ``PPOPolicy`` loads that too (then it
imports torch once, to read the weights).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike, NDArray

CHECKPOINT_DIR = Path(__file__).parent / "checkpoints"
DEFAULT_CHECKPOINT = CHECKPOINT_DIR / "ppo_zonoenv.npz"
FORMAT = "zonoenv-ppo-actor/1"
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
    """

    k_neighbors: int = 4
    n_lidar: int = 16
    lidar_range: float = 3.0
    goal_scale: float = 5.0
    neighbor_scale: float = 1.5

    def __post_init__(self) -> None:
        for name in ("k_neighbors", "n_lidar"):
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
        return cls(int(env.k_neighbors), int(env.n_lidar), float(env.lidar_range), **scales)

    @property
    def obs_dim(self) -> int:
        """Size of the env observation these features read: ``5 + 4 K + L``."""
        return 5 + 4 * self.k_neighbors + self.n_lidar

    @property
    def dim(self) -> int:
        """Size of the feature vector: ``3 + 5 K + L``."""
        return 3 + 5 * self.k_neighbors + self.n_lidar

    @property
    def space(self) -> spaces.Box:
        """The feature space, ``Box(-1, 1, (dim,), float32)``."""
        return spaces.Box(-1.0, 1.0, (self.dim,), dtype=np.float32)

    def check_env(self, env: Any) -> None:
        """Raise ValueError unless ``env``'s observation layout is the one these features read."""
        got = (int(env.k_neighbors), int(env.n_lidar), float(env.lidar_range))
        want = (self.k_neighbors, self.n_lidar, self.lidar_range)
        if got != want:
            raise ValueError(
                "ObservationFeatures: the env's (k_neighbors, n_lidar, lidar_range) "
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
        if self.n_lidar:
            lidar = o[:, 5 + 4 * k :]
            out[:, 3 + 5 * k :] = np.clip(lidar / self.lidar_range, 0.0, 1.0)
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


def actor_from_sb3(model: Any) -> Actor:
    """The deterministic actor of an SB3 PPO model with an ``MlpPolicy`` (Box actions).

    Raises:
        ValueError: for a policy this module cannot run (not an MLP of Linear layers and
            one activation type, or a features extractor that is not a plain flatten).
    """
    import torch.nn as nn
    from stable_baselines3.common.torch_layers import FlattenExtractor

    policy = model.policy
    if not isinstance(policy.features_extractor, FlattenExtractor) and not isinstance(
        getattr(policy, "pi_features_extractor", None), FlattenExtractor
    ):
        raise ValueError("actor_from_sb3: only the default FlattenExtractor is supported")
    weights, biases, acts = [], [], set()
    for layer in policy.mlp_extractor.policy_net:
        if isinstance(layer, nn.Linear):
            weights.append(layer.weight.detach().cpu().numpy())
            biases.append(layer.bias.detach().cpu().numpy())
        else:
            acts.add(type(layer).__name__)
    head = policy.action_net
    if not isinstance(head, nn.Linear):
        raise ValueError(f"actor_from_sb3: action_net must be Linear, got {type(head).__name__}")
    weights.append(head.weight.detach().cpu().numpy())
    biases.append(head.bias.detach().cpu().numpy())
    if len(acts) > 1:
        raise ValueError(f"actor_from_sb3: one activation type expected, got {sorted(acts)}")
    return Actor(weights, biases, acts.pop() if acts else "Tanh")


def export_actor(
    model: Any, path: str | Path, features: ObservationFeatures, meta: dict | None = None
) -> Path:
    """Write the actor of an SB3 PPO model and its features as a ``.npz`` checkpoint.

    Args:
        model: the trained SB3 PPO model.
        path: target file (``.npz``).
        features: the features it was trained on.
        meta: extra JSON-serialisable facts to keep (command, seed, steps, ...).

    Returns:
        The path written.
    """
    actor = actor_from_sb3(model)
    config = {
        "format": FORMAT,
        "activation": actor.activation,
        "features": asdict(features),
        "meta": meta or {},
    }
    arrays = {f"w{k}": w for k, w in enumerate(actor.weights)}
    arrays.update({f"b{k}": b for k, b in enumerate(actor.biases)})
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, config=np.array(json.dumps(config)), **arrays)
    return path


def load_actor(path: str | Path) -> tuple[Actor, ObservationFeatures, dict]:
    """Read a checkpoint: an ``.npz`` from :func:`export_actor` or an SB3 PPO ``.zip``.

    A ``.zip`` needs its features in a JSON beside it (same stem, ``.json``, key
    ``"features"``), as ``examples/train_ppo.py`` writes.

    Returns:
        ``(actor, features, meta)``.

    Raises:
        FileNotFoundError: no such file.
        ValueError: a file that is not such a checkpoint.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"PPOPolicy: checkpoint {path} does not exist")
    if path.suffix == ".zip":
        from stable_baselines3 import PPO

        sidecar = path.with_suffix(".json")
        if not sidecar.is_file():
            raise ValueError(f"PPOPolicy: {path} needs its features in {sidecar}")
        info = json.loads(sidecar.read_text(encoding="utf-8"))
        model = PPO.load(path, device="cpu")
        return actor_from_sb3(model), ObservationFeatures(**info["features"]), info
    try:
        with np.load(path, allow_pickle=False) as data:
            config = json.loads(str(data["config"]))
            if config.get("format") != FORMAT:
                raise ValueError(f"format {config.get('format')!r}, expected {FORMAT!r}")
            n = sum(1 for k in data.files if k.startswith("w"))
            weights = [data[f"w{k}"] for k in range(n)]
            biases = [data[f"b{k}"] for k in range(n)]
        actor = Actor(weights, biases, config["activation"])
        features = ObservationFeatures(**config["features"])
    except (KeyError, ValueError, TypeError, OSError) as err:
        raise ValueError(f"PPOPolicy: {path} is not a zonoenv PPO checkpoint ({err})") from None
    if actor.in_dim != features.dim:
        raise ValueError(
            f"PPOPolicy: {path}: the network takes {actor.in_dim} inputs, its features give "
            f"{features.dim}"
        )
    return actor, features, config.get("meta", {})


class PPOPolicy:
    """A :class:`~controllers.base.Policy`: the shared PPO actor for every robot.

    Args:
        checkpoint: an ``.npz`` (or SB3 ``.zip``, see :func:`load_actor`); default the
            shipped ``controllers/baselines/checkpoints/ppo_zonoenv.npz``.

    Attributes:
        actor: the network.
        features: its observation features; the env must have their K, L and lidar
            range (checked at ``reset``).
        meta: what the checkpoint records about its training.
    """

    def __init__(self, checkpoint: str | Path | None = None):
        self.checkpoint = Path(checkpoint) if checkpoint is not None else DEFAULT_CHECKPOINT
        self.actor, self.features, self.meta = load_actor(self.checkpoint)
        self._env: Any = None

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Check the env's observation layout and read the robots' input bounds."""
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
