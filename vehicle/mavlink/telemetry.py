"""Telemetry messages built from the aircraft's state: one builder per streamed MAVLink message.

`TelemetrySource` reads the aircraft once per poll (`refresh`) and encodes each message on demand
(`build(msg_id)` returns wire bytes), so a message due on several links is encoded once. The
frequent fixed-size messages go through `Encoder.pack_fields` (no pymavlink object per message);
the rare ones with array fields through pymavlink. Units on the wire follow the MAVLink
definitions (1e7 degrees, millimetres, cm/s, centidegrees); the conversions live only here.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from vehicle.battery import BatteryLevel
from vehicle.control import CONTROL_VALUE_NAME, Control
from vehicle.mavlink import identity
from vehicle.mavlink.codec import Encoder, Layout, Message
from vehicle.model import AircraftControl, Mode, NavStatus, VehicleState

_SENSORS = (
    mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink2.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink2.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink2.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE
    | mavlink2.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink2.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink2.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink2.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mavlink2.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink2.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink2.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink2.MAV_SYS_STATUS_SENSOR_BATTERY
)
# Health also carries "geofence not breached", as ArduPilot reports it (MAVProxy warns otherwise).
_HEALTH = _SENSORS | mavlink2.MAV_SYS_STATUS_GEOFENCE
# ArduPilot clears the battery's health bit once a battery failsafe has triggered
_HEALTH_BATTERY_FAILSAFE = _HEALTH & ~mavlink2.MAV_SYS_STATUS_SENSOR_BATTERY
_CHARGE_STATE = {
    BatteryLevel.OK: mavlink2.MAV_BATTERY_CHARGE_STATE_OK,
    BatteryLevel.LOW: mavlink2.MAV_BATTERY_CHARGE_STATE_LOW,
    BatteryLevel.CRITICAL: mavlink2.MAV_BATTERY_CHARGE_STATE_CRITICAL,
}
_INT32_MAX = 0x7FFFFFFF
_UINT16_MAX = 0xFFFF
_INT16_MAX = 0x7FFF
_UNKNOWN_CELLS = (_UINT16_MAX,) * 9
_UNKNOWN_CELLS_EXT = (0, 0, 0, 0)
_QUAT_IDENTITY = (1.0, 0.0, 0.0, 0.0)
_DEG_E7 = 1e7
M = mavlink2
_HEARTBEAT = Layout(M.MAVLink_heartbeat_message)
_SYS_STATUS = Layout(M.MAVLink_sys_status_message)
_GPS_RAW_INT = Layout(M.MAVLink_gps_raw_int_message)
_GLOBAL_POSITION_INT = Layout(M.MAVLink_global_position_int_message)
_ATTITUDE = Layout(M.MAVLink_attitude_message)
_VFR_HUD = Layout(M.MAVLink_vfr_hud_message)
_EXTENDED_SYS_STATE = Layout(M.MAVLink_extended_sys_state_message)
_NAV_CONTROLLER_OUTPUT = Layout(M.MAVLink_nav_controller_output_message)
_SYSTEM_TIME = Layout(M.MAVLink_system_time_message)


def _e7(deg: float) -> int:
    return round(deg * _DEG_E7)


def _cdeg(deg: float) -> int:
    """Centidegrees 0..35999, as GLOBAL_POSITION_INT.hdg and GPS_RAW_INT.cog want."""
    return round((deg % 360.0) * 100.0) % 36000


def _clamp(value: float, low: float, high: float) -> float:
    return low if value < low else high if value > high else value


class TelemetrySource:
    """Builds telemetry for one aircraft; `refresh()` once per poll, then `build(msg_id)`."""

    def __init__(
        self,
        aircraft: AircraftControl,
        encoder: Encoder,
        epoch_unix_s: float,
        control: Callable[[], Control] = lambda: Control.SWARM,
        battery_level: Callable[[], BatteryLevel] = lambda: BatteryLevel.OK,
    ) -> None:
        self._aircraft = aircraft
        self._control = control
        self._battery_level = battery_level
        self._encoder = encoder
        self._pack_fields = encoder.pack_fields
        self._mav = encoder.mav
        self._epoch_unix_s = epoch_unix_s
        self.state: VehicleState = aircraft.state()
        self._nav: NavStatus | None = None
        self.comm_drop_rate = 0.0  # 0..1, fraction of received frames that were bad
        self.build_errors = 0
        self._builders: dict[int, Callable[[], bytes]] = {
            mavlink2.MAVLINK_MSG_ID_HEARTBEAT: self._heartbeat,
            mavlink2.MAVLINK_MSG_ID_SYS_STATUS: self._sys_status,
            mavlink2.MAVLINK_MSG_ID_GPS_RAW_INT: self._gps_raw_int,
            mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self._global_position_int,
            mavlink2.MAVLINK_MSG_ID_ATTITUDE: self._attitude,
            mavlink2.MAVLINK_MSG_ID_VFR_HUD: self._vfr_hud,
            mavlink2.MAVLINK_MSG_ID_HOME_POSITION: self._home_position,
            mavlink2.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self._extended_sys_state,
            mavlink2.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT: self._nav_controller_output,
            mavlink2.MAVLINK_MSG_ID_MISSION_CURRENT: self._mission_current,
            mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS: self._battery_status,
            mavlink2.MAVLINK_MSG_ID_SYSTEM_TIME: self._system_time,
            mavlink2.MAVLINK_MSG_ID_NAMED_VALUE_INT: self._control_value,
        }

    def message_ids(self) -> tuple[int, ...]:
        """Every message id this source can build (what SET_MESSAGE_INTERVAL / REQUEST_MESSAGE accept)."""
        return tuple(self._builders)

    def can_build(self, msg_id: int) -> bool:
        return msg_id in self._builders

    def refresh(self) -> None:
        """Read the aircraft's state for this poll; guidance status is read lazily."""
        self.state = self._aircraft.state()
        self._nav = None

    def build(self, msg_id: int) -> bytes:
        """Wire bytes of message `msg_id` from the state read by the last `refresh`.

        b"" (and a count in `build_errors`) when the state cannot be encoded, e.g. a NaN that
        an integer field cannot hold: one bad value must cost one message, not the vehicle.
        """
        try:
            return self._builders[msg_id]()
        except (ValueError, OverflowError, struct.error):
            self.build_errors += 1
            return b""

    # builders ---------------------------------------------------------------------------------
    def _heartbeat(self) -> bytes:
        return self._pack_fields(_HEARTBEAT, identity.heartbeat_fields(self.state))

    def _sys_status(self) -> bytes:
        s = self.state
        return self._pack_fields(
            _SYS_STATUS,
            (
                _SENSORS,
                _SENSORS,
                _HEALTH if self._battery_level() == BatteryLevel.OK else _HEALTH_BATTERY_FAILSAFE,
                100,  # load, per mille
                int(s.battery_voltage_v * 1000.0),
                int(s.battery_current_a * 100.0),
                int(_clamp(s.battery_remaining, 0.0, 1.0) * 100.0),
                int(_clamp(self.comm_drop_rate, 0.0, 1.0) * 10000.0),
                0,
                0,
                0,
                0,
                0,
                0,
                0,
                0,
            ),
        )

    def _gps_raw_int(self) -> bytes:
        s = self.state
        cog_deg = math.degrees(math.atan2(s.ve_mps, s.vn_mps))
        return self._pack_fields(
            _GPS_RAW_INT,
            (
                int(s.time_s * 1e6),
                mavlink2.GPS_FIX_TYPE_3D_FIX,
                _e7(s.lat_deg),
                _e7(s.lon_deg),
                int(s.alt_msl_m * 1000.0),
                100,  # HDOP 1.0
                100,
                int(_clamp(s.groundspeed_mps * 100.0, 0.0, 65534.0)),
                _cdeg(cog_deg),
                12,
                0,
                0,
                0,
                0,
                0,
                0,
            ),
        )

    def _global_position_int(self) -> bytes:
        s = self.state
        return self._pack_fields(
            _GLOBAL_POSITION_INT,
            (
                int(s.time_s * 1000.0),
                _e7(s.lat_deg),
                _e7(s.lon_deg),
                int(s.alt_msl_m * 1000.0),
                int(s.alt_rel_m * 1000.0),
                int(_clamp(s.vn_mps * 100.0, -32767.0, 32767.0)),
                int(_clamp(s.ve_mps * 100.0, -32767.0, 32767.0)),
                int(_clamp(s.vd_mps * 100.0, -32767.0, 32767.0)),
                _cdeg(s.heading_deg),
            ),
        )

    def _attitude(self) -> bytes:
        s = self.state
        return self._pack_fields(
            _ATTITUDE,
            (
                int(s.time_s * 1000.0),
                s.roll_rad,
                s.pitch_rad,
                s.yaw_rad,
                s.rollspeed_radps,
                s.pitchspeed_radps,
                s.yawspeed_radps,
            ),
        )

    def _vfr_hud(self) -> bytes:
        s = self.state
        return self._pack_fields(
            _VFR_HUD,
            (
                s.airspeed_mps,
                s.groundspeed_mps,
                int(s.heading_deg % 360.0),
                int(_clamp(s.throttle, 0.0, 1.0) * 100.0),
                s.alt_msl_m,
                s.climb_mps,
            ),
        )

    def _home_position(self) -> bytes:
        home = self._aircraft.home
        msg = self._mav.home_position_encode(
            _e7(home.lat_deg),
            _e7(home.lon_deg),
            int(home.alt_msl_m * 1000.0),
            0.0,
            0.0,
            0.0,
            _QUAT_IDENTITY,
            0.0,
            0.0,
            0.0,
            int(self.state.time_s * 1e6),
        )
        return self._encoder.pack(msg)

    def _extended_sys_state(self) -> bytes:
        in_air = self.state.in_air
        landed = mavlink2.MAV_LANDED_STATE_IN_AIR if in_air else mavlink2.MAV_LANDED_STATE_ON_GROUND
        return self._pack_fields(_EXTENDED_SYS_STATE, (mavlink2.MAV_VTOL_STATE_UNDEFINED, landed))

    def _nav_controller_output(self) -> bytes:
        if self._nav is None:
            self._nav = self._aircraft.nav_status()
        n = self._nav
        return self._pack_fields(
            _NAV_CONTROLLER_OUTPUT,
            (
                n.nav_roll_deg,
                n.nav_pitch_deg,
                round(n.nav_bearing_deg),
                round(n.target_bearing_deg),
                int(_clamp(n.wp_dist_m, 0.0, 65535.0)),
                n.alt_error_m,
                n.airspeed_error_mps,
                n.xtrack_error_m,
            ),
        )

    def _mission_current(self) -> bytes:
        return self._encoder.pack(self.mission_current())

    def mission_current(self) -> Message:
        """MISSION_CURRENT; `total` excludes home (seq 0), per the message definition."""
        aircraft = self._aircraft
        total = max(0, len(aircraft.mission()) - 1)
        seq = aircraft.mission_current
        if total == 0:
            state, total = mavlink2.MISSION_STATE_NO_MISSION, _UINT16_MAX
        elif self.state.mode == Mode.AUTO:
            state = mavlink2.MISSION_STATE_ACTIVE
        else:
            state = mavlink2.MISSION_STATE_PAUSED if seq > 1 else mavlink2.MISSION_STATE_NOT_STARTED
        return self._mav.mission_current_encode(seq, total, state, 1 if self.state.mode == Mode.AUTO else 0)

    def _battery_status(self) -> bytes:
        s = self.state
        msg = self._mav.battery_status_encode(
            0,
            mavlink2.MAV_BATTERY_FUNCTION_ALL,
            mavlink2.MAV_BATTERY_TYPE_LION,
            _INT16_MAX,  # temperature unknown
            (int(_clamp(s.battery_voltage_v * 1000.0, 0.0, 65534.0)), *_UNKNOWN_CELLS),
            int(s.battery_current_a * 100.0),
            int(_clamp(s.battery_consumed_mah, 0.0, _INT32_MAX)),  # mAh
            int(_clamp(s.battery_energy_j / 100.0, 0.0, _INT32_MAX)),  # hJ
            int(_clamp(s.battery_remaining, 0.0, 1.0) * 100.0),
            0,  # time remaining unknown
            _CHARGE_STATE[self._battery_level()],
            _UNKNOWN_CELLS_EXT,
        )
        return self._encoder.pack(msg)

    def _system_time(self) -> bytes:
        return self._pack_fields(_SYSTEM_TIME, identity.system_time_fields(self.state, self._epoch_unix_s))

    def _control_value(self) -> bytes:
        return self._encoder.pack(self.control_value())

    def control_value(self) -> Message:
        """NAMED_VALUE_INT `SW_CTRL`: who controls the aircraft (vehicle.control.Control)."""
        name = CONTROL_VALUE_NAME.encode("ascii")
        return self._mav.named_value_int_encode(int(self.state.time_s * 1000.0), name, int(self._control()))
