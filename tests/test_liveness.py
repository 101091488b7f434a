"""Liveness against its definition, over seeded lossy, late and reordered beacon traffic.

The definition (`History` below): a peer is alive while someone heard it within the timeout,
where "someone" is us, or a sender whose beacon said it heard the peer, over every beacon ever
received. `Liveness` keeps each sender's newest list only; with one delay on every link it
must agree exactly, and with delays that vary by `jitter` it may give a peer up at most
`jitter` sooner, never later.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field

from hypothesis import given, settings
from hypothesis import strategies as st

from companion.net.liveness import Liveness
from companion.net.messages import Beacon

TIMEOUT_S = 4.0
TICK_S = 0.125  # times and ages on a binary grid, so the relayed ages' 3-decimal rounding is exact


@dataclass
class History:
    """The definition: the latest time anyone heard each peer, over every beacon received."""

    own_id: int
    alive_s: dict[int, float] = field(default_factory=dict)

    def on_beacon(self, beacon: Beacon, now_s: float) -> None:
        told = [(beacon.aircraft_id, now_s)] + [(p, now_s - age) for p, age in beacon.heard]
        for peer, at_s in told:
            if peer != self.own_id and at_s > self.alive_s.get(peer, -math.inf):
                self.alive_s[peer] = at_s

    def alive(self, now_s: float) -> set[int]:
        return {p for p, t in self.alive_s.items() if now_s - t <= TIMEOUT_S}


def beacon(sender: int, time_s: float, heard: list[tuple[int, float]]) -> Beacon:
    return Beacon(sender, time_s, 0.0, 0.0, 300.0, 25.0, 0.0, 90.0, 0, 0, heard)


def fly(seed: int, n: int, loss: float, delays: list[int], dead: dict[int, float], checks: object) -> None:
    """n nodes beacon once a second (each at its own phase) for 40 s; each copy is lost with
    `loss` or delivered after one of `delays` ticks; node i in `dead` stops beaconing at its time.
    `checks(now_s, history, liveness)` runs for every node at every tick."""
    rng = random.Random(seed)
    nodes = range(1, n + 1)
    live = {i: Liveness(i, TIMEOUT_S) for i in nodes}
    ref = {i: History(i) for i in nodes}
    phase = {i: rng.randrange(8) for i in nodes}
    in_flight: list[tuple[int, int, int, Beacon]] = []  # (due tick, order, receiver, beacon)
    order = 0
    for tick in range(40 * 8):
        now_s = tick * TICK_S
        for i in nodes:
            if tick % 8 == phase[i] and now_s < dead.get(i, math.inf):
                sent = beacon(i, now_s, live[i].relay(now_s))
                for j in nodes:
                    if j != i and rng.random() >= loss:
                        order += 1
                        in_flight.append((tick + rng.choice(delays), order, j, sent))
        due = sorted(m for m in in_flight if m[0] <= tick)
        in_flight = [m for m in in_flight if m[0] > tick]
        for _, _, j, b in due:
            live[j].on_beacon(b, now_s)
            ref[j].on_beacon(b, now_s)
        for j in nodes:
            checks(now_s, ref[j], live[j])  # type: ignore[operator]


cases = st.tuples(
    st.integers(0, 2**32 - 1),
    st.integers(2, 7),
    st.sampled_from([0.0, 0.3, 0.6, 0.9]),
    st.dictionaries(st.integers(1, 7), st.sampled_from([5.0, 12.5, 20.0]), max_size=3),
)


@settings(max_examples=60, deadline=None)
@given(cases, st.integers(0, 4))
def test_with_one_delay_on_every_link_liveness_is_its_definition(case: tuple, delay_ticks: int) -> None:
    seed, n, loss, dead = case

    def same(now_s: float, history: History, liveness: Liveness) -> None:
        defined = history.alive(now_s)
        assert liveness.alive(now_s) == defined, (seed, now_s, liveness.own_id)
        for peer in range(1, n + 1):
            if peer != liveness.own_id:
                assert liveness.ever_heard(peer) == (peer in history.alive_s), (seed, now_s, peer)
                if peer in defined:  # older news may be gone with the lists it was in
                    assert liveness.last_alive_s(peer) == history.alive_s[peer], (seed, now_s, peer)

    fly(seed, n, loss, [delay_ticks], dead, same)


@settings(max_examples=60, deadline=None)
@given(cases, st.lists(st.integers(0, 6), min_size=2, max_size=4, unique=True))
def test_with_late_and_reordered_beacons_a_peer_is_given_up_at_most_the_jitter_sooner(
    case: tuple, delays: list[int]
) -> None:
    seed, n, loss, dead = case
    jitter_s = (max(delays) - min(delays)) * TICK_S

    def bounded(now_s: float, history: History, liveness: Liveness) -> None:
        alive, defined = liveness.alive(now_s), history.alive(now_s)
        assert alive <= defined, (seed, now_s, liveness.own_id)  # never alive longer
        assert history.alive(now_s + jitter_s) <= alive, (seed, now_s, liveness.own_id)

    fly(seed, n, loss, delays, dead, bounded)


def test_a_dead_peer_is_lost_a_timeout_after_the_last_news_of_it_and_a_relay_keeps_one_alive() -> None:
    live = Liveness(1, TIMEOUT_S)
    live.on_beacon(beacon(2, 0.0, [(3, 0.0)]), 0.0)
    live.on_beacon(beacon(3, 0.0, []), 0.5)  # heard directly once
    live.on_beacon(beacon(2, 3.0, [(3, 0.5), (1, 0.0)]), 3.0)  # 2 heard 3 at 2.5 (we missed it)
    assert live.alive(6.4) == {2, 3}  # 3 relayed at 2.5, so alive until 6.5; ourselves never listed
    assert live.last_alive_s(3) == 2.5 and live.heard_s[3] == 0.5
    assert live.alive(6.6) == {2}
    assert live.alive(7.1) == set()
    assert live.heard_since(3, 2.5) and not live.heard_since(3, 2.6) and live.last_alive_s(9) is None


def test_an_older_beacon_arriving_late_does_not_replace_a_newer_list() -> None:
    live = Liveness(1, TIMEOUT_S)
    live.on_beacon(beacon(2, 5.0, [(3, 0.0)]), 5.1)  # 3 heard by 2 at 5.1 (as we reckon)
    live.on_beacon(beacon(2, 2.0, [(3, 1.0)]), 5.2)  # sent earlier, arrived later: older news
    assert live.last_alive_s(3) == 5.1
    assert live.heard_s[2] == 5.2  # yet 2 itself was heard just now


def test_a_forgotten_peer_counts_again_only_once_someone_lists_it_again() -> None:
    live = Liveness(1, TIMEOUT_S)
    live.on_beacon(beacon(3, 0.0, []), 0.0)
    live.on_beacon(beacon(2, 0.0, [(3, 0.0)]), 0.0)
    live.forget(3)
    assert live.alive(1.0) == {2} and live.last_alive_s(3) is None
    live.on_beacon(beacon(2, 1.0, [(3, 0.5)]), 1.0)
    assert live.alive(1.0) == {2, 3}


def test_one_node_forgetting_a_peer_leaves_the_others_that_heard_the_same_beacon_alone() -> None:
    shared = beacon(2, 0.0, [(3, 0.0)])  # in lockstep every node receives the same decoded object
    one, other = Liveness(1, TIMEOUT_S), Liveness(4, TIMEOUT_S)
    one.on_beacon(shared, 0.0)
    other.on_beacon(shared, 0.0)
    one.forget(3)
    assert one.alive(1.0) == {2} and other.alive(1.0) == {2, 3}
