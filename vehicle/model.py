"""The vehicle's public model: the types the autopilot core and the MAVLink endpoint share.

This is the seam between `vehicle.aircraft` (JSBSim + autopilot, owns the physics) and
`vehicle.mavlink` (owns the protocol). Neither imports the other's internals; both speak
these types. Units are in the names: metres, m/s, degrees unless `_rad`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import IntEnum
from typing import NamedTuple, Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink2


class Mode(IntEnum):
    """Flight modes, numbered as ArduPlane's custom modes (pymavlink's PLANE_MODE_*) so MAVLink
    consoles name them: MANUAL 0, CIRCLE 1, FBWA 5, CRUISE 7, AUTO 10, RTL 11, LOITER 12,
    TAKEOFF 13, GUIDED 15."""

    MANUAL = mavlink2.PLANE_MODE_MANUAL
    CIRCLE = mavlink2.PLANE_MODE_CIRCLE
    FBWA = mavlink2.PLANE_MODE_FLY_BY_WIRE_A
    CRUISE = mavlink2.PLANE_MODE_CRUISE
    AUTO = mavlink2.PLANE_MODE_AUTO
    RTL = mavlink2.PLANE_MODE_RTL
    LOITER = mavlink2.PLANE_MODE_LOITER
    TAKEOFF = mavlink2.PLANE_MODE_TAKEOFF
    GUIDED = mavlink2.PLANE_MODE_GUIDED


@dataclass(slots=True)
class VehicleState:
    """Everything telemetry needs about the aircraft at one instant (simulated time)."""

    time_s: float = 0.0
    lat_deg: float = 0.0
    lon_deg: float = 0.0
    alt_msl_m: float = 0.0
    alt_rel_m: float = 0.0  # above home
    x_east_m: float = 0.0  # local plane from home
    y_north_m: float = 0.0
    vn_mps: float = 0.0
    ve_mps: float = 0.0
    vd_mps: float = 0.0
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    rollspeed_radps: float = 0.0
    pitchspeed_radps: float = 0.0
    yawspeed_radps: float = 0.0
    airspeed_mps: float = 0.0
    groundspeed_mps: float = 0.0
    heading_deg: float = 0.0  # compass, 0 = north
    climb_mps: float = 0.0
    throttle: float = 0.0  # 0..1
    armed: bool = False
    mode: Mode = Mode.MANUAL
    in_air: bool = False
    battery_remaining: float = 1.0  # 0..1 of BATT_CAPACITY
    battery_voltage_v: float = 0.0
    battery_current_a: float = 0.0
    battery_consumed_mah: float = 0.0  # charge drawn since start
    battery_energy_j: float = 0.0  # energy drawn since start

    def fill_flight(self, f: FlightSample, home_alt_msl_m: float) -> None:
        """The flying fields, derived from what the airframe's physics measured (every airframe:
        JSBSim and the point mass alike); battery and ground fields are not touched."""
        self.lat_deg, self.lon_deg = f.lat_deg, f.lon_deg
        self.alt_rel_m = f.alt_rel_m
        self.alt_msl_m = f.alt_rel_m + home_alt_msl_m
        self.x_east_m, self.y_north_m = f.x_m, f.y_m
        self.vn_mps, self.ve_mps, self.vd_mps = f.vn_mps, f.ve_mps, -f.climb_mps
        self.climb_mps = f.climb_mps
        self.airspeed_mps = f.airspeed_mps
        self.groundspeed_mps = math.hypot(f.vn_mps, f.ve_mps)
        self.roll_rad, self.pitch_rad = f.roll_rad, f.pitch_rad
        yaw = f.heading_rad
        self.yaw_rad = yaw if yaw <= math.pi else yaw - 2.0 * math.pi
        self.heading_deg = math.degrees(yaw) % 360.0
        self.rollspeed_radps, self.pitchspeed_radps, self.yawspeed_radps = f.body_rates_radps
        self.throttle = f.throttle


class FlightSample(NamedTuple):
    """What a flying airframe's physics measures at one instant (`VehicleState.fill_flight`
    derives telemetry from it): local plane from home, metres above home, compass heading."""

    lat_deg: float
    lon_deg: float
    x_m: float
    y_m: float
    alt_rel_m: float
    vn_mps: float
    ve_mps: float
    climb_mps: float
    airspeed_mps: float
    roll_rad: float
    pitch_rad: float
    heading_rad: float  # compass, 0 = north
    body_rates_radps: tuple[float, float, float]  # p, q, r
    throttle: float  # 0..1, the throttle position


@dataclass(slots=True)
class NavStatus:
    """Guidance state for NAV_CONTROLLER_OUTPUT."""

    nav_roll_deg: float = 0.0
    nav_pitch_deg: float = 0.0
    nav_bearing_deg: float = 0.0
    target_bearing_deg: float = 0.0
    wp_dist_m: float = 0.0
    alt_error_m: float = 0.0
    airspeed_error_mps: float = 0.0
    xtrack_error_m: float = 0.0


@dataclass(slots=True)
class MissionItem:
    """One mission item as MAVLink carries it (MISSION_ITEM_INT semantics, degrees not 1e7).

    `command` is a MAV_CMD number, `frame` a MAV_FRAME number. Seq 0 is home (ArduPilot).
    """

    seq: int
    command: int
    frame: int = 3  # MAV_FRAME_GLOBAL_RELATIVE_ALT
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    lat_deg: float = 0.0
    lon_deg: float = 0.0
    alt_m: float = 0.0
    autocontinue: bool = True


@dataclass(slots=True, frozen=True)
class CommandResult:
    """Outcome of a command: accepted, or denied with a short reason for STATUSTEXT."""

    accepted: bool
    reason: str = ""

    @staticmethod
    def ok() -> CommandResult:
        return CommandResult(True)

    @staticmethod
    def denied(reason: str) -> CommandResult:
        return CommandResult(False, reason)


@dataclass(slots=True, frozen=True)
class MissionItemReached:
    seq: int


@dataclass(slots=True, frozen=True)
class StatusText:
    severity: int  # MAV_SEVERITY
    text: str


Event = MissionItemReached | StatusText


@dataclass(slots=True, frozen=True)
class ParamSpec:
    """A tunable parameter: name (<= 16 chars, MAVLink limit), default and allowed range."""

    name: str
    default: float
    min: float
    max: float
    doc: str = ""
    integer: bool = False


@dataclass(slots=True)
class Home:
    lat_deg: float
    lon_deg: float
    alt_msl_m: float


class ParamStore(Protocol):
    """Named float parameters with ranges; set() refuses unknown names and out-of-range values."""

    def specs(self) -> Sequence[ParamSpec]: ...

    def get(self, name: str) -> float: ...

    def set(self, name: str, value: float) -> bool: ...


class AircraftControl(Protocol):
    """What the MAVLink endpoint (or a test) may ask of one aircraft.

    The core is driven: `step(now_s)` advances physics and autopilot to simulated time
    `now_s`; every other call takes effect at the next step.
    """

    home: Home
    params: ParamStore

    def step(self, now_s: float) -> None: ...

    @property
    def sim_time_s(self) -> float:
        """Simulated time reached by the last step (s); the failsafe counts in it."""
        ...

    def state(self) -> VehicleState: ...

    def nav_status(self) -> NavStatus: ...

    def arm(self, armed: bool, force: bool = False) -> CommandResult: ...

    def set_mode(self, mode: Mode) -> CommandResult: ...

    def hold_on_layer(self, mode: Mode, alt_rel_m: float, radius_m: float) -> CommandResult:
        """RTL (circle home) or LOITER (circle through here) at `alt_rel_m` above home on a
        `radius_m` circle: a failsafe flying its own altitude layer."""
        ...

    def takeoff(self, alt_rel_m: float | None = None) -> CommandResult: ...

    def set_mission(self, items: Sequence[MissionItem]) -> CommandResult: ...

    def mission(self) -> list[MissionItem]: ...

    @property
    def mission_current(self) -> int: ...

    def set_mission_current(self, seq: int) -> CommandResult: ...

    def goto(self, lat_deg: float, lon_deg: float, alt_rel_m: float) -> CommandResult: ...

    def set_airspeed(self, airspeed_mps: float) -> CommandResult: ...

    def drain_events(self) -> list[Event]: ...


@dataclass(slots=True)
class InitialState:
    """Where and how an aircraft starts (home = this point on the ground, or airborne)."""

    lat_deg: float = 47.0
    lon_deg: float = 8.0
    alt_msl_m: float = 0.0  # ground / home altitude
    heading_deg: float = 90.0
    airborne_alt_rel_m: float | None = None  # start in flight at this height, else on the catapult
    speed_mps: float = 30.0
    extra: dict[str, float] = field(default_factory=dict)
