"""The paper's online half: prediction, detection (Alg. 3), local search (11), REG/DET (Alg. 4).

Names are imported on first use, so that light modules (``geometry``, used by
``controllers.abstraction.grid``) import without the whole online controller.
"""

from __future__ import annotations

from controllers._lazy import lazy_exports

_EXPORTS = {"AbstractionController": "controllers.policies.abstraction"}

__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_exports("controllers.coordination", _EXPORTS, globals())
