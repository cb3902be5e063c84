"""Where :class:`OfflineController` used to live; it is :mod:`controllers.policies.offline` now.

Kept so that ``from controllers.abstraction.offline_policy import OfflineController``
still works; new code imports it from :mod:`controllers.policies` (or :mod:`controllers`).
"""

from __future__ import annotations

from controllers.policies.offline import OfflineController

__all__ = ["OfflineController"]
