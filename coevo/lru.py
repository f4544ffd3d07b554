"""A bounded least-recently-used mapping, for caches whose entries are made
elsewhere (``functools.lru_cache`` only caches a function's own results)."""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Any, Hashable


class Lru:
    """At most ``size`` entries (0: none kept); ``get`` and ``put`` make an entry the
    most recent, and the least recent goes first. Safe to share between threads."""

    def __init__(self, size: int) -> None:
        self.size = int(size)
        self._d: OrderedDict[Hashable, Any] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: Hashable) -> Any:
        """The entry of ``key``, or None."""
        with self._lock:
            value = self._d.get(key)
            if value is not None:
                self._d.move_to_end(key)
            return value

    def put(self, key: Hashable, value: Any) -> Any:
        """Keep ``value`` for ``key``; returns ``value``."""
        with self._lock:
            if self.size > 0:
                self._d[key] = value
                self._d.move_to_end(key)
                while len(self._d) > self.size:
                    self._d.popitem(last=False)
        return value

    def clear(self) -> None:
        with self._lock:
            self._d.clear()

    def __len__(self) -> int:
        return len(self._d)
