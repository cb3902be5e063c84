"""``ParallelVecEnv``: PettingZoo ParallelEnvs as one SB3 ``VecEnv``, one slot per robot.

Why not SuperSuit's ``pettingzoo_env_to_vec_env_v1`` + ``black_death_v3``:
with the installed SuperSuit 3.11 its black-death wrapper ends an episode only
when every agent is *both* terminated and truncated (``terminations &
truncations``), so once all robots of a zonoenv episode reach their goals it
steps an env with no live agents and zonoenv raises; it also reports no
per-robot ``done`` (a robot that reaches its goal keeps bootstrapping), has no
notion of a robot that has not started yet, and needs every env to have the
same number of agents, which a mix of scenarios does not.

Slots. Env ``k`` with ``n_k`` possible agents owns ``n_k`` consecutive slots,
fixed for the whole run (``num_envs = sum n_k``). A slot is *real* while its
robot is live and active; otherwise (not started yet, finished, or its episode
over) it is *padding*: zero observation, zero reward, its action ignored (the
robot is sent zero clipped into its U, which an inactive robot ignores anyway).

Episodes, per slot, as SB3 expects them (``done`` with ``infos[i]
["terminal_observation"]`` and the next episode's first observation returned):

* a real robot's episode ends when it terminates (goal or contact) or is
  truncated (time limit; ``"TimeLimit.truncated"`` then lets PPO bootstrap);
  its info carries ``"episode"`` (``r``, ``l``, ``t``, as SB3's ``Monitor``) and
  ``"is_success"`` (reached its goal), so SB3's ``ep_rew_mean`` and success rate
  are per robot;
* a stretch of padding is its own episode of zero reward, ended (``done``, zero
  terminal observation, no bootstrap) when the robot starts or the env resets,
  so padding never bootstraps from a real value and real episodes never from
  padding.

An env whose agents are all done is reset at once, by calling its factory
again: a factory may return the same env object (a fixed scenario) or a new
one (a new random layout each episode), with the same number of agents.
Episode seeds come from ``np.random.SeedSequence([seed, k, episode])`` once
:meth:`seed` (SB3 calls it with PPO's ``seed``) or the ``seed`` argument set a
base seed; without one the envs continue their own streams.

Observations are ``features(obs)`` when ``features`` is given (e.g.
:class:`~controllers.baselines.ppo.ObservationFeatures`), else the raw
observation (then every env must have the same observation size). Actions are
in ``Box(-1, 1, (2,))`` and mapped onto each robot's own U by
:func:`~controllers.baselines.ppo.to_box`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from controllers.baselines.ppo import to_box

EnvFactory = Callable[[], Any]


class _Group:
    """One ParallelEnv behind a run of slots, and the episode state of those slots."""

    def __init__(self, factory: EnvFactory, first: int):
        self.factory = factory
        self.first = first
        self.env = factory()
        self.names: list[str] = list(self.env.possible_agents)
        self.n = len(self.names)
        self.episodes = 0
        self.real = np.zeros(self.n, dtype=bool)  # slot holds a live, active robot
        self.ret = np.zeros(self.n)  # real episode return so far
        self.length = np.zeros(self.n, dtype=np.int64)
        self.t0 = time.perf_counter()

    def bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        robots = self.env.scenario.robots
        low = np.array([[r.v_range[0], r.omega_range[0]] for r in robots])
        high = np.array([[r.v_range[1], r.omega_range[1]] for r in robots])
        return low, high


class ParallelVecEnv(VecEnv):
    """A stable-baselines3 ``VecEnv`` with one slot per robot of several ParallelEnvs.

    Args:
        env_factories: one zero-argument callable per ParallelEnv, called at every
            episode start (see the module docstring); each must keep returning envs
            with the same ``possible_agents`` count.
        features: maps ``(m, obs_dim)`` env observations to ``(m, F)`` network inputs
            and has a ``space`` (a Box of shape ``(F,)``); None for raw observations.
        seed: base seed of the episode seeds (None: see :meth:`seed`).

    Raises:
        ValueError: no factories, an env without agents, or raw observations of
            different sizes.
    """

    def __init__(
        self,
        env_factories: Sequence[EnvFactory],
        features: Any | None = None,
        seed: int | None = None,
    ):
        if not env_factories:
            raise ValueError("ParallelVecEnv: env_factories must not be empty")
        self.features = features
        self.groups: list[_Group] = []
        first = 0
        for factory in env_factories:
            g = _Group(factory, first)
            if g.n == 0:
                raise ValueError("ParallelVecEnv: an env has no possible agents")
            self.groups.append(g)
            first += g.n
        self._slot_group = np.concatenate([np.full(g.n, k) for k, g in enumerate(self.groups)])
        if features is not None:
            obs_space = features.space
        else:
            dims = {g.env.observation_space(g.names[0]).shape for g in self.groups}
            if len(dims) != 1:
                raise ValueError(
                    f"ParallelVecEnv: raw observations differ in shape {sorted(dims)}; "
                    "pass features"
                )
            obs_space = spaces.Box(-np.inf, np.inf, dims.pop(), dtype=np.float32)
        self._base_seed = seed
        self._actions: NDArray[np.float64] | None = None
        super().__init__(first, obs_space, spaces.Box(-1.0, 1.0, (2,), dtype=np.float32))

    # ------------------------------------------------------------------ VecEnv API

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Set the base seed of the episode seeds (used from the next :meth:`reset` on)."""
        if seed is None:
            seed = int(np.random.default_rng().integers(0, np.iinfo(np.uint32).max))
        self._base_seed = int(seed)
        self._seeds = [self._base_seed + i for i in range(self.num_envs)]
        return self._seeds

    def reset(self) -> NDArray[np.float32]:
        """Start a new episode in every env (fresh factories); ``(num_envs, F)`` observations."""
        obs = np.zeros((self.num_envs, *self.observation_space.shape), dtype=np.float32)
        for k, g in enumerate(self.groups):
            g.episodes = 0
            g.env = g.factory()
            self._start(k, g, obs)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Store ``(num_envs, 2)`` actions in ``[-1, 1]`` for :meth:`step_wait`."""
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, 2):
            raise ValueError(
                f"ParallelVecEnv: actions must have shape ({self.num_envs}, 2), got {a.shape}"
            )
        self._actions = a

    def step_wait(self) -> VecEnvStepReturn:
        """Step every env once; returns ``(obs, rewards, dones, infos)`` per slot."""
        if self._actions is None:
            raise RuntimeError("ParallelVecEnv: step_wait() without step_async()")
        actions, self._actions = self._actions, None
        n = self.num_envs
        obs = np.zeros((n, *self.observation_space.shape), dtype=np.float32)
        rewards = np.zeros(n, dtype=np.float32)
        dones = np.zeros(n, dtype=bool)
        infos: list[dict] = [{} for _ in range(n)]
        for k, g in enumerate(self.groups):
            self._step_group(k, g, actions[g.first : g.first + g.n], obs, rewards, dones, infos)
        return obs, rewards, dones, infos

    def close(self) -> None:
        """Close every env."""
        for g in self.groups:
            g.env.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The attribute of the env behind each selected slot."""
        return [getattr(self._env_of(i), attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set the attribute on the env behind each selected slot."""
        for i in self._get_indices(indices):
            setattr(self._env_of(i), attr_name, value)

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        """Call the method of the env behind each selected slot."""
        return [
            getattr(self._env_of(i), method_name)(*method_args, **method_kwargs)
            for i in self._get_indices(indices)
        ]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        """Always False: the slots are robots of PettingZoo envs, not wrapped Gymnasium envs."""
        return [False for _ in self._get_indices(indices)]

    # ------------------------------------------------------------------ internals

    def _env_of(self, slot: int) -> Any:
        return self.groups[int(self._slot_group[slot])].env

    def _features(self, raw: list[np.ndarray]) -> NDArray[np.float32]:
        x = np.stack(raw).astype(np.float32)
        return x if self.features is None else self.features(x)

    def _episode_seed(self, k: int, episode: int) -> int | None:
        if self._base_seed is None:
            return None
        return int(np.random.SeedSequence([self._base_seed, k, episode]).generate_state(1)[0])

    def _start(self, k: int, g: _Group, obs: NDArray[np.float32]) -> None:
        """Reset group ``g`` (its env already made) and write its slots' first observations."""
        if len(g.env.possible_agents) != g.n:
            raise ValueError(
                f"ParallelVecEnv: env {k}'s factory returned {len(g.env.possible_agents)} "
                f"agents, it had {g.n}"
            )
        g.names = list(g.env.possible_agents)
        g.low, g.high = g.bounds()
        raw, infos = g.env.reset(seed=self._episode_seed(k, g.episodes))
        g.episodes += 1
        g.real[:] = [bool(infos[a]["active"]) for a in g.names]
        g.ret[:] = 0.0
        g.length[:] = 0
        g.t0 = time.perf_counter()
        idx = np.flatnonzero(g.real)
        if len(idx):
            obs[g.first + idx] = self._features([raw[g.names[i]] for i in idx])

    def _step_group(
        self,
        k: int,
        g: _Group,
        actions: NDArray[np.float64],
        obs: NDArray[np.float32],
        rewards: NDArray[np.float32],
        dones: NDArray[np.bool_],
        infos: list[dict],
    ) -> None:
        env, names, f = g.env, g.names, g.first
        live = env.agents
        stop = np.minimum(np.maximum(0.0, g.low), g.high)
        u = np.where(g.real[:, None], to_box(actions, g.low, g.high), stop)
        index = {a: i for i, a in enumerate(names)}
        raw, rew, term, trunc, info = env.step({a: u[index[a]] for a in live})
        now = time.perf_counter()
        new_real = np.zeros(g.n, dtype=bool)
        live_after = set(env.agents)
        to_feature: list[int] = []
        terminal: list[int] = []
        for a in live:
            i = index[a]
            ended = bool(term[a]) or bool(trunc[a])
            if g.real[i]:
                r = float(rew[a])
                rewards[f + i] = r
                g.ret[i] += r
                g.length[i] += 1
                if ended:
                    dones[f + i] = True
                    terminal.append(i)
                    infos[f + i] = {
                        "TimeLimit.truncated": bool(trunc[a]) and not bool(term[a]),
                        "is_success": bool(info[a]["reached"]),
                        "episode": {
                            "r": float(g.ret[i]),
                            "l": int(g.length[i]),
                            "t": round(now - g.t0, 6),
                        },
                    }
                else:
                    new_real[i] = True
                    to_feature.append(i)
            elif a in live_after and bool(info[a]["active"]):  # padding ends: the robot starts
                dones[f + i] = True
                infos[f + i] = {"terminal_observation": np.zeros_like(obs[0])}
                new_real[i] = True
                to_feature.append(i)
        if terminal:
            feats = self._features([raw[names[i]] for i in terminal])
            for q, i in enumerate(terminal):
                infos[f + i]["terminal_observation"] = feats[q]
        if to_feature:
            obs[f + np.array(to_feature)] = self._features([raw[names[i]] for i in to_feature])
        g.real = new_real
        if not env.agents:  # episode over: padding episodes end too, then a fresh start
            for i in range(g.n):
                if not dones[f + i]:
                    dones[f + i] = True
                    infos[f + i] = {"terminal_observation": np.zeros_like(obs[0])}
            obs[f : f + g.n] = 0.0
            g.env = g.factory()
            self._start(k, g, obs)
