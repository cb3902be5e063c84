"""``VectorVecEnv``: a :func:`zonoenv.vector_env` as one SB3 ``VecEnv``, one slot per robot.

The batched counterpart of :class:`~controllers.baselines.vec_env.ParallelVecEnv`,
with the same slot semantics, computed on arrays instead of per agent in
Python:

* Slots: copy ``c`` of the vector env owns ``n_c`` consecutive slots (its
  robots; a generator copy keeps the robot count of its first layout, a later
  layout with fewer robots pads the rest), fixed for the whole run. A slot is
  *real* while its robot is live and started, otherwise *padding*: zero
  observation, zero reward, action ignored (the robot gets zero clipped into
  its ``U``, which a robot not started ignores).
* A real robot's episode ends at its termination or truncation (``done``,
  ``infos[s]["terminal_observation"]``, ``"TimeLimit.truncated"``,
  ``"is_success"`` and ``"episode"`` as SB3's ``Monitor`` writes it); a stretch
  of padding is its own zero-reward episode, ended with a zero terminal
  observation when the robot starts or the copy resets.
* A copy whose robots are all done is reset in the same step (the vector env
  runs with ``autoreset_mode="disabled"``), so the slot's next observation is
  the new episode's first, as SB3 expects.

Observations are ``features(obs)`` (e.g.
:class:`~controllers.baselines.ppo.ObservationFeatures`) or the raw
observation; actions are in ``Box(-1, 1, (2,))``, mapped onto each robot's
own ``U`` by :func:`~controllers.baselines.ppo.to_box`.

Seeds: :meth:`VectorVecEnv.seed` (SB3 calls it with PPO's ``seed``) or the
``seed`` argument: the next :meth:`reset` seeds copy ``c`` with ``seed + c``;
later episodes continue each copy's stream (see :mod:`zonoenv.vector`).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from controllers.baselines.ppo import to_box


class VectorVecEnv(VecEnv):
    """A stable-baselines3 ``VecEnv`` with one slot per robot of a zonoenv vector env.

    Args:
        venv: a :class:`zonoenv.vector.VectorZonoEnv` made with
            ``autoreset_mode="disabled"`` (see :meth:`from_scenarios`).
        features: maps ``(m, obs_dim)`` observations to ``(m, F)`` network inputs
            and has a ``space``; None for raw observations.
        seed: seed of the first :meth:`reset` (None: see :meth:`seed`).

    Raises:
        ValueError: a vector env with another autoreset mode.
    """

    def __init__(self, venv: Any, features: Any | None = None, seed: int | None = None):
        if venv.autoreset_mode != "disabled":
            raise ValueError(
                "VectorVecEnv: make the vector env with autoreset_mode='disabled' "
                f"(got {venv.autoreset_mode!r}); this adapter resets copies itself"
            )
        self.venv = venv
        self.features = features
        a = venv.a
        n_max = venv.max_robots
        counts = a.n.copy()
        self.slot_copy = np.repeat(np.arange(venv.num_envs), counts)
        self.slot_robot = np.concatenate([np.arange(k) for k in counts])
        self.slot_flat = self.slot_copy * n_max + self.slot_robot
        self._first = np.concatenate([[0], np.cumsum(counts)[:-1]])
        if features is not None:
            obs_space = features.space
        else:
            obs_space = spaces.Box(-np.inf, np.inf, (venv.obs_dim,), dtype=np.float32)
        self._dim = obs_space.shape[0]
        self._base_seed = seed
        self._actions: NDArray[np.float64] | None = None
        s = len(self.slot_flat)
        self.real = np.zeros(s, dtype=bool)
        self.ret = np.zeros(s)
        self.length = np.zeros(s, dtype=np.int64)
        self.t0 = np.zeros(venv.num_envs)
        super().__init__(s, obs_space, spaces.Box(-1.0, 1.0, (2,), dtype=np.float32))

    @classmethod
    def from_scenarios(
        cls,
        scenarios: Sequence[Any],
        copies: int = 1,
        features: Any | None = None,
        seed: int | None = None,
        **options: Any,
    ) -> VectorVecEnv:
        """``copies`` copies of each scenario in one vector env (scenario-major order)."""
        from zonoenv.vector import vector_env

        specs = [s for s in scenarios for _ in range(copies)]
        venv = vector_env(specs, len(specs), autoreset_mode="disabled", **options)
        return cls(venv, features=features, seed=seed)

    # ------------------------------------------------------------------ VecEnv API

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Set the seed of the next :meth:`reset` (copy ``c`` gets ``seed + c``)."""
        if seed is None:
            seed = int(np.random.default_rng().integers(0, np.iinfo(np.uint32).max))
        self._base_seed = int(seed)
        return [self._base_seed + int(c) for c in self.slot_copy]

    def reset(self) -> NDArray[np.float32]:
        """Start a new episode in every copy; ``(num_envs, F)`` observations."""
        obs, info = self.venv.reset(seed=self._base_seed)
        self._base_seed = None  # later resets continue the copies' streams
        out = np.zeros((self.num_envs, self._dim), dtype=np.float32)
        self.ret[:] = 0.0
        self.length[:] = 0
        self.t0[:] = time.perf_counter()
        self._start(np.ones(self.num_envs, dtype=bool), obs, info, out)
        self._reset_seeds()
        self._reset_options()
        return out

    def step_async(self, actions: np.ndarray) -> None:
        """Store ``(num_envs, 2)`` actions in ``[-1, 1]`` for :meth:`step_wait`."""
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, 2):
            raise ValueError(
                f"VectorVecEnv: actions must have shape ({self.num_envs}, 2), got {a.shape}"
            )
        self._actions = a

    def step_wait(self) -> VecEnvStepReturn:
        """Step every copy once; returns ``(obs, rewards, dones, infos)`` per slot."""
        if self._actions is None:
            raise RuntimeError("VectorVecEnv: step_wait() without step_async()")
        actions, self._actions = self._actions, None
        v, flat = self.venv, self.slot_flat
        lo = v.a.lo.reshape(-1, 2)[flat]
        hi = v.a.hi.reshape(-1, 2)[flat]
        u = np.where(self.real[:, None], to_box(actions, lo, hi), np.clip(0.0, lo, hi))
        full = np.zeros((v.num_envs * v.max_robots, 2))
        full[flat] = u
        obs, rew, term, trunc, info = v.step(full.reshape(v.num_envs, v.max_robots, 2))
        now = time.perf_counter()
        s = self.num_envs
        mask = info["mask"].reshape(-1)[flat]
        live = info["live"].reshape(-1)[flat]
        started = info["started"].reshape(-1)[flat]
        term_s, trunc_s = term.reshape(-1)[flat], trunc.reshape(-1)[flat]
        ended = term_s | trunc_s
        real = self.real & mask
        rewards = np.where(real, rew.reshape(-1)[flat], 0.0).astype(np.float32)
        self.ret += np.where(real, rew.reshape(-1)[flat], 0.0)
        self.length += real
        finish = real & ended
        pad_end = ~self.real & mask & live & started
        new_real = (real & ~ended) | pad_end
        dones = finish | pad_end
        infos: list[dict] = [{} for _ in range(s)]
        out = np.zeros((s, self._dim), dtype=np.float32)
        raw = obs.reshape(-1, v.obs_dim)
        reached = info["reached"].reshape(-1)[flat]
        zero = np.zeros(self._dim, dtype=np.float32)
        need = np.flatnonzero(finish | new_real)  # one features call for both uses
        feats = self._features(raw[flat[need]]) if len(need) else out[:0]
        row = np.empty(s, dtype=np.intp)
        row[need] = np.arange(len(need))
        idx = np.flatnonzero(finish)
        for i in idx.tolist():
            c = self.slot_copy[i]
            infos[i] = {
                "TimeLimit.truncated": bool(trunc_s[i]) and not bool(term_s[i]),
                "is_success": bool(reached[i]),
                "episode": {
                    "r": float(self.ret[i]),
                    "l": int(self.length[i]),
                    "t": round(now - self.t0[c], 6),
                },
                "terminal_observation": feats[row[i]],
            }
        self.ret[idx] = 0.0
        self.length[idx] = 0
        for i in np.flatnonzero(pad_end).tolist():
            infos[i] = {"terminal_observation": zero.copy()}
        keep = np.flatnonzero(new_real)
        if len(keep):
            out[keep] = feats[row[keep]]
        self.real = new_real
        over = v.a.n_rows == 0  # copies whose episode is over: fresh starts
        if over.any():
            slot_over = over[self.slot_copy]
            for i in np.flatnonzero(slot_over & ~dones).tolist():
                infos[i] = {"terminal_observation": zero.copy()}
            dones |= slot_over
            out[slot_over] = 0.0
            self.ret[slot_over] = 0.0
            self.length[slot_over] = 0
            self.t0[over] = now
            obs_r, info_r = v.reset(options={"reset_mask": over})
            self._start(slot_over, obs_r, info_r, out)
        return out, rewards, dones, infos

    def close(self) -> None:
        """Close the vector env."""
        self.venv.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The vector env's attribute, once per selected slot."""
        return [getattr(self.venv, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set the attribute on the vector env (shared by every slot)."""
        for _ in self._get_indices(indices):
            setattr(self.venv, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **kwargs: Any
    ) -> list[Any]:
        """Call the vector env's method once per selected slot."""
        return [
            getattr(self.venv, method_name)(*method_args, **kwargs)
            for _ in self._get_indices(indices)
        ]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        """Always False: the slots are robots of a vector env, not wrapped Gymnasium envs."""
        return [False for _ in self._get_indices(indices)]

    # ------------------------------------------------------------------ internals

    def _features(self, raw: NDArray[np.float32]) -> NDArray[np.float32]:
        return raw.astype(np.float32) if self.features is None else self.features(raw)

    def _start(
        self, slots: NDArray[np.bool_], obs: NDArray, info: dict, out: NDArray[np.float32]
    ) -> None:
        """Slots of freshly reset copies: real where the robot has started; observations."""
        flat = self.slot_flat
        real = slots & info["started"].reshape(-1)[flat]
        self.real[slots] = real[slots]
        idx = np.flatnonzero(real)
        if len(idx):
            out[idx] = self._features(obs.reshape(-1, self.venv.obs_dim)[flat[idx]])


__all__ = ["VectorVecEnv"]
