"""zonoenv: a fleet of unicycle robots with reach-avoid tasks, as a PettingZoo environment.

Quick use::

    import zonoenv
    env = zonoenv.parallel_env(scenario="paper")
    observations, infos = env.reset(seed=0)

``zonoenv.env(...)`` is the AEC form; it is always this factory function (the
module that defines it is :mod:`zonoenv.environment`). Size and range limits of
scenarios are in :mod:`zonoenv.limits`.

The environment never imports the ``controllers`` package.
"""

from __future__ import annotations

from zonoenv.errors import (
    ActionError,
    DependencyNotInstalled,
    EnvStateError,
    OptionError,
    ScenarioError,
    ZonoEnvError,
)
from zonoenv.scenario import RobotSpec, Scenario, dump, load
from zonoenv.scenarios import circle_swap, random_scenario

__version__ = "0.1.0"

# The environment (gymnasium, pettingzoo, pymunk) is imported on first use, so
# that importing the package (and the CLI) stays light.
# No submodule is named like an export, so importing one never rebinds a name here.
_ENV_EXPORTS = {
    "ZonoEnv": "zonoenv.environment",
    "parallel_env": "zonoenv.environment",
    "ZonoAECEnv": "zonoenv.aec",
    "env": "zonoenv.aec",
}
_VECTOR_EXPORTS = ("VectorZonoEnv", "vector_env")  # the batched env, zonoenv.vector


def __getattr__(name: str) -> object:
    if name in _ENV_EXPORTS:
        import importlib

        value = getattr(importlib.import_module(_ENV_EXPORTS[name]), name)
        globals()[name] = value
        return value
    if name in _VECTOR_EXPORTS:
        import importlib

        value = getattr(importlib.import_module("zonoenv.vector"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'zonoenv' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_ENV_EXPORTS) | set(_VECTOR_EXPORTS))


__all__ = [
    "ActionError",
    "DependencyNotInstalled",
    "EnvStateError",
    "OptionError",
    "RobotSpec",
    "Scenario",
    "ScenarioError",
    "VectorZonoEnv",
    "ZonoAECEnv",
    "ZonoEnv",
    "ZonoEnvError",
    "__version__",
    "circle_swap",
    "dump",
    "env",
    "load",
    "parallel_env",
    "random_scenario",
    "vector_env",
]
