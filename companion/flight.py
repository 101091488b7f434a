"""Flying a planned route and holding the slot after it (pure; the agent feeds it telemetry).

`RouteFlight` turns a planned route into a mission (seq 0 home, the route's corners, then a
long leg straight on along the slot line so the aircraft keeps its slot after arrival), tracks
progress along the flown path, detects arrival, and gives the airspeed to command: time-of-
arrival control while on the route, along-track slot keeping after it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from companion.arrival import RouteProgress, TrackingBias, arrival_airspeed, hold_airspeed
from companion.planning.geometry import unit
from companion.planning.types import FloatArray, Kinematics, Route
from vehicle.model import MissionItem

CONTINUE_M = 30_000.0  # length of the slot line flown after arrival
NEAR_END_M = 60.0  # arrival is judged only this close to the route's end

ToGeodetic = Callable[[float, float], tuple[float, float]]


@dataclass(frozen=True, slots=True)
class FlightTuning:
    toa_loop: bool = True
    max_speed_delta_mps: float = 4.0  # on the route (time-of-arrival loop)
    # On the slot line: a 0.08 /s gain within +- 4 m/s left 6-12 m of along-track error in
    # moderate turbulence, gusts of 4-5 m/s along the track saturating it for 10 s at a time
    # (docs/turbulence.md); the airframe flies 24-36 m/s with room (stall 15.5 m/s).
    hold_speed_delta_mps: float = 6.0
    hold_gain_per_s: float = 0.15
    bias_time_const_s: float = 20.0  # `TrackingBias`; 0: no correction


def mission_points(
    route: Route, slot_xy: FloatArray, heading_deg: float, altitude_m: float, transit_offset_m: float = 0.0
) -> list[tuple[float, float, float]]:
    """The mission after home, as (x, y, altitude): the route's corners and its end (the slot,
    settling leg included) at the transit layer, then the slot line `CONTINUE_M` straight on."""
    corners = [(float(x), float(y)) for x, y in route.waypoints[1:]]
    end = np.asarray(slot_xy, dtype=float) + CONTINUE_M * unit(heading_deg)
    # The transit layer holds through the settling leg: back to the formation altitude only on the
    # slot line, where every neighbour is a slot spacing away.
    transit = altitude_m + transit_offset_m
    return [(x, y, transit) for x, y in corners] + [(float(end[0]), float(end[1]), altitude_m)]


class RouteFlight:
    """One aircraft's route to its slot, its arrival time and its slot afterwards."""

    def __init__(
        self,
        route: Route,
        arrival_s: float,
        slot_xy: FloatArray,
        heading_deg: float,
        kin: Kinematics,
        tuning: FlightTuning,
    ) -> None:
        self.route = route
        self.arrival_s = arrival_s  # planned, common to the swarm
        self.slot_xy = np.asarray(slot_xy, dtype=float)
        self.heading_deg = heading_deg
        self.direction = unit(heading_deg)
        self.kin = kin
        self.tuning = tuning
        self.progress = RouteProgress(route, kin.turn_radius_m)
        self.arrived_at_s: float | None = None
        self.remaining_m = self.progress.length_m
        self.bias = TrackingBias(time_const_s=max(tuning.bias_time_const_s, 1e-3))
        self._command_mps = kin.speed_mps  # what the last update asked for
        self._updated_s: float | None = None

    def mission(
        self, home: MissionItem, to_geodetic: ToGeodetic, altitude_m: float, transit_offset_m: float = 0.0
    ) -> list[MissionItem]:
        """Home, then `mission_points` as waypoints."""
        items = [home]
        points = mission_points(self.route, self.slot_xy, self.heading_deg, altitude_m, transit_offset_m)
        for seq, (x, y, alt) in enumerate(points, start=1):
            lat, lon = to_geodetic(float(x), float(y))
            items.append(
                MissionItem(
                    seq=seq,
                    command=mavlink2.MAV_CMD_NAV_WAYPOINT,
                    frame=mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                    lat_deg=lat,
                    lon_deg=lon,
                    alt_m=alt,
                )
            )
        return items

    def slot_at(self, now_s: float) -> FloatArray:
        """Where the slot is at now_s: it moves with the formation at the formation speed."""
        return self.slot_xy + (now_s - self.arrival_s) * self.kin.speed_mps * self.direction

    def update(self, xy: FloatArray, now_s: float, airspeed_mps: float, groundspeed_mps: float) -> float:
        """Track progress from position `xy`; returns the airspeed to command, less how much
        faster than commanded the autopilot flies (`TrackingBias`)."""
        last_s, self._updated_s = self._updated_s, now_s
        if airspeed_mps > 1.0 and last_s is not None and self.tuning.bias_time_const_s > 0.0:
            self.bias = self.bias.update(airspeed_mps, self._command_mps, now_s - last_s)
        self._command_mps = self._speed(xy, now_s, airspeed_mps, groundspeed_mps)
        return self._command_mps

    def _speed(self, xy: FloatArray, now_s: float, airspeed_mps: float, groundspeed_mps: float) -> float:
        v = self.kin.speed_mps
        delta = self.tuning.max_speed_delta_mps
        wind_along = groundspeed_mps - airspeed_mps if airspeed_mps > 1.0 else 0.0
        if self.arrived_at_s is None:
            self.remaining_m = self.progress.remaining_m(xy)
            past_m = float(np.dot(xy - self.slot_xy, self.direction))
            if self.remaining_m <= NEAR_END_M and past_m >= 0.0:
                # Interpolate when the slot's line abeam was crossed, at the current ground speed.
                self.arrived_at_s = now_s - past_m / max(groundspeed_mps, 1.0)
            elif self.tuning.toa_loop:
                toa = arrival_airspeed(self.remaining_m, self.arrival_s - now_s, wind_along, v, delta)
                return toa - self.bias.bias_mps
            else:
                return v
        along = float(np.dot(self.slot_at(now_s) - xy, self.direction))
        if not self.tuning.toa_loop:
            return v
        t = self.tuning
        return (
            hold_airspeed(along, v, wind_along, t.hold_gain_per_s, t.hold_speed_delta_mps)
            - self.bias.bias_mps
        )
