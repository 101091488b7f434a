"""The pilot: flies the agreed route on the companion's own vehicle (no consensus here).

`fly(outcome, launch_at_s, now_s)` turns a planned route into a mission and uploads it;
`control(now_s, pose_at)`, every `control_period_s`, starts the mission once the vehicle has
accepted it (AUTO; from the catapult: arm and launch at the launch time), commands the
time-of-arrival airspeed, and says what happened for the agent to report: the upload failed,
the slot was reached (`arrival_s`), or the aircraft has settled there (`slot_error_m`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from companion.agent_config import AgentConfig
from companion.flight import RouteFlight
from companion.plan_runs import PlanOutcome
from companion.planning.types import Pose
from companion.vehicle_link import TransferStatus, VehicleLink
from vehicle.geo import LocalFrame
from vehicle.model import MissionItem, Mode

TAKEOFF_ALT_M = 30.0  # catapult climb-out; AUTO then climbs to the route altitude
HOLD_SNAP_M = 20.0  # an aircraft this close to its slot plans the next command from the slot
HOLD_SNAP_DEG = 10.0  # and this close to the formation heading


@dataclass(frozen=True, slots=True)
class FlightEvent:
    """What one control step saw: the mission upload `failed` (with `error`), the slot was just
    reached (`arrived_s`, once per flight), the aircraft has settled in it (`settled_error_m`,
    every step from then on); the last two can come in one step."""

    failed: bool = False
    error: str = ""
    arrived_s: float | None = None
    settled_error_m: float | None = None


class Pilot:
    """The route flight of one aircraft through its VehicleLink."""

    def __init__(self, config: AgentConfig, link: VehicleLink, frame: LocalFrame) -> None:
        self.config = config
        self.link = link
        self.frame = frame
        self.flight: RouteFlight | None = None
        self._next_control_s = 0.0
        self._airspeed_cmd = config.kin.speed_mps
        self._mission_started = False
        self._launch_at_s: float | None = None  # catapult launch time of an assembly
        self._transit_offset_m = 0.0  # the route's altitude layer (m above the formation altitude)

    def fly(self, outcome: PlanOutcome, launch_at_s: float | None, now_s: float) -> None:
        """Upload the route as the vehicle's mission; it starts once accepted (see `control`)."""
        c = self.config
        self.flight = RouteFlight(
            outcome.route, outcome.arrival_s, outcome.slot_xy, outcome.heading_deg, outcome.kin, c.tuning
        )
        lat, lon = self.frame.to_geodetic(0.0, 0.0)
        home = MissionItem(
            seq=0,
            command=mavlink2.MAV_CMD_NAV_WAYPOINT,
            frame=mavlink2.MAV_FRAME_GLOBAL,
            lat_deg=lat,
            lon_deg=lon,
            alt_m=0.0,
        )
        mission = self.flight.mission(home, self.frame.to_geodetic, c.altitude_m, outcome.altitude_offset_m)
        self.link.upload_mission(mission, now_s)
        self._transit_offset_m = outcome.altitude_offset_m
        self._mission_started = False
        self._launch_at_s = launch_at_s

    def stop(self) -> None:
        """Fly no route. The vehicle's airspeed target is then not ours to know (a console may
        set it): the next route commands its airspeed afresh."""
        self.flight = None
        self._airspeed_cmd = math.inf

    def altitude_target_m(self) -> float | None:
        """The altitude the autopilot is flying to now, above the formation altitude: the route's
        transit layer until arrival (settling leg included), then the slot line's 0
        (`companion.flight.mission_points`); None without a route (it holds its altitude)."""
        flight = self.flight
        if flight is None:
            return None
        return self._transit_offset_m if flight.arrived_at_s is None else 0.0

    def planning_pose(
        self, now_s: float, at_s: float, pose_at: Callable[[float], Pose | None]
    ) -> Pose | None:
        """Where the next plan starts this aircraft at `at_s`: its slot, moving with the formation,
        while it holds it (settled, within `HOLD_SNAP_M`); else its own pose predicted to `at_s`.
        Planning from the formation as agreed, not as measured a metre off, makes every member's
        plan (and the preview's) the same, and keeps noise from flipping the planner's ties.
        The altitude is the predicted one either way (on the slot line: the formation's, 0)."""
        pose = pose_at(at_s)
        flight = self.flight
        now = pose_at(now_s)
        if flight is None or pose is None or now is None or flight.arrived_at_s is None:
            return pose
        settled = now_s >= flight.arrived_at_s + self.config.schedule.settle_s
        off_m = float(np.hypot(*(flight.slot_at(now_s) - now.xy)))
        heading_off = abs((now.heading_deg - flight.heading_deg + 180.0) % 360.0 - 180.0)
        if not (settled and off_m <= HOLD_SNAP_M and heading_off <= HOLD_SNAP_DEG):
            return pose
        x, y = flight.slot_at(at_s)
        return Pose(float(x), float(y), flight.heading_deg, pose.alt_offset_m)

    def control(self, now_s: float, pose_at: Callable[[float], Pose | None]) -> FlightEvent | None:
        """One control step (at most every control_period_s); `pose_at(t)` is the aircraft's pose
        from its telemetry. None when there is nothing to say."""
        flight = self.flight
        if flight is None or now_s < self._next_control_s:
            return None
        self._next_control_s = now_s + self.config.control_period_s
        link = self.link
        if link.mission_status is TransferStatus.FAILED:
            self.flight = None
            return FlightEvent(failed=True, error=link.mission_error)
        if link.mission_status is not TransferStatus.ACCEPTED:
            return None
        if not self._mission_started and not self._start_mission(now_s):
            return None
        pose = pose_at(now_s)
        if pose is None:
            return None
        was_arrived = flight.arrived_at_s is not None
        speed = flight.update(pose.xy, now_s, link.state.airspeed_mps, link.state.groundspeed_mps)
        if abs(speed - self._airspeed_cmd) > 0.05:
            self._airspeed_cmd = speed
            link.set_airspeed(speed, now_s)
        arrived_s = flight.arrived_at_s
        if arrived_s is None:
            return None
        settled = now_s >= arrived_s + self.config.schedule.settle_s
        if was_arrived and not settled:
            return None
        return FlightEvent(
            arrived_s=None if was_arrived else arrived_s,
            settled_error_m=float(np.hypot(*(flight.slot_at(now_s) - pose.xy))) if settled else None,
        )

    def _start_mission(self, now_s: float) -> bool:
        """AUTO on the uploaded route; from the catapult: arm and launch at the launch time."""
        link = self.link
        if link.state.mode != Mode.AUTO:
            link.set_mode(Mode.AUTO, now_s)
        if self._launch_at_s is not None:
            if now_s < self._launch_at_s:
                return False
            link.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, [1.0], now_s)
            link.command(mavlink2.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, 0, 0, 0, TAKEOFF_ALT_M], now_s)
        self._mission_started = True
        return True
