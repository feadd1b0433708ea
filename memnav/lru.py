"""A small least-recently-used cache: built scenes (``ImageNavEnv``), SPTM's waypoint
followers. Both are costly to build and cheap to keep a bounded number of."""

from __future__ import annotations

from collections import OrderedDict
from typing import Generic, Hashable, TypeVar

V = TypeVar("V")


class LRU(Generic[V]):
    """At most ``capacity`` values by key; a ``put`` beyond it drops the least recently used
    (``get`` and ``put`` both count as use). ``capacity`` 0 keeps nothing."""

    def __init__(self, capacity: int):
        if capacity < 0:
            raise ValueError(f"LRU capacity: must be >= 0, got {capacity}")
        self.capacity = capacity
        self._items: OrderedDict[Hashable, V] = OrderedDict()

    def get(self, key: Hashable) -> V | None:
        """The value under ``key`` (now the most recently used), None if not kept."""
        if key not in self._items:
            return None
        self._items.move_to_end(key)
        return self._items[key]

    def put(self, key: Hashable, value: V) -> None:
        if self.capacity == 0:
            return
        self._items[key] = value
        self._items.move_to_end(key)
        while len(self._items) > self.capacity:
            self._items.popitem(last=False)

    def __len__(self) -> int:
        return len(self._items)

    def __contains__(self, key: Hashable) -> bool:
        return key in self._items
