"""Policies that drive zonoenv fleets: the paper's abstraction-based controller and baselines.

Every policy implements :class:`controllers.base.Policy`:

* :class:`AbstractionController` — the paper's REG/DET online coordination on
  top of the offline controllers (Sections III and IV);
* :class:`OfflineController` — the offline controllers alone (the paper's dotted curves);
* baselines in :mod:`controllers.baselines`.

Names are imported on first use, so that ``zonoenv synth`` and other light
commands do not pay for the whole package.
"""

from __future__ import annotations

from controllers._lazy import lazy_exports

_EXPORTS = {
    "AbstractionController": "controllers.policies",
    "OfflineController": "controllers.policies",
    "Policy": "controllers.base",
    "run_episode": "controllers.base",
}

__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_exports("controllers", _EXPORTS, globals())
