"""Where the copies of a vector env get their layouts: fixed scenarios or generators.

A copy's scenario is either *fixed* (a shipped name such as ``"paper"``, a
path, a :class:`~zonoenv.scenario.Scenario`, or a generator with its ``seed``
given) or a *generator* with no ``seed`` (``"random:n_robots=10"``): such a
copy gets a new layout at every reset. Each layout is held by a
:class:`~zonoenv.environment.ZonoEnv` (never stepped) whose
:class:`~zonoenv.sim.state.FleetLayout` (start poses, bounds, edges in normal
form, goals) and pymunk world the vector env reads, so that both share one
definition of every quantity.

Seeds of a generator copy follow :mod:`zonoenv.layout_stream`, the rule the
ParallelEnv follows too: its reset seed ``s`` (see
:meth:`zonoenv.vector.VectorZonoEnv.reset`) seeds ``np.random.default_rng(s)``;
every reset of the copy then draws two integers in ``[0, 2**31 - 1)`` from it,
the layout seed and the episode seed: the episode is exactly
``parallel_env(f"{spec},seed={layout_seed}", **options).reset(seed=episode_seed)``,
and so ``parallel_env(spec, **options)`` reset with ``seed=s``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from zonoenv import limits
from zonoenv.environment import ZonoEnv
from zonoenv.errors import OptionError, ScenarioError
from zonoenv.layout_stream import SEED_HIGH as _SEED_HIGH
from zonoenv.layout_stream import is_generator, seeded
from zonoenv.scenario import Scenario
from zonoenv.sim.state import PAIR_BYTES


def check_sizes(num_envs: Any, max_robots: Any) -> None:
    """Raise OptionError for a ``num_envs`` or ``max_robots`` that is not a usable size.

    Both must be integers >= 1 (numpy integers count; a float such as 4.7 is not
    rounded), ``num_envs <= max_envs`` and ``max_robots <= max_robots`` of
    :mod:`zonoenv.limits`, and the copies' pairwise arrays, about
    ``num_envs * 40 * max_robots^2`` bytes, within ``max_env_bytes``; checked before
    any copy or array is made. ``max_robots=None`` passes (it is the largest copy's).
    """
    for name, value in (("num_envs", num_envs), ("max_robots", max_robots)):
        if value is None and name == "max_robots":
            continue
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
            raise OptionError(f"vector_env: {name} must be an integer >= 1, got {value!r}")
        if value < 1:
            raise OptionError(f"vector_env: {name} must be an integer >= 1, got {value!r}")
    limits.check_option("vector_env", "num_envs", int(num_envs), "max_envs")
    if max_robots is None:
        return
    limits.check_option("vector_env", "max_robots", int(max_robots), "max_robots")
    need = int(num_envs) * PAIR_BYTES * int(max_robots) ** 2
    lim = limits.current().max_env_bytes
    if need > lim:
        raise OptionError(
            f"vector_env: num_envs={num_envs!r} copies of max_robots={max_robots!r} robots "
            f"need about {need / 2**30:.3g} GiB of pairwise arrays, more than the limit of "
            f"{lim / 2**30:.3g} GiB (zonoenv.limits max_env_bytes)"
        )


class Layouts:
    """The scenario of every copy and the (shared where fixed) ZonoEnv holding each layout.

    Args:
        scenario: one spec for every copy, or a sequence of ``num_envs`` specs.
        num_envs: number of copies.
        options: ZonoEnv options (checked by the ZonoEnv constructor).

    Raises:
        OptionError: ``num_envs`` not a positive integer, or a sequence of the wrong length.
        ScenarioError: a bad scenario; TypeError / OptionError: bad options.
    """

    def __init__(self, scenario: Any, num_envs: int, options: dict[str, Any]) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
            raise OptionError(f"vector_env: num_envs must be a positive integer, got {num_envs!r}")
        if num_envs < 1:
            raise OptionError(f"vector_env: num_envs must be a positive integer, got {num_envs!r}")
        if isinstance(scenario, (str, Scenario)) or not isinstance(scenario, Sequence):
            specs = [scenario] * int(num_envs)
        else:
            specs = list(scenario)
            if len(specs) != num_envs:
                raise OptionError(
                    f"vector_env: got {len(specs)} scenarios for num_envs={num_envs}; "
                    "give one scenario or one per copy"
                )
        self.options = dict(options)
        self.specs = specs
        self.generator = np.array([is_generator(s) for s in specs], dtype=bool)
        self._fixed: dict[Any, ZonoEnv] = {}
        # the layout of each copy: fixed ones now, generators a probe (seed 0) for the sizes
        self.envs: list[ZonoEnv] = [self.fixed(s) for s in specs]
        self.rngs: list[np.random.Generator | None] = [None] * len(specs)

    def fixed(self, spec: Any) -> ZonoEnv:
        """The ZonoEnv of a fixed spec (or a generator's seed-0 probe), made once."""
        key = spec if isinstance(spec, str) else id(spec)
        env = self._fixed.get(key)
        if env is None:
            env = _without_tasks(ZonoEnv(spec, None, **self.options))
            env.world.reset()  # the pymunk space, for start-noise redraws and sweeps
            self._fixed[key] = env
        return env

    def seed_generator(self, c: int, seed: int | None) -> None:
        """Seed copy ``c``'s layout stream (None: from entropy)."""
        self.rngs[c] = np.random.default_rng(seed)

    def next_layout(self, c: int) -> int:
        """Make generator copy ``c``'s next layout; return the episode seed drawn with it."""
        rng = self.rngs[c]
        if rng is None:
            rng = self.rngs[c] = np.random.default_rng()
        layout_seed, episode_seed = (int(x) for x in rng.integers(0, _SEED_HIGH, 2))
        spec = seeded(self.specs[c], layout_seed)
        try:
            env = _without_tasks(ZonoEnv(spec, None, **self.options))
        except ScenarioError:
            raise
        self.envs[c] = env  # its pymunk space is built only if start noise needs it
        return episode_seed


def _without_tasks(env: ZonoEnv) -> ZonoEnv:
    """``env``, unless a robot of its scenario has an LTLf task, which the vector env's
    compiled step does not follow yet.

    Raises:
        ScenarioError: naming the first robot with a task.
    """
    for i, r in enumerate(env.scenario.robots):
        if r.task is not None:
            raise ScenarioError(
                f"robots[{i}].task",
                r.task,
                "is an LTLf task, which the vector env does not support yet; use "
                "zonoenv.parallel_env (or controllers.baselines.vec_env.ParallelVecEnv for SB3)",
            )
    return env


__all__ = ["Layouts", "check_sizes", "is_generator", "seeded"]
