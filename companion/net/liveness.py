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
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

from companion.net.messages import Beacon


class _Relayed(NamedTuple):
    """A sender's newest list of the peers it heard: (peer -> age) as of `received_s`."""

    sent_s: float  # the beacon's time_s, on the sender's clock: a late older beacon is not newer
    received_s: float
    ages: dict[int, float]  # may be shared by the nodes that heard the same beacon: never changed
    seq: int  # which beacon it came in, counted by the receiving Liveness (see `forget`)


@dataclass(slots=True)
class Liveness:
    """The peers of node `own_id`: their latest beacons and when each was last known alive."""

    own_id: int
    timeout_s: float
    beacons: dict[int, Beacon] = field(default_factory=dict)  # latest heard directly
    heard_s: dict[int, float] = field(default_factory=dict)  # when we heard each one ourselves
    relayed: dict[int, _Relayed] = field(default_factory=dict)  # per sender, its newest list
    told_of: set[int] = field(default_factory=set)  # every peer some sender listed
    beacons_in: int = 0  # beacons received so far
    forgotten: dict[int, int] = field(default_factory=dict)  # peer -> beacons_in when forgotten
    not_swarm: set[int] = field(default_factory=set)  # peers whose newest beacon says control != SWARM
    # A beacon's heard list as peer -> age; the result is read, never changed.
    read_heard: Callable[[Sequence[tuple[int, float]]], dict[int, float]] = field(
        default=dict, repr=False, compare=False
    )

    def on_beacon(self, beacon: Beacon, now_s: float) -> None:
        """A beacon heard directly (its sender is `beacon.aircraft_id`, checked by the bus)."""
        i = beacon.aircraft_id
        self.beacons[i] = beacon
        self.heard_s[i] = now_s
        self.beacons_in += 1
        newest = self.relayed.get(i)
        if newest is None or beacon.time_s >= newest.sent_s:
            ages = self.read_heard(beacon.heard)
            self.relayed[i] = _Relayed(beacon.time_s, now_s, ages, self.beacons_in)
            self.told_of.update(ages)
            if beacon.control:
                self.not_swarm.add(i)
            else:
                self.not_swarm.discard(i)

    def relay(self, now_s: float) -> list[tuple[int, float]]:
        """What to put in our next beacon: the peers we heard ourselves within the timeout."""
        return [
            (i, round(now_s - t, 3)) for i, t in sorted(self.heard_s.items()) if now_s - t <= self.timeout_s
        ]

    def last_alive_s(self, peer: int) -> float | None:
        """The latest time anyone heard `peer` (we, or a sender in its newest list); None if nobody.

        Exact while that is within the timeout; older news may be gone with the lists it was in."""
        best = self.heard_s.get(peer, -math.inf)
        after = self.forgotten.get(peer, 0)
        for relayed in self.relayed.values():
            age = relayed.ages.get(peer)
            if age is not None and relayed.received_s - age > best and relayed.seq > after:
                best = relayed.received_s - age
        return None if best == -math.inf else best

    def ever_heard(self, peer: int) -> bool:
        """Whether we heard `peer` or were told of it, ever (since it was last forgotten)."""
        return peer in self.heard_s or peer in self.told_of

    def heard_since(self, peer: int, since_s: float) -> bool:
        """Whether anyone heard `peer` at or after `since_s`."""
        if self.heard_s.get(peer, -math.inf) >= since_s:
            return True
        at_s = self.last_alive_s(peer)
        return at_s is not None and at_s >= since_s

    def alive(self, now_s: float) -> set[int]:
        """The peers someone heard within the timeout (not counting ourselves)."""
        timeout = self.timeout_s
        direct = {i for i, t in self.heard_s.items() if now_s - t <= timeout}
        for peer in (self.told_of | self.heard_s.keys()) - direct - {self.own_id}:
            at_s = self.last_alive_s(peer)
            if at_s is not None and now_s - at_s <= timeout:
                direct.add(peer)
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
        self.told_of.discard(peer)
        self.not_swarm.discard(peer)
        self.forgotten[peer] = self.beacons_in  # the lists held so far no longer speak for it
