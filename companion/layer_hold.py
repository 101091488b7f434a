"""The swarm's `rtl` and `hold` as one companion flies them: its vehicle's own layer and circle.

An `rtl` or `hold` stops whatever plan the companion flies and asks its vehicle for RTL (circle
home) or LOITER (circle where it is) on the aircraft's own altitude layer and circle
(`vehicle.control.HOLD_ON_LAYER_COMMAND`: the vehicle's failsafe rule, so two aircraft are
always a layer or a ring apart). While it holds, the vehicle streams its guidance
(NAV_CONTROLLER_OUTPUT): the member reports `done` once the vehicle is in the mode and has
stayed on its circle and at its altitude for `SETTLED_S` swarm seconds, and `failed` when
the vehicle refuses. The aircraft keeps circling until the next command.
"""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.net.commands import Hold, Rtl
from companion.vehicle_link import VehicleLink
from vehicle.control import HOLD_ON_LAYER_COMMAND
from vehicle.model import Mode

ON_CIRCLE_M = 25.0  # at most this far off the circle it flies
ON_ALTITUDE_M = 5.0  # and off the layer's altitude
SETTLED_S = 5.0  # for this long, to count as circling
NAV_FRESH_S = 2.0  # guidance older than this says nothing


def mode_of(spec: Rtl | Hold) -> Mode:
    return Mode.RTL if isinstance(spec, Rtl) else Mode.LOITER


@dataclass(slots=True)
class LayerHold:
    """One member's `rtl` or `hold`: what it asked its vehicle, and since when it circles."""

    command_id: int
    mode: Mode
    circling_since_s: float | None = None
    reported: bool = False  # done or failed, said once

    def start(self, link: VehicleLink, now_s: float) -> None:
        link.command(HOLD_ON_LAYER_COMMAND, [float(self.mode)], now_s)
        link.watch_nav(True, now_s)

    def outcome(self, link: VehicleLink, now_s: float) -> str | None:
        """ "done", or why it failed, once; None while the vehicle is on its way."""
        if self.reported:
            return None
        result = link.command_results.get(HOLD_ON_LAYER_COMMAND)
        if result is not None and result != mavlink.MAV_RESULT_ACCEPTED:
            self.reported = True
            return f"the vehicle refused to {self.mode.name} on its layer (MAV_RESULT {result})"
        if not self._on_circle(link, now_s):
            self.circling_since_s = None
            return None
        if self.circling_since_s is None:
            self.circling_since_s = now_s
        if now_s - self.circling_since_s < SETTLED_S:
            return None
        self.reported = True
        return "done"

    def _on_circle(self, link: VehicleLink, now_s: float) -> bool:
        s = link.state
        return (
            s.mode == self.mode
            and now_s - s.nav_s <= NAV_FRESH_S
            and abs(s.xtrack_error_m) <= ON_CIRCLE_M
            and abs(s.alt_error_m) <= ON_ALTITUDE_M
        )
