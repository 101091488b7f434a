"""The swarm's schedule: when companions beacon, run rounds and give up on a peer, in swarm seconds.

One `Schedule` is shared by every companion of a swarm and by the ground station's director
(whose deadlines follow from it), in both runtimes: the lockstep runtime uses it as it is; a
live swarm at `--speedup X` uses `Schedule.live(X)`, the same swarm seconds except where a
live process on a shared machine needs a floor in wall seconds (see `LIVE_FLOORS_WALL_S`).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any

# The least wall time a live process is given for each step, whatever the speedup. The values
# are what the live tests showed to be needed with 25 processes on 2 cores: the event loop of a
# companion can be late by a few hundred milliseconds while its neighbours plan; a round's
# collection window must absorb that, and a peer is not given up for one slow beacon.
LIVE_FLOORS_WALL_S = {
    "beacon_period_s": 0.1,
    "round_period_s": 0.25,
    "peer_timeout_s": 1.5,
    "vehicle_timeout_s": 1.5,
    "retransmit_s": 0.1,
}

# The most beacons a companion receives per (base) beacon period: every beacon costs its receiver
# a verification and a decoding, so with more peers than this the swarm beacons less often
# (`beacon_scale`) rather than each companion's share of a core growing with the swarm's size.
# 50 leaves every swarm of up to 51 aircraft on the base period.
BEACON_BUDGET = 50


def beacon_scale(n: int) -> float:
    """How many base beacon periods apart a swarm of `n` aircraft beacons: 1 up to 51 aircraft,
    then (n - 1) / BEACON_BUDGET, so a companion receives at most BEACON_BUDGET per base period.

    Everything keyed to the beacon period (the peer timeout, the Progress repeats) scales alike."""
    return max(1.0, (n - 1) / BEACON_BUDGET)


@dataclass(frozen=True, slots=True)
class Schedule:
    """Swarm-second timings of the formation protocol (see docs/companion.md)."""

    beacon_period_s: float = 1.0
    peer_timeout_s: float = 4.0  # no news of a peer (heard by us or relayed) for this long: lost
    vehicle_timeout_s: float = 3.0  # own telemetry older than this: the vehicle is lost
    command_lead_s: float = 2.0  # round 0 starts this long after a command is issued
    retransmit_s: float = 0.5  # the ground station repeats a command this often until all acked
    round_period_s: float = 1.0
    collect_share: float = 0.8  # of a round period, for its messages to arrive
    plan_lead_s: float = 4.0  # the planning instant, after round 0
    max_rounds: int = 4  # the round at which a member decides with what it holds
    courtesy_rounds: int = 2  # rounds a decided member still sends so the others can adopt its plan
    settle_s: float = 10.0  # after arrival, before a member reports done

    @property
    def collect_s(self) -> float:
        return self.collect_share * self.round_period_s

    def beacon_period_for(self, n: int) -> float:
        """The beacon period of a swarm of `n` aircraft (`beacon_scale`)."""
        return self.beacon_period_s * beacon_scale(n)

    def peer_timeout_for(self, n: int) -> float:
        """The peer timeout of a swarm of `n` aircraft: the same number of beacon periods."""
        return self.peer_timeout_s * beacon_scale(n)

    def live(self, speedup: float) -> Schedule:
        """The schedule for a live swarm at `speedup`: these swarm seconds, with wall floors."""
        floors: dict[str, Any] = {  # names of float fields only, which a type checker cannot see
            name: max(getattr(self, name), wall * speedup) for name, wall in LIVE_FLOORS_WALL_S.items()
        }
        live = replace(self, **floors)
        # the planning instant stays behind the round most plans are decided in (round 1)
        return replace(live, plan_lead_s=max(live.plan_lead_s, 2.0 * live.round_period_s))

    def as_dict(self) -> dict[str, float]:
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}
