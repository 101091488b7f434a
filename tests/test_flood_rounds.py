"""The preview's model of the rounds: frame by frame as the protocol sends them."""

from __future__ import annotations

import random

from hypothesis import given, settings
from hypothesis import strategies as st

from companion.rounds import flood_rounds


def _frame_by_frame(n: int, losses: list[float], rng: random.Random, max_rounds: int) -> int:
    """Every member sends what it holds to every other, one frame (one draw) at a time."""
    held = [{i} for i in range(n)]
    final = [n == 1] * n
    for k in range(max_rounds + 1):
        p = losses[min(k, len(losses) - 1)] if losses else 0.0
        sent = [(set(h), len(h) == n) for h in held]
        for i in range(n):
            for j in range(n):
                if i != j and rng.random() >= p:
                    held[i] |= sent[j][0]
                    final[i] = final[i] or sent[j][1]
            final[i] = final[i] or len(held[i]) == n
        if all(final):
            return k + 1
    return max_rounds + 1


@settings(max_examples=200, deadline=None)
@given(
    st.integers(1, 25),
    st.lists(st.sampled_from([0.0, 0.1, 0.3, 0.6, 0.9, 1.0]), max_size=3),
    st.integers(0, 6),
    st.integers(0, 1000),
)
def test_rounds_and_draws_are_those_of_the_frames(n: int, losses: list[float], cap: int, seed: int) -> None:
    ours, theirs = random.Random(seed), random.Random(seed)
    assert flood_rounds(n, losses, ours, cap) == _frame_by_frame(n, losses, theirs, cap)
    assert ours.random() == theirs.random()  # as many draws, in the same order


def test_no_loss_is_one_round_and_total_loss_never_ends() -> None:
    assert flood_rounds(30, [0.0], random.Random(0), 10) == 1
    assert flood_rounds(30, [1.0], random.Random(0), 10) == 11
