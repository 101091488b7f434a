"""Who is alive: one node's view of the swarm, from beacons heard and beacons relayed.

On a lossy radio a peer's own beacons can be missed several times in a row; giving it up then
would re-plan the whole formation for nothing. So every beacon also carries the peers its
sender heard itself lately and how long ago (`Beacon.heard`), and a peer counts as alive while
we heard it ourselves within `timeout_s`, or the newest beacon of some sender says that sender
heard it within `timeout_s`: it is lost only when every link to it has been silent. Relayed
news goes one hop only (a companion relays what it heard itself, never what it was told), so
a dead peer's last sign of life cannot circulate forever. Every companion keeps one, and so
does the ground station's director, so both agree on who is alive. Pure: times are passed in.

Each beacon lists up to every peer and every node hears every beacon, so reading the lists as
they arrive would cost n^2 per beacon period (n^3 in lockstep, which runs every node). Each
sender's newest list is kept instead, as a dict (`read_heard`: by default built here; in
lockstep read once for every node that received the same decoded beacon, see
companion/shared_work.py), and read only for the peers we have not heard ourselves within the
timeout: none on a good radio.

Alive is not the same as available: a peer whose newest beacon says it is not under swarm
control (`Beacon.control`: a console flies it, or its vehicle flies its failsafe) is alive but
not `available`; the swarm plans only with the available ones. What a peer says of its control
is read from its own beacons only (relayed lists do not carry it).

With the swarm's size (companion/net/schedule.py, `beacon_scale`): above 51 aircraft beacons
come further apart, so the timeout grows by the same factor; it is scaled by the peers this
node knows of (heard or told of), which is at least what any sender it hears counts when it
picks its period (the peers it heard itself), so no sender's beacons are further apart than
a quarter of our timeout. A list then carries at most `relay_limit` peers, a rotating share:
two consecutive beacons name every peer their sender heard, and a receiver keeps a sender's
earlier lists while they are within the timeout (`_Relayed.earlier`, at most five at 250).
So a peer is given up only when nobody heard it within the timeout less one beacon period.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

from companion.net.messages import Beacon
from companion.net.schedule import BEACON_BUDGET, beacon_scale

RELAY_MIN = BEACON_BUDGET  # a list this long may be a rotating share (never below 51 aircraft)
RELAY_CYCLE = 2  # beacons in which a rotating list names every peer heard


class _Relayed(NamedTuple):
    """A sender's newest list of the peers it heard: (peer -> age) as of `received_s`."""

    sent_s: float  # the beacon's time_s, on the sender's clock: a late older beacon is not newer
    received_s: float
    ages: dict[int, float]  # may be shared by the nodes that heard the same beacon: never changed
    seq: int  # which beacon it came in, counted by the receiving Liveness (see `forget`)
    # While its lists are rotating shares (`relay_limit`), the sender's earlier lists received
    # within the timeout (older ones can only speak of peers heard longer ago): () for whole lists.
    earlier: tuple[_Relayed, ...] = ()


def relay_limit(heard: int) -> int:
    """How many of `heard` peers a beacon names: all up to RELAY_MIN, else a share that names every
    one within RELAY_CYCLE beacons (at 250 aircraft 125 of 249)."""
    return heard if heard <= RELAY_MIN else max(RELAY_MIN, -(-heard // RELAY_CYCLE))


@dataclass(slots=True)
class Liveness:
    """The peers of node `own_id`: their latest beacons and when each was last known alive."""

    own_id: int
    timeout_s: float
    beacons: dict[int, Beacon] = field(default_factory=dict)  # latest heard directly
    heard_s: dict[int, float] = field(default_factory=dict)  # when we heard each one ourselves
    relayed: dict[int, _Relayed] = field(default_factory=dict)  # per sender, its newest list
    known: set[int] = field(default_factory=set)  # every peer heard or some sender listed (maybe us)
    beacons_in: int = 0  # beacons received so far
    forgotten: dict[int, int] = field(default_factory=dict)  # peer -> beacons_in when forgotten
    not_swarm: set[int] = field(default_factory=set)  # peers whose newest beacon says control != SWARM
    relayed_to: int = 0  # the last peer our previous rotating list named (see `relay`)
    # A beacon's heard list as peer -> age; the result is read, never changed.
    read_heard: Callable[[Sequence[tuple[int, float]]], dict[int, float]] = field(
        default=dict, repr=False, compare=False
    )

    def on_beacon(self, beacon: Beacon, now_s: float) -> None:
        """A beacon heard directly (its sender is `beacon.aircraft_id`, checked by the bus)."""
        i = beacon.aircraft_id
        self.beacons[i] = beacon
        self.heard_s[i] = now_s
        self.known.add(i)
        self.beacons_in += 1
        newest = self.relayed.get(i)
        if newest is None or beacon.time_s >= newest.sent_s:
            ages = self.read_heard(beacon.heard)
            earlier: tuple[_Relayed, ...] = ()
            if len(ages) >= RELAY_MIN and newest is not None:  # maybe a share: earlier lists still count
                timeout = self.timeout()
                kept = (newest._replace(earlier=()), *newest.earlier)
                earlier = tuple(r for r in kept if now_s - r.received_s <= timeout)
            self.relayed[i] = _Relayed(beacon.time_s, now_s, ages, self.beacons_in, earlier)
            self.known.update(ages)
            if beacon.control:
                self.not_swarm.add(i)
            else:
                self.not_swarm.discard(i)

    def swarm_size(self) -> int:
        """The aircraft this node knows of: itself and every peer heard or told of (since forgotten)."""
        return len(self.known) + (self.own_id not in self.known)

    def timeout(self) -> float:
        """The peer timeout for the swarm as this node knows it (`timeout_s` up to 51 aircraft)."""
        return self.timeout_s * beacon_scale(self.swarm_size())

    def heard_directly(self, now_s: float) -> int:
        """How many peers we heard ourselves within the timeout: what our beacon period counts."""
        timeout = self.timeout()
        return sum(1 for t in self.heard_s.values() if now_s - t <= timeout)

    def relay(self, now_s: float) -> list[tuple[int, float]]:
        """What to put in our next beacon: the peers we heard ourselves within the timeout, all of
        them up to RELAY_MIN, else the next `relay_limit` after the last one named (by id, cyclic)."""
        timeout = self.timeout()
        heard = [(i, round(now_s - t, 3)) for i, t in sorted(self.heard_s.items()) if now_s - t <= timeout]
        limit = relay_limit(len(heard))
        if limit == len(heard):
            return heard
        start = next((k for k, (i, _) in enumerate(heard) if i > self.relayed_to), 0)
        share = (heard[start:] + heard[:start])[:limit]
        self.relayed_to = share[-1][0]
        return sorted(share)

    def last_alive_s(self, peer: int) -> float | None:
        """The latest time anyone heard `peer` (we, or a sender in its newest list); None if nobody.

        Exact while that is within the timeout; older news may be gone with the lists it was in."""
        best = self.heard_s.get(peer, -math.inf)
        after = self.forgotten.get(peer, 0)
        for newest in self.relayed.values():
            for relayed in (newest, *newest.earlier):
                age = relayed.ages.get(peer)
                if age is not None and relayed.received_s - age > best and relayed.seq > after:
                    best = relayed.received_s - age
        return None if best == -math.inf else best

    def ever_heard(self, peer: int) -> bool:
        """Whether we heard `peer` or were told of it, ever (since it was last forgotten)."""
        return peer in self.known

    def heard_since(self, peer: int, since_s: float) -> bool:
        """Whether anyone heard `peer` at or after `since_s`."""
        if self.heard_s.get(peer, -math.inf) >= since_s:
            return True
        at_s = self.last_alive_s(peer)
        return at_s is not None and at_s >= since_s

    def alive(self, now_s: float) -> set[int]:
        """The peers someone heard within the timeout (not counting ourselves).

        The lists are read only for the peers not heard directly, each list once (by set
        intersection), and only lists received within the timeout: older ones speak of older news."""
        timeout = self.timeout()
        direct = {i for i, t in self.heard_s.items() if now_s - t <= timeout}
        unheard = self.known - direct - {self.own_id}
        forgotten = self.forgotten
        for newest in self.relayed.values():
            if not unheard:
                break
            for relayed in (newest, *newest.earlier):
                if now_s - relayed.received_s > timeout:
                    continue
                ages = relayed.ages
                for peer in ages.keys() & unheard:
                    if now_s - (relayed.received_s - ages[peer]) <= timeout and relayed.seq > forgotten.get(
                        peer, 0
                    ):
                        direct.add(peer)
                        unheard.discard(peer)
        direct.discard(self.own_id)  # in case a frame of our own came back
        return direct

    def available(self, now_s: float) -> set[int]:
        """The peers alive (`alive`) whose newest beacon says the swarm controls them."""
        return self.alive(now_s) - self.not_swarm

    def forget(self, peer: int) -> None:
        """A peer that left the swarm (dropped): what was heard of it so far no longer counts."""
        self.beacons.pop(peer, None)
        self.heard_s.pop(peer, None)
        self.relayed.pop(peer, None)
        self.known.discard(peer)
        self.not_swarm.discard(peer)
        self.forgotten[peer] = self.beacons_in  # the lists held so far no longer speak for it
