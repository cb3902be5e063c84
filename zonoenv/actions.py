"""The actions of a step: checked against the live agents and their bounds, as one array.

:class:`LiveActions` holds what the checks of one set of live agents need (their
names and input bounds); :class:`zonoenv.environment.ZonoEnv` makes a new one
whenever agents finish. Bad input raises :class:`~zonoenv.errors.ActionError`
naming the agent, the field and the value, before anything changes.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from zonoenv.errors import ActionError
from zonoenv.sim.kernels import in_bounds
from zonoenv.sim.state import FleetLayout
from zonoenv.validation import check_action_value, check_bounds


class LiveActions:
    """The checks of the actions of the live robots ``rows``.

    Args:
        layout: the fleet's input bounds.
        possible_agents: every agent's name, in robot order.
        index: agent name -> robot index (every agent).
        rows: ``(m,)`` the live robots, increasing.
        clip: clip out-of-bound values (``clip_actions``) instead of raising.

    Attributes:
        agents: the live agents' names, in ``rows`` order.
    """

    def __init__(
        self,
        layout: FleetLayout,
        possible_agents: list[str],
        index: dict[str, int],
        rows: NDArray[np.intp],
        clip: bool,
    ) -> None:
        self.agents = [possible_agents[i] for i in rows.tolist()]
        self._known = index
        self._live = set(self.agents)
        self._clip = clip
        self._lo, self._hi = layout.u_low[rows], layout.u_high[rows]
        self._check_lo, self._check_hi = layout.u_check_low[rows], layout.u_check_high[rows]

    def __contains__(self, agent: object) -> bool:
        return agent in self._live

    def parse(self, actions: Any) -> tuple[NDArray[np.float64], NDArray[np.bool_] | None]:
        """Check ``{agent: (v, omega)}``; return the ``(m, 2)`` inputs and the clipped mask."""
        if not isinstance(actions, dict):
            raise ActionError(
                f"ZonoEnv.step: actions must be a dict {{agent: (v, omega)}}, "
                f"got {type(actions).__name__}"
            )
        if actions.keys() != self._live:
            self.explain_keys(actions)
        agents = self.agents
        values = [actions[a] for a in agents]
        for a, val in zip(agents, values, strict=True):
            if type(val) is not np.ndarray or val.shape != (2,) or val.dtype.kind not in "fiu":
                check_action_value(a, val)
        u = np.array(values, dtype=np.float64)
        lo, hi = self._lo, self._hi
        if in_bounds(u, lo, hi):  # also rejects NaN
            return u, None
        clipped = check_bounds(agents, u, lo, hi, self._check_lo, self._check_hi, self._clip)
        np.minimum(np.maximum(u, lo, out=u), hi, out=u)
        return u, clipped

    def check_one(self, agent: str, action: Any) -> None:
        """Raise ActionError unless ``action`` is valid for the live ``agent``."""
        if agent not in self._live:
            self.explain_keys({agent: action})
        check_action_value(agent, action)
        u = np.array(action, dtype=np.float64).reshape(1, 2)
        a = self.agents.index(agent)
        sl = slice(a, a + 1)
        check_bounds(
            [agent], u, self._lo[sl], self._hi[sl], self._check_lo[sl], self._check_hi[sl],
            self._clip,
        )  # fmt: skip

    def explain_keys(self, actions: dict) -> None:
        """Raise the ActionError that says which agent is unknown, finished or missing."""
        for a in actions:
            if a not in self._known:
                raise ActionError(f"ZonoEnv.step: unknown agent {a!r} (agents: {self.agents})")
            if a not in self._live:
                raise ActionError(f"ZonoEnv.step: agent {a!r} is finished and takes no action")
        missing = [a for a in self.agents if a not in actions]
        raise ActionError(f"ZonoEnv.step: missing action for live agent(s) {missing}")


__all__ = ["LiveActions"]
