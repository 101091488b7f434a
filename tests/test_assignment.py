"""Slot assignment: optimal minimises total distance; index order; deterministic ties."""

from __future__ import annotations

from itertools import permutations

import numpy as np
import pytest

from companion.planning.assignment import assign_slots


def test_optimal_beats_or_equals_every_permutation() -> None:
    rng = np.random.default_rng(3)
    p, s = rng.uniform(0, 1000, (6, 2)), rng.uniform(0, 1000, (6, 2))
    a = assign_slots(p, s)
    cost = np.hypot(*(p - s[a]).T).sum()
    best = min(np.hypot(*(p - s[list(perm)]).T).sum() for perm in permutations(range(6)))
    assert cost == pytest.approx(best)
    assert sorted(a) == list(range(6))


def test_index_order_and_ties() -> None:
    p = np.array([[0.0, 0.0], [10.0, 0.0]])
    assert assign_slots(p, p[::-1], method="index").tolist() == [0, 1]
    assert assign_slots(p, p[::-1]).tolist() == [1, 0]
    same = np.zeros((3, 2))
    assert assign_slots(same, same).tolist() == [0, 1, 2]  # all equal: index order


def test_bad_input() -> None:
    with pytest.raises(ValueError, match="only 1 slots"):
        assign_slots(np.zeros((2, 2)), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="unknown assignment"):
        assign_slots(np.zeros((1, 2)), np.zeros((1, 2)), method="random")
