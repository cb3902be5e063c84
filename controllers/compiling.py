"""Numba compilation without the garbage collector's full passes over the process.

Compiling a kernel allocates (and drops) a great many Python objects, so the cyclic
collector runs often while numba types and lowers it; each of its oldest-generation
passes walks every object the process holds (zonoenv, shapely, numba's own type
tables), and in a process that has built an env that walk took as long as the
compilation itself (measured on paper's cold start, 2-core VM: the controller's
kernels compiled in ~6.5 s CPU with the collector as is, ~4.2 s in
:func:`compiling`). Inside :func:`compiling` the objects that exist on entry are
frozen (:func:`gc.freeze`: moved where the collector does not look) and thawed on exit,
so the collector still frees the compiler's garbage but no longer rereads the rest.
Nothing else changes: the compiled code is the same.
"""

from __future__ import annotations

import gc
import threading
from collections.abc import Iterator
from contextlib import contextmanager

_LOCK = threading.Lock()
_DEPTH = [0]
_OWNED = [False]  # whether the outermost block froze (and so thaws)


@contextmanager
def compiling() -> Iterator[None]:
    """Freeze the process's objects for the collector while the block compiles.

    Re-entrant and thread-safe: the objects are thawed when the last of the threads
    inside a :func:`compiling` block leaves it. A process that froze objects itself
    (``gc.freeze()`` before forking, say) is left as it is: nothing is frozen or
    thawed then.
    """
    with _LOCK:
        if _DEPTH[0] == 0:
            _OWNED[0] = gc.get_freeze_count() == 0
            if _OWNED[0]:
                gc.freeze()
        _DEPTH[0] += 1
    try:
        yield
    finally:
        with _LOCK:
            _DEPTH[0] -= 1
            if _DEPTH[0] == 0 and _OWNED[0]:
                gc.unfreeze()
                _OWNED[0] = False


__all__ = ["compiling"]
