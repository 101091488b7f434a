"""The swarm's `rtl` and `hold` as one companion flies them: its vehicle's own layer and circle.

An `rtl` or `hold` stops whatever plan the companion flies and asks its vehicle to circle on the
aircraft's own altitude layer and circle (`vehicle.control.HOLD_ON_LAYER_COMMAND`: the rule the
vehicle's failsafe flies, so two aircraft are always a layer or a ring apart once on them).

Separation on the way there: every member first circles where it is (LOITER on its layer).
Circles entered at once on one heading are the same path shifted by the formation's offsets,
so the horizontal spacing of the formation is kept while the altitudes spread to the layers.
A `hold` is then done. An `rtl` heads home (RTL on its layer) only once it circles on its layer
and every live peer's altitude has stopped changing, so each leg home is flown a layer apart
from every other (up to FS_LAYERS aircraft; aircraft FS_LAYERS ids apart share a layer and
are kept apart on arrival by their circles' radii, not on the way).

While it holds, the vehicle streams its guidance (NAV_CONTROLLER_OUTPUT) and home: a phase
counts as flown once the vehicle is in the mode, within `ON_CIRCLE_M` of its circle and
`ON_ALTITUDE_M` of its altitude for `SETTLED_S` swarm seconds. The member reports `failed` when
the vehicle refuses, and the planned arrival (the ground station's deadline) as it goes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.net.commands import Hold, Rtl
from companion.vehicle_link import OwnState, VehicleLink
from vehicle.control import HOLD_ON_LAYER_COMMAND
from vehicle.geo import LocalFrame
from vehicle.model import Mode

ON_CIRCLE_M = 25.0  # at most this far off the circle it flies
ON_ALTITUDE_M = 5.0  # and off the layer's altitude
SETTLED_S = 10.0  # for this long (a quarter turn on a 200 m circle at 30 m/s), to count as circling
NAV_FRESH_S = 2.0  # guidance older than this says nothing
# ... or than this many of its own periods: a live vehicle streams at wall-clock rates, so at
# --speedup 10 its 2 Hz comes every 5 swarm seconds, and guidance that is as fresh as the stream
# can be must count
NAV_FRESH_PERIODS = 2.5
CLIMB_MPS = 2.0  # the arrival estimate's climb (or descent) rate to the layer
MIN_GROUND_MPS = 10.0  # and its ground speed at the least
CIRCLE_ENTRY_S = 30.0  # turning onto a circle: a half turn of a 300 m circle at 30 m/s
STEADY_MPS = 0.5  # a peer whose altitude changes slower than this is on its layer


def goal_of(spec: Rtl | Hold) -> Mode:
    return Mode.RTL if isinstance(spec, Rtl) else Mode.LOITER


@dataclass(slots=True)
class LayerHold:
    """One member's `rtl` or `hold`: the mode it ends in, the one it flies now, since when it circles."""

    command_id: int
    goal: Mode  # RTL (circle home) or LOITER (circle here)
    flying: Mode = Mode.LOITER  # every hold starts by circling where it is
    circling_since_s: float | None = None
    reported: bool = False  # done or failed, said once
    arrival_due: bool = True  # a planned arrival to report for the phase flown now

    def start(self, link: VehicleLink, now_s: float) -> None:
        link.command(HOLD_ON_LAYER_COMMAND, [float(self.flying)], now_s)
        link.watch_nav(True, now_s)

    def arrival_s(self, link: VehicleLink, now_s: float) -> float | None:
        """When it will be done, once per phase (the ground station's deadline follows it): the
        climb to the layer here, then (an rtl) the leg home at today's ground speed, each phase
        with the entry onto its circle and `SETTLED_S`. None until guidance and home are heard."""
        s = link.state
        home_m = _distance_home_m(link)
        if not self.arrival_due or not _nav_fresh(s, now_s) or home_m is None:
            return None
        self.arrival_due = False
        ground_mps = max(s.groundspeed_mps, MIN_GROUND_MPS)
        phase_s = CIRCLE_ENTRY_S + SETTLED_S
        here_s = abs(s.alt_error_m) / CLIMB_MPS + phase_s if self.flying == Mode.LOITER else 0.0
        home_s = home_m / ground_mps + phase_s if self.goal == Mode.RTL else 0.0
        return now_s + here_s + home_s

    def step(self, link: VehicleLink, now_s: float, peers_on_layers: bool) -> str | None:
        """ "done", why it failed (once each), or None while it is on its way; heads home once it
        circles on its layer here and `peers_on_layers` (an rtl)."""
        if self.reported:
            return None
        result = link.command_results.get(HOLD_ON_LAYER_COMMAND)
        if result is not None and result != mavlink.MAV_RESULT_ACCEPTED:
            self.reported = True
            return f"the vehicle refused to {self.flying.name} on its layer (MAV_RESULT {result})"
        if not self._on_circle(link, now_s):
            self.circling_since_s = None
            return None
        if self.circling_since_s is None:
            self.circling_since_s = now_s
        if now_s - self.circling_since_s < SETTLED_S:
            return None
        if self.flying == self.goal:
            self.reported = True
            return "done"
        if peers_on_layers:
            self.flying, self.circling_since_s, self.arrival_due = self.goal, None, True
            link.command(HOLD_ON_LAYER_COMMAND, [float(self.goal)], now_s)
        return None

    def _on_circle(self, link: VehicleLink, now_s: float) -> bool:
        s = link.state
        return (
            s.mode == self.flying
            and _nav_fresh(s, now_s)
            and abs(s.xtrack_error_m) <= ON_CIRCLE_M
            and abs(s.alt_error_m) <= ON_ALTITUDE_M
        )


def _nav_fresh(s: OwnState, now_s: float) -> bool:
    """Guidance heard, and within NAV_FRESH_S or NAV_FRESH_PERIODS of its own stream's period."""
    return s.nav_s >= 0.0 and now_s - s.nav_s <= max(NAV_FRESH_S, NAV_FRESH_PERIODS * s.nav_period_s)


def _distance_home_m(link: VehicleLink) -> float | None:
    s = link.state
    if s.home_deg is None:
        return None
    return math.hypot(*LocalFrame(*s.home_deg).to_local(s.lat_deg, s.lon_deg))
