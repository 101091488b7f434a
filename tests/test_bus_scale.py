"""Bus load with the swarm's size: the schedule is the same up to 51 aircraft and scales beyond,
and liveness at 250 aircraft on the scaled period neither flaps nor keeps the dead.

Pure and seeded: n `Liveness` views exchange beacons at the period each derives (the agent's
rule, `Schedule.beacon_period_for(1 + heard directly)`), over lossy links, in simulated time.
"""

from __future__ import annotations

import random
from collections.abc import Callable

import pytest

from companion.net.liveness import RELAY_MIN, Liveness, relay_limit
from companion.net.messages import Beacon
from companion.net.once import Once
from companion.net.schedule import BEACON_BUDGET, Schedule, beacon_scale

SCHEDULE = Schedule()
TICK_S = 0.1


def test_up_to_51_aircraft_the_schedule_and_the_relayed_lists_are_unchanged() -> None:
    for n in range(1, 52):
        assert beacon_scale(n) == 1.0
        assert SCHEDULE.beacon_period_for(n) == SCHEDULE.beacon_period_s
        assert SCHEDULE.peer_timeout_for(n) == SCHEDULE.peer_timeout_s
        assert relay_limit(n - 1) == n - 1  # every peer heard, as before


@pytest.mark.parametrize("n", [52, 100, 250])
def test_beyond_51_the_period_and_timeout_scale_so_a_node_receives_the_budget(n: int) -> None:
    period = SCHEDULE.beacon_period_for(n)
    assert period == pytest.approx((n - 1) / BEACON_BUDGET)
    assert (n - 1) / period == pytest.approx(BEACON_BUDGET)  # beacons received per swarm second
    assert SCHEDULE.peer_timeout_for(n) / period == SCHEDULE.peer_timeout_s / SCHEDULE.beacon_period_s
    live = SCHEDULE.live(10.0)  # the live floors are the base the same rule scales
    assert live.beacon_period_for(n) == live.beacon_period_s * beacon_scale(n)


def test_a_long_list_rotates_and_two_beacons_name_every_peer_heard() -> None:
    node = Liveness(1, SCHEDULE.peer_timeout_s)
    for peer in range(2, 251):
        node.on_beacon(beacon(peer, 0.0, []), 0.0)
    first, second = node.relay(1.0), node.relay(2.0)
    assert len(first) == len(second) == relay_limit(249) == 125
    assert {p for p, _ in first} | {p for p, _ in second} == set(range(2, 251))
    assert RELAY_MIN <= 125


def beacon(sender: int, time_s: float, heard: list[tuple[int, float]]) -> Beacon:
    return Beacon(sender, time_s, 0.0, 0.0, 300.0, 25.0, 0.0, 90.0, 1, 65535, heard)


def fly(
    n: int, seed: int, sim_s: float, loss: float, reaches: Callable[[int, int], bool], dead: dict[int, float]
) -> tuple[dict[int, Liveness], dict[float, dict[int, set[int]]], dict[int, int]]:
    """n nodes beacon at the period each derives; every copy is lost with `loss`, links where
    `reaches(sender, receiver)` is false carry nothing, node i in `dead` falls silent at its time.
    Returns the views, each node's alive set every swarm second, and beacons received per node."""
    rng = random.Random(seed)
    shared = Once(dict)  # every receiver reads the one beacon object, as in lockstep
    live = {i: Liveness(i, SCHEDULE.peer_timeout_s, read_heard=shared) for i in range(1, n + 1)}
    next_s = {i: rng.uniform(0.0, SCHEDULE.beacon_period_s) for i in live}
    received = dict.fromkeys(live, 0)
    seen: dict[float, dict[int, set[int]]] = {}
    for tick in range(round(sim_s / TICK_S)):
        now_s = round(tick * TICK_S, 3)
        for i, view in live.items():
            if now_s < next_s[i] or now_s >= dead.get(i, sim_s):
                continue
            sent = beacon(i, now_s, view.relay(now_s))
            next_s[i] = now_s + SCHEDULE.beacon_period_for(1 + view.heard_directly(now_s))
            for j, other in live.items():
                if j != i and reaches(i, j) and rng.random() >= loss:
                    other.on_beacon(sent, now_s)
                    received[j] += 1
        if tick % 10 == 0:
            seen[now_s] = {i: view.alive(now_s) for i, view in live.items() if i not in dead}
    return live, seen, received


def test_250_aircraft_on_the_scaled_period_keep_every_peer_and_give_up_the_dead() -> None:
    n, sim_s, dead_at = 250, 80.0, 40.0
    dead = dict.fromkeys(range(1, 251, 25), dead_at)  # ten aircraft fall silent at 40 s
    live, seen, received = fly(n, 7, sim_s, 0.2, lambda i, j: True, dead)
    timeout = SCHEDULE.peer_timeout_for(n)
    period = SCHEDULE.beacon_period_for(n)
    assert {view.timeout() for view in live.values()} == {timeout}
    everyone = set(live)
    for t, views in seen.items():
        for i, alive in views.items():
            if 2 * period <= t:  # everyone heard once: none of the living is ever given up
                assert alive >= everyone - {i} - set(dead), (t, i)
            if t > dead_at + timeout + period:  # the dead are given up a timeout after the last news
                assert not alive & set(dead), (t, i)
    per_s = max(received[i] for i in live if i not in dead) / sim_s
    assert per_s <= 1.2 * BEACON_BUDGET  # the first seconds beacon at the base period


def test_a_peer_only_one_sender_hears_stays_alive_through_its_rotating_lists() -> None:
    """Aircraft 1 reaches aircraft 2 only: everyone else knows it alive from 2's lists alone,
    which name 1 every other beacon (2 hears 119 peers, so it relays 60 at a time)."""
    n = 120
    _, seen, _ = fly(n, 3, 60.0, 0.0, lambda i, j: i != 1 or j == 2, {})
    assert 2 * relay_limit(n - 1) >= n - 1 > relay_limit(n - 1)
    for t, views in seen.items():
        if t >= 3 * SCHEDULE.beacon_period_for(n):
            assert all(1 in alive for i, alive in views.items() if i != 1), t
