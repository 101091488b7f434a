"""Flight commands: COMMAND_LONG / COMMAND_INT and SET_MODE turned into AircraftControl calls.

Each handler checks its parameters first (NaN, out-of-range coordinates, unknown modes are
MAV_RESULT_DENIED), then asks the aircraft; an aircraft refusal is MAV_RESULT_FAILED with the
aircraft's reason, which the endpoint also sends as STATUSTEXT. Commands we do not implement are
MAV_RESULT_UNSUPPORTED. Nothing here raises on bad input.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from vehicle.model import AircraftControl, CommandResult, Mode

M = mavlink2
ARM_FORCE_MAGIC = 21196
_MODES = {int(m): m for m in Mode}
_MAX_ALT_REL_M = 10_000.0
_MIN_ALT_REL_M = -500.0
_MSL_FRAMES = frozenset({M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT})
_REL_FRAMES = frozenset({M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})


@dataclass(slots=True)
class Command:
    """A command from COMMAND_LONG or COMMAND_INT; x/y are degrees for positional commands."""

    command: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: float
    y: float
    z: float
    frame: int | None = None  # None: COMMAND_LONG (no frame; altitude taken as relative to home)

    @staticmethod
    def from_long(msg: mavlink2.MAVLink_command_long_message) -> Command:
        return Command(
            msg.command, msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7
        )

    @staticmethod
    def from_int(msg: mavlink2.MAVLink_command_int_message) -> Command:
        return Command(
            msg.command,
            msg.param1,
            msg.param2,
            msg.param3,
            msg.param4,
            msg.x / 1e7,
            msg.y / 1e7,
            msg.z,
            msg.frame,
        )


@dataclass(slots=True, frozen=True)
class Outcome:
    """MAV_RESULT and, when refused, the reason a console should show."""

    result: int
    reason: str = ""


ACCEPTED = Outcome(M.MAV_RESULT_ACCEPTED)
UNSUPPORTED = Outcome(M.MAV_RESULT_UNSUPPORTED)


def denied(reason: str) -> Outcome:
    return Outcome(M.MAV_RESULT_DENIED, reason)


def _from_result(result: CommandResult) -> Outcome:
    return ACCEPTED if result.accepted else Outcome(M.MAV_RESULT_FAILED, result.reason or "refused")


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def mode_from_set_mode(base_mode: float, custom_mode: float) -> Mode | None:
    """The ArduPlane mode a SET_MODE / DO_SET_MODE asks for; None if not a custom-mode request we know."""
    if not _finite(base_mode, custom_mode) or not int(base_mode) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return None
    return _MODES.get(int(custom_mode)) if custom_mode == int(custom_mode) else None


class FlightCommands:
    """Executes flight commands on one aircraft."""

    def __init__(self, aircraft: AircraftControl) -> None:
        self._aircraft = aircraft
        self._handlers: dict[int, Callable[[Command], Outcome]] = {
            M.MAV_CMD_COMPONENT_ARM_DISARM: self._arm,
            M.MAV_CMD_NAV_TAKEOFF: self._takeoff,
            M.MAV_CMD_DO_SET_MODE: self._set_mode_cmd,
            M.MAV_CMD_DO_REPOSITION: self._reposition,
            M.MAV_CMD_DO_CHANGE_SPEED: self._change_speed,
            M.MAV_CMD_NAV_RETURN_TO_LAUNCH: self._rtl,
            M.MAV_CMD_MISSION_START: self._mission_start,
            M.MAV_CMD_DO_SET_MISSION_CURRENT: self._set_mission_current,
            M.MAV_CMD_NAV_LOITER_UNLIM: self._loiter,
        }

    def handles(self, command: int) -> bool:
        return command in self._handlers

    def execute(self, cmd: Command) -> Outcome:
        handler = self._handlers.get(cmd.command)
        return UNSUPPORTED if handler is None else handler(cmd)

    def set_mode(self, mode: Mode | None) -> Outcome:
        if mode is None:
            return denied("unknown mode")
        return _from_result(self._aircraft.set_mode(mode))

    # handlers ---------------------------------------------------------------------------------
    def _arm(self, cmd: Command) -> Outcome:
        if cmd.param1 not in (0.0, 1.0):
            return denied("arm: param1 must be 0 or 1")
        return _from_result(self._aircraft.arm(cmd.param1 == 1.0, force=cmd.param2 == ARM_FORCE_MAGIC))

    def _takeoff(self, cmd: Command) -> Outcome:
        alt = cmd.z
        if math.isnan(alt) or alt == 0.0:
            return _from_result(self._aircraft.takeoff(None))
        alt_rel = self._alt_rel_m(alt, cmd.frame)
        if alt_rel is None or not 0.0 < alt_rel <= _MAX_ALT_REL_M:
            return denied("takeoff: altitude out of range")
        return _from_result(self._aircraft.takeoff(alt_rel))

    def _set_mode_cmd(self, cmd: Command) -> Outcome:
        return self.set_mode(mode_from_set_mode(cmd.param1, cmd.param2))

    def _reposition(self, cmd: Command) -> Outcome:
        """DO_REPOSITION: fly to a point in GUIDED (switching to GUIDED if param2 asks for it)."""
        if not _finite(cmd.x, cmd.y) or not (-90.0 <= cmd.x <= 90.0 and -180.0 <= cmd.y <= 180.0):
            return denied("reposition: latitude/longitude out of range")
        alt_rel = self._alt_rel_m(cmd.z, cmd.frame)
        if alt_rel is None:
            return denied("reposition: bad altitude or frame")
        aircraft = self._aircraft
        if aircraft.state().mode != Mode.GUIDED:
            if not (_finite(cmd.param2) and int(cmd.param2) & M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE):
                return Outcome(M.MAV_RESULT_FAILED, "reposition: not in GUIDED")
            switched = aircraft.set_mode(Mode.GUIDED)
            if not switched.accepted:
                return _from_result(switched)
        if _finite(cmd.param1) and cmd.param1 > 0.0:
            speed = aircraft.set_airspeed(cmd.param1)
            if not speed.accepted:
                return _from_result(speed)
        return _from_result(aircraft.goto(cmd.x, cmd.y, alt_rel))

    def goto_global(self, lat_deg: float, lon_deg: float, alt_m: float, frame: int) -> Outcome:
        """SET_POSITION_TARGET_GLOBAL_INT: only honoured in GUIDED, as ArduPlane does."""
        if self._aircraft.state().mode != Mode.GUIDED:
            return Outcome(M.MAV_RESULT_FAILED, "position target ignored: not in GUIDED")
        if not (-90.0 <= lat_deg <= 90.0 and -180.0 <= lon_deg <= 180.0):
            return denied("position target out of range")
        alt_rel = self._alt_rel_m(alt_m, frame)
        if alt_rel is None:
            return denied("position target: bad altitude or frame")
        return _from_result(self._aircraft.goto(lat_deg, lon_deg, alt_rel))

    def _change_speed(self, cmd: Command) -> Outcome:
        speed = cmd.param2
        if not _finite(speed) or speed == -1.0:
            return ACCEPTED  # -1: no change, per the command definition
        if speed <= 0.0:
            return denied("change speed: speed must be positive")
        return _from_result(self._aircraft.set_airspeed(speed))

    def _rtl(self, cmd: Command) -> Outcome:
        return _from_result(self._aircraft.set_mode(Mode.RTL))

    def _loiter(self, cmd: Command) -> Outcome:
        return _from_result(self._aircraft.set_mode(Mode.LOITER))

    def _mission_start(self, cmd: Command) -> Outcome:
        aircraft = self._aircraft
        first = cmd.param1
        if _finite(first) and first >= 1.0:
            current = aircraft.set_mission_current(int(first))
            if not current.accepted:
                return _from_result(current)
        return _from_result(aircraft.set_mode(Mode.AUTO))

    def _set_mission_current(self, cmd: Command) -> Outcome:
        if not _finite(cmd.param1) or cmd.param1 < 0 or cmd.param1 != int(cmd.param1):
            return denied("set current: bad sequence number")
        return _from_result(self._aircraft.set_mission_current(int(cmd.param1)))

    def _alt_rel_m(self, alt_m: float, frame: int | None) -> float | None:
        """Altitude above home for a command's frame (COMMAND_LONG: already relative)."""
        if not math.isfinite(alt_m):
            return None
        if frame is None or frame in _REL_FRAMES:
            rel = alt_m
        elif frame in _MSL_FRAMES:
            rel = alt_m - self._aircraft.home.alt_msl_m
        else:
            return None
        return rel if _MIN_ALT_REL_M <= rel <= _MAX_ALT_REL_M else None
