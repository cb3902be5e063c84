"""The paper's controller as policies (:class:`controllers.base.Policy`), one file each.

* :class:`OfflineController` (:mod:`.offline`): every robot follows its offline
  controller (Section III) and ignores the others: the paper's dotted curves;
* :class:`AbstractionController` (:mod:`.abstraction`): the REG/DET online
  coordination (Section IV, Alg. 3-4) on top of the offline controllers.

The offline and online halves they drive are :mod:`controllers.abstraction` and
:mod:`controllers.coordination`. Names are imported on first use.
"""

from __future__ import annotations

from controllers._lazy import lazy_exports

_EXPORTS = {
    "AbstractionController": "controllers.policies.abstraction",
    "OfflineController": "controllers.policies.offline",
}

__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_exports("controllers.policies", _EXPORTS, globals())
