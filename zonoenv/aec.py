"""The AEC form of the environment: PettingZoo's ``parallel_to_aec`` of :class:`ZonoEnv`.

:func:`env` (also ``zonoenv.env``) builds it; each agent's action is checked at its
own ``step``, so a bad one fails for the agent that gave it.
"""

from __future__ import annotations

from typing import Any

from pettingzoo import AECEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from zonoenv.environment import ZonoEnv
from zonoenv.errors import ActionError
from zonoenv.scenario import Scenario


class ZonoAECEnv(parallel_to_aec_wrapper):
    """PettingZoo's ``parallel_to_aec`` conversion of :class:`ZonoEnv`, checking each
    agent's action at its own ``step``.

    A bad action raises :class:`~zonoenv.errors.ActionError` at once, for the
    agent that gave it, and is not stored: the env is unchanged and the same
    agent may retry. A finished agent's action must be ``None``.
    """

    def step(self, action: Any) -> None:
        agent = self.agent_selection
        if self.terminations.get(agent) or self.truncations.get(agent):
            if action is not None:
                raise ActionError(f"{agent}: is finished; its action must be None, got {action!r}")
        else:
            self.env.check_action(agent, action)
        super().step(action)


def env(
    scenario: str | Scenario = "paper", render_mode: str | None = None, **options: Any
) -> AECEnv:
    """The environment as a PettingZoo AEC env (:class:`ZonoAECEnv` of :class:`ZonoEnv`)."""
    return OrderEnforcingWrapper(ZonoAECEnv(ZonoEnv(scenario, render_mode, **options)))


__all__ = ["ZonoAECEnv", "env"]
