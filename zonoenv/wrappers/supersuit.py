"""SuperSuit's standard route to stable-baselines3, with the dead-agent handling fixed.

The usual recipe is ``black_death_v3(env)`` then ``pettingzoo_env_to_vec_env_v1``
then ``concat_vec_envs_v1(..., base_class="stable_baselines3")``. With SuperSuit
3.11 it crashes on zonoenv: ``black_death_v3`` ends an episode only when every
agent is terminated *and* truncated (``terminations & truncations``), so after
every robot has reached its goal (terminated, not truncated) it steps an env
with no live agents and zonoenv raises ``EnvStateError: step() called with no
live agents``. It also never tells the learner that one robot's episode ended.

:class:`BlackDeath` replaces ``black_death_v3`` (the other two SuperSuit
wrappers are used as they are). Every possible agent stays in ``agents`` for
the whole episode, so the vector has one fixed slot per robot:

* a live robot gets the env's observation, reward, flags and info;
* a robot that terminates or is truncated reports that step's flags (plus
  ``"terminal_observation"`` and, for a time limit, ``"TimeLimit.truncated"`` in
  its info, as SB3 reads them), then is *padding*: zero observation, zero
  reward, empty info, action ignored;
* when the env has no live agent left, every robot reports done at once (a
  padding robot as terminated, so nothing bootstraps from a zero observation),
  which is what makes SuperSuit's vector env reset.

``unit_actions=True`` gives every agent ``Box(-1, 1, (2,))`` mapped affinely
onto its own input box ``U`` (``u = low + (a + 1) / 2 (high - low)``), for
fleets whose robots have different ``U`` (SuperSuit needs one action space)
and for Gaussian policies centred at 0. Actions outside the box are not
clipped: the env raises :class:`~zonoenv.errors.ActionError` (SB3 clips its
Box actions before stepping).

:func:`sb3_vec_env` builds the whole SuperSuit chain in one call.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo.utils.wrappers import BaseParallelWrapper

from zonoenv.errors import DependencyNotInstalled, EnvStateError

_UNIT = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)


class BlackDeath(BaseParallelWrapper):
    """A ParallelEnv whose agents never leave before the episode ends (see the module).

    Args:
        env: a zonoenv ParallelEnv (or a wrapper of one) with Box observation spaces.
        unit_actions: expose ``Box(-1, 1, (2,))`` actions mapped onto each robot's ``U``.

    Raises:
        TypeError: an observation space that is not a Box.
    """

    def __init__(self, env: Any, unit_actions: bool = False):
        super().__init__(env)
        self.possible_agents = list(env.possible_agents)
        self.metadata = getattr(env, "metadata", {})
        self.unit_actions = bool(unit_actions)
        for a in self.possible_agents:
            space = env.observation_space(a)
            if not isinstance(space, spaces.Box):
                raise TypeError(f"BlackDeath: observation_space({a!r}) must be a Box, got {space}")
        self._zero = {
            a: np.zeros(env.observation_space(a).shape, env.observation_space(a).dtype)
            for a in self.possible_agents
        }
        self.agents: list[str] = []
        self._live: set[str] = set()

    def observation_space(self, agent: str) -> spaces.Space:
        """The env's observation space of ``agent``."""
        return self.env.observation_space(agent)

    def action_space(self, agent: str) -> spaces.Space:
        """``Box(-1, 1, (2,))`` with ``unit_actions``, else the env's action space."""
        return _UNIT if self.unit_actions else self.env.action_space(agent)

    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        """Reset the env; every possible agent is in :attr:`agents` (zero obs if not live)."""
        obs, infos = self.env.reset(seed=seed, options=options)
        self.agents = list(self.possible_agents)
        self._live = set(self.env.agents)
        out = {a: obs[a] if a in obs else self._zero[a] for a in self.agents}
        return out, {a: infos.get(a, {}) for a in self.agents}

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Step the live robots; padding for the others; all done once none is live.

        Raises:
            EnvStateError: ``step`` after the episode ended (call ``reset``).
            KeyError: a live robot without an action.
        """
        if not self.agents:
            raise EnvStateError("BlackDeath: step() after the episode ended; call reset()")
        live = list(self.env.agents)
        missing = [a for a in live if a not in actions]
        if missing:
            raise KeyError(f"BlackDeath: no action for live agents {missing}")
        act = {a: self._to_env(a, actions[a]) for a in live}
        obs, rew, term, trunc, info = self.env.step(act)
        over = not self.env.agents
        o, r, te, tr, inf = {}, {}, {}, {}, {}
        for a in self.agents:
            if a in self._live:
                o[a] = obs[a]
                r[a] = float(rew[a])
                te[a], tr[a] = bool(term[a]), bool(trunc[a])
                inf[a] = dict(info[a])
                if te[a] or tr[a]:
                    inf[a]["terminal_observation"] = obs[a]
                    if tr[a] and not te[a]:
                        inf[a]["TimeLimit.truncated"] = True
            else:  # padding; its own episode ends (terminated, no bootstrap) with the env's
                o[a], r[a], te[a], tr[a], inf[a] = self._zero[a], 0.0, over, False, {}
        self._live = set(self.env.agents)
        if over:
            self.agents = []
        return o, r, te, tr, inf

    def _to_env(self, agent: str, action: Any) -> np.ndarray:
        if not self.unit_actions:
            return action
        space = self.env.action_space(agent)
        a = np.asarray(action, dtype=np.float64)
        return space.low + (a + 1.0) * 0.5 * (space.high.astype(np.float64) - space.low)


def black_death(env: Any, unit_actions: bool = False) -> BlackDeath:
    """Drop-in replacement of SuperSuit's ``black_death_v3`` for zonoenv (see the module)."""
    return BlackDeath(env, unit_actions=unit_actions)


def sb3_vec_env(
    env: Any, num_vec_envs: int = 1, num_cpus: int = 0, unit_actions: bool = True
) -> Any:
    """``env`` as an SB3 ``VecEnv`` through SuperSuit, one slot per robot and copy.

    ``black_death(env)`` -> ``supersuit.pettingzoo_env_to_vec_env_v1`` ->
    ``supersuit.concat_vec_envs_v1(..., base_class="stable_baselines3")``.

    Args:
        env: a zonoenv ParallelEnv.
        num_vec_envs: copies of the env (``num_envs = num_vec_envs * len(possible_agents)``).
        num_cpus: worker processes (0: all copies in this process).
        unit_actions: see :class:`BlackDeath` (on by default: what SB3's PPO expects).

    Raises:
        DependencyNotInstalled: SuperSuit is not installed.
        ValueError: ``num_vec_envs < 1`` or ``num_cpus < 0``.
    """
    if int(num_vec_envs) < 1:
        raise ValueError(f"sb3_vec_env: num_vec_envs must be >= 1, got {num_vec_envs!r}")
    if int(num_cpus) < 0:
        raise ValueError(f"sb3_vec_env: num_cpus must be >= 0, got {num_cpus!r}")
    try:
        import supersuit as ss
    except ImportError:
        raise DependencyNotInstalled(
            "sb3_vec_env needs SuperSuit: pip install 'zonoenv[supersuit]'"
        ) from None
    venv = ss.pettingzoo_env_to_vec_env_v1(black_death(env, unit_actions=unit_actions))
    venv = ss.concat_vec_envs_v1(venv, int(num_vec_envs), num_cpus=int(num_cpus))
    return _seedable_sb3(venv)


def _seedable_sb3(venv: Any) -> Any:
    """SuperSuit's SB3 wrapper around ``venv``, plus the ``seed`` that SB3 calls.

    SB3's ``PPO(..., seed=s)`` calls ``venv.seed(s)``, which SuperSuit 3.11's
    vector envs lack (``AttributeError``); here the seed is kept and passed to
    the next ``reset`` (copy ``i`` gets ``s + i``, later episodes continue the
    envs' own streams).
    """
    from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

    class SeededSB3VecEnv(SB3VecEnvWrapper):
        _next_seed: int | None = None

        def seed(self, seed: int | None = None) -> list[int | None]:
            self._next_seed = seed
            return [None if seed is None else seed + i for i in range(self.num_envs)]

        def reset(self, seed: int | None = None, options: dict | None = None) -> np.ndarray:
            if seed is not None:
                self._next_seed = seed
            seed, self._next_seed = self._next_seed, None
            observations, self.reset_infos = self.venv.reset(seed=seed, options=options)
            return observations

    return SeededSB3VecEnv(venv)
