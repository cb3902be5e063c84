"""A least-recently-used mapping bounded by the bytes of its values.

The offline stage keeps local controllers and plans for re-use across
episodes; re-routes add new ones every episode, so the caches are bounded by
size (not by count: a controller's size follows its window) and forget the
least recently used entries first. Pinned entries (the plans every episode
starts from) are never evicted and do not count against the budget.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Hashable
from typing import Generic, TypeVar

V = TypeVar("V")


class ByteLRU(Generic[V]):
    """``key -> value`` with a byte budget over the unpinned entries.

    Args:
        max_bytes: budget [bytes] of the unpinned entries; the least recently used
            are dropped once the total exceeds it (an entry larger than the budget
            on its own is not kept at all, unless pinned).

    Attributes:
        nbytes: bytes of the unpinned entries held.
        evictions: entries dropped since creation.
    """

    def __init__(self, max_bytes: int):
        if max_bytes < 0:
            raise ValueError(f"ByteLRU: max_bytes must be >= 0, got {max_bytes}")
        self.max_bytes = int(max_bytes)
        self.nbytes = 0
        self.evictions = 0
        self._data: OrderedDict[Hashable, tuple[V, int]] = OrderedDict()
        self._pinned: set[Hashable] = set()

    def __len__(self) -> int:
        return len(self._data)

    def __contains__(self, key: Hashable) -> bool:
        return key in self._data

    def get(self, key: Hashable, default: V | None = None) -> V | None:
        """The value of ``key`` (now the most recently used), or ``default``."""
        item = self._data.get(key)
        if item is None:
            return default
        self._data.move_to_end(key)
        return item[0]

    def put(self, key: Hashable, value: V, nbytes: int, pinned: bool = False) -> None:
        """Store ``value`` of ``nbytes`` bytes under ``key``; evict what exceeds the budget."""
        self.discard(key)
        if pinned:
            self._pinned.add(key)
        else:
            self.nbytes += int(nbytes)
        self._data[key] = (value, int(nbytes))
        self._evict()

    def pin(self, key: Hashable) -> None:
        """Keep ``key`` for good (it leaves the budget)."""
        item = self._data.get(key)
        if item is not None and key not in self._pinned:
            self._pinned.add(key)
            self.nbytes -= item[1]

    def discard(self, key: Hashable) -> None:
        """Forget ``key`` if present."""
        item = self._data.pop(key, None)
        if item is None:
            return
        if key in self._pinned:
            self._pinned.discard(key)
        else:
            self.nbytes -= item[1]

    def clear(self) -> None:
        """Forget everything, pinned entries too."""
        self._data.clear()
        self._pinned.clear()
        self.nbytes = 0

    def values(self) -> list[V]:
        """The values, least recently used first."""
        return [v for v, _ in self._data.values()]

    def _evict(self) -> None:
        if self.nbytes <= self.max_bytes:
            return
        for key in list(self._data):
            if self.nbytes <= self.max_bytes:
                break
            if key in self._pinned:
                continue
            _, size = self._data.pop(key)
            self.nbytes -= size
            self.evictions += 1
