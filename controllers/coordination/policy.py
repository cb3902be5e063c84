"""Where :class:`AbstractionController` used to live: it is in
:mod:`controllers.policies.abstraction` now (beside ``OfflineController``); this
name keeps ``from controllers.coordination.policy import AbstractionController``
working.
"""

from __future__ import annotations

from controllers.policies.abstraction import AbstractionController

__all__ = ["AbstractionController"]
