"""Policies that drive zonoenv fleets: the paper's abstraction-based controller and baselines.

Every policy implements :class:`controllers.base.Policy`:

* :class:`AbstractionController` — the paper's REG/DET online coordination on
  top of the offline controllers (Sections III and IV);
* :class:`OfflineController` — the offline controllers alone (the paper's dotted curves);
* baselines in :mod:`controllers.baselines`.
"""

from __future__ import annotations

from controllers.abstraction.offline_policy import OfflineController
from controllers.base import Policy, run_episode
from controllers.coordination.policy import AbstractionController

__all__ = ["AbstractionController", "OfflineController", "Policy", "run_episode"]
