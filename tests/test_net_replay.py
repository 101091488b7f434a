"""Replay protection through BusNode: replays, old counters, time window, epochs and restarts."""

from __future__ import annotations

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.net.messages import Beacon
from companion.net.node import BusNode
from companion.net.replay import REORDER_WINDOW, ReplayGuard, epoch_at

KEY = b"replay-test-key-0123456789"
WINDOW_S = 10.0


def beacon(aircraft_id: int = 3, round_: int = 0) -> Beacon:
    return Beacon(aircraft_id, 0.0, 0.0, 0.0, 300.0, 30.0, 0.0, 90.0, 0, round_)


def nodes(boot_s: float = 0.0) -> tuple[BusNode, BusNode]:
    return BusNode(3, KEY, boot_s=boot_s), BusNode(9, KEY, boot_s=0.0, window_s=WINDOW_S)


def test_a_replayed_frame_is_rejected_once_accepted() -> None:
    tx, rx = nodes()
    frame = tx.seal(beacon(), 1.0)
    assert rx.open(frame, 1.0) is not None
    assert rx.open(frame, 1.5) is None
    assert rx.stats.rejected_by == {"replayed": 1}
    assert rx.stats.delivered == 1


def test_reordered_frames_within_the_window_are_all_accepted_once() -> None:
    tx, rx = nodes()
    frames = [tx.seal(beacon(round_=i), 1.0) for i in range(REORDER_WINDOW)]
    shuffled = frames[:]
    random.Random(4).shuffle(shuffled)
    assert all(rx.open(f, 1.0) is not None for f in shuffled)
    assert all(rx.open(f, 1.0) is None for f in frames)
    assert rx.stats.delivered == REORDER_WINDOW
    assert rx.stats.rejected_by == {"replayed": REORDER_WINDOW}


def test_a_counter_older_than_the_reorder_window_is_stale() -> None:
    tx, rx = nodes()
    old = tx.seal(beacon(), 1.0)
    for _ in range(REORDER_WINDOW):
        assert rx.open(tx.seal(beacon(), 1.0), 1.0) is not None
    assert rx.open(old, 1.0) is None
    assert rx.stats.rejected_by == {"stale_counter": 1}


@pytest.mark.parametrize("offset_s", [-WINDOW_S - 0.01, WINDOW_S + 0.01, -1e9, 1e9])
def test_frames_outside_the_time_window_are_rejected(offset_s: float) -> None:
    tx, rx = nodes()
    frame = tx.seal(beacon(), 100.0)
    assert rx.open(frame, 100.0 - offset_s) is None
    assert rx.stats.rejected_by == {"outside_window": 1}


def test_frames_at_the_edge_of_the_time_window_are_accepted() -> None:
    tx, rx = nodes()
    assert rx.open(tx.seal(beacon(), 100.0), 100.0 + WINDOW_S) is not None
    assert rx.open(tx.seal(beacon(), 100.0 + 2 * WINDOW_S), 100.0 + WINDOW_S) is not None


def test_a_restarted_sender_rejoins_at_once_and_its_old_epoch_is_refused() -> None:
    tx, rx = nodes(boot_s=0.0)
    before = [tx.seal(beacon(), 5.0 + i) for i in range(100)]  # counter reaches 100
    assert all(rx.open(f, 5.0 + i) is not None for i, f in enumerate(before))
    restarted = BusNode(3, KEY, boot_s=105.0)  # a new process: counter starts at 1 again
    assert restarted.epoch > tx.epoch
    first = restarted.seal(beacon(), 105.5)
    assert rx.open(first, 105.5) is not None
    assert rx.open(restarted.seal(beacon(), 106.0), 106.0) is not None
    # Frames of the old boot, still inside the time window, are refused as an old epoch.
    assert rx.open(before[-1], 106.0) is None
    assert rx.open(tx.seal(beacon(), 106.0), 106.0) is None
    assert rx.stats.rejected_by == {"old_epoch": 2}
    assert rx.open(first, 106.0) is None  # and the new boot's frames are not replayable
    assert rx.stats.rejected_by["replayed"] == 1


def test_a_sender_whose_epoch_went_backwards_rejoins_after_one_window_of_silence() -> None:
    tx, rx = nodes(boot_s=50.0)
    assert rx.open(tx.seal(beacon(), 50.0), 50.0) is not None
    reborn = BusNode(3, KEY, boot_s=20.0)  # e.g. a clock stepped back before the restart
    assert rx.open(reborn.seal(beacon(), 52.0), 52.0) is None
    assert rx.stats.rejected_by == {"old_epoch": 1}
    assert rx.open(reborn.seal(beacon(), 50.0 + WINDOW_S + 0.5), 50.0 + WINDOW_S + 0.5) is not None


def test_forgetting_a_sender_lets_its_state_start_over() -> None:
    tx, rx = nodes()
    frame = tx.seal(beacon(), 1.0)
    assert rx.open(frame, 1.0) is not None
    rx.forget(3)
    assert rx.open(frame, 1.0) is not None  # the documented residual: no state, one copy


def test_senders_are_tracked_independently() -> None:
    rx = BusNode(9, KEY, boot_s=0.0)
    a, b = BusNode(3, KEY, boot_s=0.0), BusNode(4, KEY, boot_s=0.0)
    fa, fb = a.seal(beacon(3), 1.0), b.seal(beacon(4), 1.0)  # both counter 1, epoch 0
    assert rx.open(fa, 1.0) is not None and rx.open(fb, 1.0) is not None


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(1, 200), min_size=1, max_size=300))
def test_guard_matches_a_reference_model_of_the_counter_window(counters: list[int]) -> None:
    guard = ReplayGuard(WINDOW_S)
    seen: set[int] = set()
    newest = 0
    for c in counters:
        expected = "stale_counter" if newest - c >= REORDER_WINDOW else "replayed" if c in seen else None
        assert guard.check(3, 1, c, 0.0, 0.0) == expected
        if expected is None:
            seen.add(c)
            newest = max(newest, c)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(1, 2**62), min_size=1, max_size=50), st.integers(0, 2**62))
def test_huge_counter_jumps_keep_the_window_exact_and_small(jumps: list[int], base: int) -> None:
    """Counters far apart (a sender's, or a signed frame's, jump of 2^30 or more) are judged
    as the reference model says, and the window stays REORDER_WINDOW bits: no shift by the jump."""
    guard = ReplayGuard(WINDOW_S)
    seen: set[int] = set()
    newest = 0
    for c in [base + j for j in jumps] + [base + j - 1 for j in jumps]:
        expected = "stale_counter" if newest - c >= REORDER_WINDOW else "replayed" if c in seen else None
        assert guard.check(3, 1, c, 0.0, 0.0) == expected
        if expected is None:
            seen.add(c)
            newest = max(newest, c)
        assert guard._senders[3].seen.bit_length() <= REORDER_WINDOW


def test_epoch_is_milliseconds_of_the_boot_clock() -> None:
    assert epoch_at(0.0) == 0
    assert epoch_at(1.2345) == 1234
    assert epoch_at(1_765_000_000.5) == 1_765_000_000_500
    assert epoch_at(-5.0) == 0
    with pytest.raises(ValueError):
        ReplayGuard(0.0)
