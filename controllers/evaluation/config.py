"""A sweep's settings, checked, and the episodes they name.

The episodes of a sweep are every ``(scenario, policy, index)`` with
``index < episodes``, seeded by :func:`~controllers.evaluation.episodes.episode_seed`.
They are listed (and reported) scenario by scenario, policy by policy, index
by index; the order they *run* in is :mod:`~controllers.evaluation.scheduling`'s.

Episode variation (defaults): start-pose noise of std 0.02 m, 0.02 m,
0.02 rad, redrawn by the env where it would overlap (``start_noise``), and
start times moved by up to 0.5 s either way (``start_time_jitter``); for
``random`` scenarios also the layout. Collisions: ``"stop"`` is the env's
default, the usual choice of the literature: a robot that touches anything
stops there, counts as failed, and stays as an obstacle for the others;
``"continue"`` (``terminate_on_collision=False``) lets it go on and counts
each new contact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from controllers.evaluation.episodes import EpisodeSpec, episode_seed, resolve_scenario
from controllers.evaluation.errors import BenchError
from controllers.evaluation.policies import POLICIES, make_policy, parse_spec, policy_factory

COLLISION_MODES = ("stop", "continue")
DEFAULT_START_NOISE = (0.02, 0.02, 0.02)  # [m, m, rad] std
DEFAULT_START_TIME_JITTER = 0.5  # [s]


@dataclass(frozen=True)
class SweepConfig:
    """What to run.

    Attributes:
        scenarios: scenario labels (``zonoenv.scenario.load`` names, inline forms, paths).
        policies: policy names (:mod:`controllers.evaluation.policies`).
        episodes: K, episodes per scenario and policy.
        seed: S, the sweep's seed.
        workers: W, worker processes or Ray CPUs (None: all CPUs / the cluster's).
        backend: ``"process"`` or ``"ray"``.
        address: Ray cluster address (None: start a local Ray).
        start_noise: std of the start-pose noise ``(x [m], y [m], theta [rad])``.
        start_time_jitter: [s] start times move by up to this either way.
        max_cycles: truncate episodes after this many steps (None: the scenario's max_time).
        collisions: ``"stop"`` or ``"continue"`` (see the module docstring).
        trajectories: store the trajectories of the first this many episodes
            of every scenario and policy (for the figures).
        stall_steps: the window of the stall (deadlock) test, in steps.
        retry_errors: rerun episodes whose stored record is an error.
        clip_actions: the env clips out-of-bound actions instead of raising
            (``zonoenv.parallel_env(clip_actions=True)``); part of the env options.
    """

    scenarios: tuple[str, ...]
    policies: tuple[str, ...]
    episodes: int = 20
    seed: int = 0
    workers: int | None = None
    backend: str = "process"
    address: str | None = None
    start_noise: tuple[float, float, float] = DEFAULT_START_NOISE
    start_time_jitter: float = DEFAULT_START_TIME_JITTER
    max_cycles: int | None = None
    collisions: str = "stop"
    trajectories: int = 1
    stall_steps: int = 10
    retry_errors: bool = False
    clip_actions: bool = False

    def validate(self, load: bool = True) -> None:
        """Check every setting; with ``load``, also that scenarios load and policies import.

        Raises:
            BenchError: naming the option and the bad value.
        """
        _positive_int("--episodes", self.episodes)
        _positive_int("--seed", self.seed, least=0)
        if self.workers is not None:
            _positive_int("--workers", self.workers)
        if self.backend not in ("process", "ray"):
            raise BenchError(f"--backend must be 'process' or 'ray', got {self.backend!r}")
        if self.address and self.backend != "ray":
            raise BenchError(
                f"--address {self.address!r} needs --backend ray, got --backend {self.backend!r}"
            )
        if not isinstance(self.clip_actions, bool):
            raise BenchError(f"clip_actions must be True or False, got {self.clip_actions!r}")
        if self.collisions not in COLLISION_MODES:
            raise BenchError(f"--collisions must be 'stop' or 'continue', got {self.collisions!r}")
        noise = tuple(self.start_noise)
        if len(noise) != 3 or not all(_finite_nonneg(v) for v in noise):
            raise BenchError(
                f"--start-noise must be 3 finite numbers >= 0 (x m, y m, theta rad), got {noise!r}"
            )
        if not _finite_nonneg(self.start_time_jitter):
            raise BenchError(
                "--start-time-jitter must be a finite number >= 0 [s], "
                f"got {self.start_time_jitter!r}"
            )
        if self.max_cycles is not None:
            _positive_int("--max-cycles", self.max_cycles)
        _positive_int("--trajectories", self.trajectories, least=0)
        _positive_int("--stall-steps", self.stall_steps)
        for option, names in (("--scenarios", self.scenarios), ("--policies", self.policies)):
            if not names:
                raise BenchError(f"{option} must name at least one, got {list(names)!r}")
            dup = sorted({n for n in names if list(names).count(n) > 1})
            if dup:
                raise BenchError(f"{option} names {dup!r} more than once")
        if not load:
            return
        import zonoenv
        from zonoenv.errors import ZonoEnvError

        for label in self.scenarios:
            try:
                scenario = resolve_scenario(label, episode_seed(self.seed, label, 0))
                zonoenv.parallel_env(scenario, **self.env_options())  # env-level limits too
            except (ZonoEnvError, OSError, ValueError, OverflowError, RecursionError) as err:
                raise BenchError(
                    f"--scenarios: {label!r} does not load: {type(err).__name__}: {err}"
                    if not isinstance(err, ZonoEnvError)
                    else f"--scenarios: {label!r} does not load: {err}"
                ) from None
        for name in self.policies:
            policy_factory(name)
            if parse_spec(name).kwargs != _builtin_kwargs(name):
                make_policy(name)  # the factory checks keyword values it got from the spec

    def env_options(self) -> dict[str, Any]:
        """The ``zonoenv.parallel_env`` options of every episode."""
        options: dict[str, Any] = {
            "start_noise": [float(v) for v in self.start_noise],
            "start_time_jitter": float(self.start_time_jitter),
            "terminate_on_collision": self.collisions == "stop",
        }
        if self.max_cycles is not None:
            options["max_cycles"] = int(self.max_cycles)
        if self.clip_actions:  # only when set: folders of earlier sweeps keep their manifest
            options["clip_actions"] = True
        return options

    def manifest(self) -> dict[str, Any]:
        """What stored episodes depend on (a resumed sweep must match it)."""
        return {
            "seed": self.seed,
            "env_options": self.env_options(),
            "stall_steps": self.stall_steps,
        }

    def specs(self) -> list[EpisodeSpec]:
        """Every episode of the sweep, scenario by scenario, policy by policy, index by index."""
        options = tuple(
            sorted(
                (k, tuple(v) if isinstance(v, list) else v) for k, v in self.env_options().items()
            )
        )
        return [
            EpisodeSpec(
                scenario=scenario,
                policy=policy,
                index=index,
                seed=episode_seed(self.seed, scenario, index),
                env_options=options,
                stall_steps=self.stall_steps,
                keep_trajectory=index < self.trajectories,
            )
            for scenario in self.scenarios
            for policy in self.policies
            for index in range(self.episodes)
        ]


def _builtin_kwargs(name: str) -> dict[str, Any]:
    """The keyword arguments a built-in name brings by itself ({} for other specs)."""
    entry = POLICIES.get(name.partition(":")[0].strip())
    return dict(entry.kwargs) if entry is not None else {}


def _positive_int(option: str, value: Any, least: int = 1) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < least:
        raise BenchError(f"{option} must be an integer >= {least}, got {value!r}")


def _finite_nonneg(value: Any) -> bool:
    return (
        isinstance(value, (int, float))
        and not isinstance(value, bool)
        and math.isfinite(value)
        and value >= 0
    )


def split_names(values: list[str] | str | None) -> tuple[str, ...]:
    """Comma lists of scenario or policy labels, keeping inline parameters together.

    ``"paper,random:n_robots=10,seed=3"`` is ``("paper", "random:n_robots=10,seed=3")``:
    an item with ``=`` and no ``:`` continues the previous label's parameters.
    The option may be given several times (a list).
    """
    if values is None:
        return ()
    if isinstance(values, str):
        values = [values]
    out: list[str] = []
    for value in values:
        for item in (s.strip() for s in value.split(",")):
            if not item:
                continue
            if "=" in item and ":" not in item and out and ":" in out[-1]:
                out[-1] = f"{out[-1]},{item}"
            else:
                out.append(item)
    return tuple(out)


__all__ = [
    "COLLISION_MODES",
    "DEFAULT_START_NOISE",
    "DEFAULT_START_TIME_JITTER",
    "SweepConfig",
    "split_names",
]
