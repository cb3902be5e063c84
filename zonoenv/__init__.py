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

__all__ = [
    "ActionError",
    "DependencyNotInstalled",
    "EnvStateError",
    "RobotSpec",
    "Scenario",
    "ScenarioError",
    "ZonoEnvError",
    "__version__",
    "circle_swap",
    "dump",
    "load",
    "random_scenario",
]
