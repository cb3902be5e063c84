"""Policies that drive zonoenv fleets: the paper's abstraction-based controller and baselines.

Every policy implements :class:`controllers.base.Policy`.
"""

from __future__ import annotations

from controllers.base import Policy, run_episode

__all__ = ["Policy", "run_episode"]
