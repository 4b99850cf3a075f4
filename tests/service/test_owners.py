"""Entries held by performers: freed with their last user, at most a few per performer."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from service.owners import Owners


def test_an_entry_is_freed_by_its_last_user_only() -> None:
    owners: Owners[str] = Owners(per_performer=3)
    assert owners.use("ann", "a") == [] and owners.use("bob", "a") == []
    assert owners.users("a") == 2
    assert owners.release("ann") == [] and "a" in owners
    assert owners.release("bob") == ["a"] and "a" not in owners and owners.users("a") == 0
    assert owners.release("nobody") == []


def test_a_performer_holds_its_most_recent_entries() -> None:
    owners: Owners[str] = Owners(per_performer=2)
    owners.use("ann", "a")
    owners.use("ann", "b")
    owners.use("ann", "a")  # a used again: b is now the least recent
    assert owners.use("ann", "c") == ["b"] and owners.held("ann") == ["a", "c"]
    owners.use("bob", "c")
    assert owners.use("ann", "d") == ["a"]
    assert owners.use("ann", "e") == []  # c is let go by ann but bob still holds it
    assert owners.held("ann") == ["d", "e"] and "c" in owners


def test_per_performer_must_be_positive() -> None:
    with pytest.raises(ValueError, match="per_performer must be >= 1, got 0"):
        Owners(per_performer=0)


@given(st.lists(st.tuples(st.sampled_from("pqrs"), st.integers(0, 9), st.booleans()), max_size=60))
def test_the_entries_are_exactly_those_someone_holds(steps: list[tuple[str, int, bool]]) -> None:
    owners: Owners[int] = Owners(per_performer=3)
    live: set[int] = set()
    for performer, key, leaves in steps:
        freed = owners.release(performer) if leaves else owners.use(performer, key)
        live |= {key} if not leaves else set()
        live -= set(freed)
        held = {k for p in "pqrs" for k in owners.held(p)}
        assert live == held and all(len(owners.held(p)) <= 3 for p in "pqrs")
        assert all(k in owners for k in held)
