"""zonoenv: a fleet of unicycle robots with reach-avoid tasks, as a PettingZoo environment.

Quick use::

    import zonoenv
    env = zonoenv.parallel_env(scenario="paper")
    observations, infos = env.reset(seed=0)

The environment never imports the ``controllers`` package.
"""

from __future__ import annotations

from zonoenv.errors import (
    ActionError,
    DependencyNotInstalled,
    EnvStateError,
    ScenarioError,
    ZonoEnvError,
)
from zonoenv.scenario import RobotSpec, Scenario, dump, load
from zonoenv.scenarios import circle_swap, random_scenario

__version__ = "0.1.0"

# The environment (gymnasium, pettingzoo, pymunk) is imported on first use, so
# that importing the package (and the CLI) stays light.
_ENV_EXPORTS = ("ZonoEnv", "env", "parallel_env")


def __getattr__(name: str) -> object:
    if name in _ENV_EXPORTS:
        import importlib

        module = importlib.import_module("zonoenv.env")
        value = getattr(module, name)
        globals()[name] = value  # also replaces the submodule attribute ``env`` by the function
        return value
    raise AttributeError(f"module 'zonoenv' has no attribute {name!r}")


__all__ = [
    "ActionError",
    "DependencyNotInstalled",
    "EnvStateError",
    "RobotSpec",
    "Scenario",
    "ScenarioError",
    "ZonoEnv",
    "ZonoEnvError",
    "__version__",
    "circle_swap",
    "dump",
    "env",
    "load",
    "parallel_env",
    "random_scenario",
]
