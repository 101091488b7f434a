"""Who is alive: one node's view of the swarm, from beacons heard and beacons relayed.

On a lossy radio a peer's own beacons can be missed several times in a row; giving it up then
would re-plan the whole formation for nothing. So every beacon also carries the peers its
sender heard itself lately and how long ago (`Beacon.heard`), and a peer counts as alive while
anyone has heard it within `timeout_s`: it is lost only when every link to it has been silent.
Relayed news goes one hop only (a companion relays what it heard itself, never what it was
told), so a dead peer's last sign of life cannot circulate forever. Every companion keeps one,
and so does the ground station's director, so both agree on who is alive. Pure: times are
passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from companion.net.messages import Beacon


@dataclass(slots=True)
class Liveness:
    """The peers of node `own_id`: their latest beacons and when each was last known alive."""

    own_id: int
    timeout_s: float
    beacons: dict[int, Beacon] = field(default_factory=dict)  # latest heard directly
    heard_s: dict[int, float] = field(default_factory=dict)  # when we heard each one ourselves
    alive_s: dict[int, float] = field(default_factory=dict)  # latest time anyone heard it

    def on_beacon(self, beacon: Beacon, now_s: float) -> None:
        """A beacon heard directly (its sender is `beacon.aircraft_id`, checked by the bus).

        Every beacon lists up to every peer, and each node hears every beacon: one loop here
        runs n^2 times per beacon period for the swarm (n^3 in lockstep, which runs them all),
        so it is written flat."""
        i = beacon.aircraft_id
        self.beacons[i] = beacon
        self.heard_s[i] = now_s
        alive = self.alive_s
        latest = alive.get
        if now_s > latest(i, -math.inf):
            alive[i] = now_s
        own = self.own_id
        for peer, age_s in beacon.heard:
            at_s = now_s - age_s
            if at_s > latest(peer, -math.inf) and peer != own:
                alive[peer] = at_s

    def relay(self, now_s: float) -> list[tuple[int, float]]:
        """What to put in our next beacon: the peers we heard ourselves within the timeout."""
        return [
            (i, round(now_s - t, 3)) for i, t in sorted(self.heard_s.items()) if now_s - t <= self.timeout_s
        ]

    def alive(self, now_s: float) -> set[int]:
        """The peers someone heard within the timeout (not counting ourselves)."""
        return {i for i, t in self.alive_s.items() if now_s - t <= self.timeout_s}

    def forget(self, peer: int) -> None:
        """A peer that left the swarm (dropped): its news no longer counts."""
        for table in (self.beacons, self.heard_s, self.alive_s):
            table.pop(peer, None)
