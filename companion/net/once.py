"""A pure reading of a received message part, done once per object however many nodes read it.

In lockstep every node receives the same decoded message object (companion/net/memory.py
verifies and decodes a frame once for all receivers), so n nodes reading a part of n entries
cost n^2 per message where n would do. The results are shared: read them, never change them.
Keyed by the object's identity while holding it (so the id cannot be reused meanwhile); in a
live process each message is its own object and this only costs a dictionary entry.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Generic, TypeVar

T = TypeVar("T")


class Once(Generic[T]):
    """`read(part)`, remembered for the last `limit` parts (all forgotten together when full)."""

    def __init__(self, read: Callable[[Any], T], limit: int = 4096) -> None:
        self.read = read
        self.limit = limit
        self._seen: dict[int, tuple[object, T]] = {}

    def __call__(self, part: object) -> T:
        hit = self._seen.get(id(part))
        if hit is not None and hit[0] is part:
            return hit[1]
        if len(self._seen) >= self.limit:
            self._seen.clear()
        value = self.read(part)
        self._seen[id(part)] = (part, value)
        return value
