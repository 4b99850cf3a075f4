"""Which performers use each entry of a table the network grows, so that an entry goes with its users.

The channel layouts of :class:`~service.ingest.LayoutMap` and the JointState name lists of
:class:`~service.ros2.JointMap` are introduced by senders. A table that only ever grows fills for
good: one sender shuffling its channel order would lock every later client out until restart.
:class:`Owners` keeps, per entry, the performers that used it, and per performer its entries
(the most recent ``per_performer`` at most): an entry is freed when its last performer is
evicted or when its performers have moved on to newer ones, so one sender cannot hold more than
``per_performer`` entries, and an idle sender's entries go with its eviction.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Hashable
from typing import Generic, TypeVar

__all__ = ["Owners"]

K = TypeVar("K", bound=Hashable)


class Owners(Generic[K]):
    """Performers per entry, entries per performer (least recently used dropped beyond a cap).

    Parameters
    ----------
    per_performer : int
        Entries one performer holds at most; using one more lets go of its least recently used.
    """

    def __init__(self, per_performer: int) -> None:
        if per_performer < 1:
            raise ValueError(f"per_performer must be >= 1, got {per_performer}")
        self.per_performer = per_performer
        self._users: dict[K, set[str]] = {}
        self._held: dict[str, OrderedDict[K, None]] = {}

    def __contains__(self, key: object) -> bool:
        return key in self._users

    def users(self, key: K) -> int:
        """How many performers use ``key`` (0 for an entry no one holds)."""
        return len(self._users.get(key, ()))

    def held(self, performer: str) -> list[K]:
        """The entries ``performer`` holds, the least recently used first."""
        return list(self._held.get(performer, ()))

    def use(self, performer: str, key: K) -> list[K]:
        """``performer`` uses ``key`` now; returns the entries that no performer holds any more."""
        held = self._held.setdefault(performer, OrderedDict())
        if key in held:
            held.move_to_end(key)
            return []
        held[key] = None
        self._users.setdefault(key, set()).add(performer)
        freed: list[K] = []
        while len(held) > self.per_performer:
            old, _ = held.popitem(last=False)
            freed.extend(self._let_go(performer, old))
        return freed

    def release(self, performer: str) -> list[K]:
        """``performer`` is gone; returns the entries that no performer holds any more."""
        freed: list[K] = []
        for key in self._held.pop(performer, ()):
            freed.extend(self._let_go(performer, key))
        return freed

    def _let_go(self, performer: str, key: K) -> list[K]:
        users = self._users.get(key)
        if users is None:
            return []
        users.discard(performer)
        if users:
            return []
        del self._users[key]
        return [key]
