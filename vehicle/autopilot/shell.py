"""Command rules of an autopilot-flown airframe, shared by every physics model behind it.

`AutopilotShell` is what `vehicle.aircraft.Aircraft` (JSBSim) and
`vehicle.kinematic.KinematicAircraft` (point mass) have in common: the ArduPlane-like answers
to arm, mode, takeoff, mission, goto and airspeed commands, on the catapult and in the air,
over one `core.Autopilot`, plus the battery and on-the-ground telemetry. A subclass owns the
physics: it says where the aircraft is (`_read_nav`), what it measures for telemetry
(`_flight_sample`) and how a catapult launch re-initialises it (`_launch`), and keeps `_armed`,
`_flying`, `_time_s`, `_k` and `_energy_j` current. No JSBSim import here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from vehicle.autopilot import mission as ms
from vehicle.autopilot.core import Autopilot
from vehicle.autopilot.types import NavInput
from vehicle.battery import pack_energy_j, read_battery
from vehicle.geo import LocalFrame
from vehicle.model import (
    CommandResult,
    Event,
    FlightSample,
    Home,
    InitialState,
    MissionItem,
    Mode,
    NavStatus,
    ParamStore,
    VehicleState,
)
from vehicle.params import Params

CATAPULT_EXIT_HEIGHT_M = 3.0
# Centre of gravity this close to the ground (the skids are 0.2 m below it): the flight is over.
GROUND_CONTACT_M = 0.5
MOTOR_POWER_W = 3000.0  # electrical power at full throttle, linear in throttle


class AutopilotShell:
    """Commands and mode rules over `ap`; subclasses provide the physics (see module docstring)."""

    initial: InitialState
    home: Home
    param_store: Params
    params: ParamStore  # the same store, typed as the Protocol's ParamStore
    frame: LocalFrame
    ap: Autopilot
    _armed: bool
    _flying: bool  # the physics is integrating (in the air)
    _time_s: float
    _k: int  # steps of the physics since its time origin
    _energy_j: float  # drawn from the battery so far
    _ground_latlon: tuple[float, float]  # on the catapult, or where it came down
    _state: VehicleState | None = None  # the last `state()`, for the instant `_state_key` names
    _state_key: tuple[float, int, bool, bool, Mode] | None = None

    # ------------------------------------------------------------------ physics hooks
    def _read_nav(self) -> NavInput:
        """The measured state for the autopilot (only called while flying)."""
        raise NotImplementedError

    def _flight_sample(self) -> FlightSample:
        """What the physics measures now, for telemetry (only called while flying; reads only)."""
        raise NotImplementedError

    def _launch(self, alt_rel_m: float, auto_after: bool) -> None:
        """Put the aircraft at the catapult exit and start the climb to `alt_rel_m`."""
        raise NotImplementedError

    def _settle_airborne(self, speed_mps: float) -> None:
        """After an airborne start: armed, `speed_mps` demanded, GUIDED on the current course."""
        self._armed = True
        lo, hi = self.params.get("AIRSPEED_MIN"), self.params.get("AIRSPEED_MAX")
        self.ap.speed_dem_mps = min(max(speed_mps, lo), hi)
        self.ap.hold_heading(self._read_nav(), Mode.GUIDED)

    # ------------------------------------------------------------------ telemetry helpers
    @property
    def sim_time_s(self) -> float:
        """Simulated time reached by the last step (s)."""
        return self._time_s

    def state(self) -> VehicleState:
        """Everything telemetry needs, at `sim_time_s` (one object per instant: do not mutate)."""
        key = (self._time_s, self._k, self._flying, self._armed, self.ap.mode)
        if key == self._state_key and self._state is not None:
            return self._state
        self._state = s = self._make_state()
        self._state_key = key
        return s

    def _make_state(self) -> VehicleState:
        s = VehicleState(time_s=self._time_s, armed=self._armed, mode=self.ap.mode, in_air=self._flying)
        self._fill_battery(s, self._energy_j)
        if not self._flying:
            self._fill_ground(s)
            return s
        s.fill_flight(self._flight_sample(), self.home.alt_msl_m)
        s.battery_current_a = s.throttle * MOTOR_POWER_W / max(s.battery_voltage_v, 1.0)
        return s

    def _fill_battery(self, s: VehicleState, energy_j: float) -> None:
        """Charge drawn, share left and voltage of the BATT_CAPACITY pack after `energy_j` drawn."""
        reading = read_battery(energy_j, self.params.get("BATT_CAPACITY"))
        s.battery_consumed_mah, s.battery_energy_j = reading.consumed_mah, reading.energy_j
        s.battery_remaining, s.battery_voltage_v = reading.remaining, reading.voltage_v

    def _motor_throttle(self, demand: float) -> float:
        """The throttle the motor gets: the demand while armed and the pack holds energy, else 0
        (an empty pack stops the motor; the aircraft glides)."""
        if not self._armed or self._energy_j >= pack_energy_j(self.params.get("BATT_CAPACITY")):
            return 0.0
        return demand

    def _fill_ground(self, s: VehicleState) -> None:
        """Position and heading while not flying: where it sits, at home altitude."""
        s.lat_deg, s.lon_deg = self._ground_latlon
        s.alt_msl_m = self.home.alt_msl_m
        s.x_east_m, s.y_north_m = self.frame.to_local(s.lat_deg, s.lon_deg)
        s.heading_deg = self.initial.heading_deg % 360.0
        s.yaw_rad = math.radians(s.heading_deg)

    def nav_status(self) -> NavStatus:
        return self.ap.nav_status()

    def drain_events(self) -> list[Event]:
        events = self.ap.events
        self.ap.events = []
        return events

    # ------------------------------------------------------------------ commands
    def arm(self, armed: bool, force: bool = False) -> CommandResult:
        if armed:
            if self._armed:
                return CommandResult.ok()
            if not self._flying and self.ap.mission.items == [] and self.ap.mode == Mode.AUTO:
                return CommandResult.denied("AUTO with no mission")
            self._armed = True
            self.ap.say("Armed")
            if not self._flying and self.ap.mode == Mode.TAKEOFF:
                self._launch(self.params.get("TKOFF_ALT"), auto_after=False)
            return CommandResult.ok()
        if self._flying and not force:
            return CommandResult.denied("in the air: disarming needs force")
        self._armed = False
        self.ap.say("Disarmed")
        return CommandResult.ok()

    def set_mode(self, mode: Mode) -> CommandResult:
        try:
            mode = Mode(mode)
        except ValueError:
            return CommandResult.denied(f"unknown mode {mode}")
        if self._flying:
            return self.ap.set_mode(mode, self._read_nav())
        if mode == Mode.AUTO and not self.ap.mission.flyable:
            return CommandResult.denied("AUTO needs a mission with at least one NAV item")
        if mode == Mode.AUTO and self._armed:
            first = self.ap.mission.current if self.ap.mission.current >= 1 else self.ap.mission.peek_nav(0)
            if first is not None and self.ap.mission.items[first].command == ms.NAV_TAKEOFF:
                self.ap.mission.current = first
                self._launch(ms.alt_rel_m(self.ap.mission.items[first], self.home.alt_msl_m), auto_after=True)
                self.ap.mode = Mode.AUTO
                self.ap.apply_leading_do()
                self.ap.say("Mode AUTO")
                return CommandResult.ok()
        self.ap.mode = mode
        self.ap.say(f"Mode {mode.name}")
        if mode == Mode.TAKEOFF and self._armed:
            self._launch(self.params.get("TKOFF_ALT"), auto_after=False)
        return CommandResult.ok()

    def hold_on_layer(self, mode: Mode, alt_rel_m: float, radius_m: float) -> CommandResult:
        """RTL or LOITER at a given altitude above home and circle radius (a failsafe's layer)."""
        if not self._flying:
            return CommandResult.denied("not flying")
        if not (math.isfinite(alt_rel_m) and 5.0 <= alt_rel_m <= 5000.0):
            return CommandResult.denied(f"hold altitude {alt_rel_m:g} m outside [5, 5000]")
        if not (math.isfinite(radius_m) and 20.0 <= radius_m <= 10_000.0):
            return CommandResult.denied(f"hold radius {radius_m:g} m outside [20, 10000]")
        return self.ap.hold_on_layer(mode, self._read_nav(), alt_rel_m, radius_m)

    def takeoff(self, alt_rel_m: float | None = None) -> CommandResult:
        alt = self.params.get("TKOFF_ALT") if alt_rel_m is None or alt_rel_m <= 0.0 else float(alt_rel_m)
        if not math.isfinite(alt) or alt > 5000.0:
            return CommandResult.denied(f"takeoff altitude {alt_rel_m} m is not plausible")
        if not self._armed:
            return CommandResult.denied("arm first")
        auto_after = self.ap.mode == Mode.AUTO and self.ap.mission.flyable
        if self._flying:
            self.ap.begin_takeoff(self._read_nav(), alt, auto_after)
            return CommandResult.ok()
        self._launch(alt, auto_after)
        return CommandResult.ok()

    def set_mission(self, items: Sequence[MissionItem]) -> CommandResult:
        result = self.ap.set_mission(items, self._read_nav() if self._flying else NavInput())
        if result.accepted:
            self.ap.say(f"Mission of {len(items)} items received")
        return result

    def mission(self) -> list[MissionItem]:
        return list(self.ap.mission.items)

    @property
    def mission_current(self) -> int:
        return self.ap.mission.current

    def set_mission_current(self, seq: int) -> CommandResult:
        return self.ap.set_mission_current(int(seq), self._read_nav() if self._flying else NavInput())

    def goto(self, lat_deg: float, lon_deg: float, alt_rel_m: float) -> CommandResult:
        if not self._flying:
            return CommandResult.denied("not flying: take off first")
        if not (-90.0 <= lat_deg <= 90.0 and -180.0 <= lon_deg <= 180.0) or not math.isfinite(alt_rel_m):
            return CommandResult.denied(f"goto target ({lat_deg}, {lon_deg}, {alt_rel_m}) is out of range")
        if not 5.0 <= alt_rel_m <= 5000.0:
            return CommandResult.denied(f"goto altitude {alt_rel_m:g} m outside [5, 5000]")
        x, y = self.frame.to_local(lat_deg, lon_deg)
        return self.ap.goto(x, y, alt_rel_m, self._read_nav())

    def set_airspeed(self, airspeed_mps: float) -> CommandResult:
        if not math.isfinite(airspeed_mps):
            return CommandResult.denied("airspeed must be a number")
        return self.ap.set_airspeed(float(airspeed_mps))
