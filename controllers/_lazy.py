"""Lazy package exports (PEP 562): names imported from their modules on first use.

So that ``zonoenv synth`` and other light commands do not import the whole
package (torch, numba, networkx ...) just to reach one function.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any


def lazy_exports(
    package: str, exports: dict[str, str], namespace: dict[str, Any]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The ``__getattr__`` and ``__dir__`` of a package with lazy exports.

    Args:
        package: the package's name (for the error message).
        exports: ``{name: module}``, where each exported name is defined.
        namespace: the package's ``globals()``; a name is cached there on first use.
    """

    def __getattr__(name: str) -> Any:
        if name in exports:
            value = getattr(importlib.import_module(exports[name]), name)
            namespace[name] = value
            return value
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(exports))

    return __getattr__, __dir__
