"""Who the vehicle says it is: HEARTBEAT, AUTOPILOT_VERSION, TIMESYNC and SYSTEM_TIME.

Consoles decide how to talk to us from these: MAV_TYPE_FIXED_WING + MAV_AUTOPILOT_ARDUPILOTMEGA
make them name ArduPlane modes from `custom_mode`, and the AUTOPILOT_VERSION capability bits make
MAVSDK use MISSION_ITEM_INT, COMMAND_INT and C-cast parameter encoding.

MAV_PROTOCOL_CAPABILITY_FTP is deliberately not claimed: MAVProxy and QGroundControl try the FTP
parameter file with any ArduPilot whatever the bit says, and the bit promises the whole FTP v1
protocol (tools read it as "there is a file system to browse"), which our read-only `@PARAM`
server is not.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from vehicle.mavlink.codec import Message
from vehicle.model import Mode, VehicleState

CAPABILITIES = (
    mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
)
FLIGHT_SW_VERSION = (0 << 24) | (1 << 16) | (0 << 8) | 255  # 0.1.0, FIRMWARE_VERSION_TYPE_OFFICIAL
_AUTO_MODES = frozenset({Mode.AUTO, Mode.RTL, Mode.LOITER, Mode.TAKEOFF, Mode.CIRCLE})
_STABILIZED_MODES = frozenset({Mode.FBWA, Mode.CRUISE})


def base_mode(state: VehicleState) -> int:
    """HEARTBEAT base_mode flags as ArduPlane sets them for the current mode and arming."""
    flags = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    mode = state.mode
    if mode in _AUTO_MODES:
        flags |= (
            mavlink2.MAV_MODE_FLAG_AUTO_ENABLED
            | mavlink2.MAV_MODE_FLAG_GUIDED_ENABLED
            | mavlink2.MAV_MODE_FLAG_STABILIZE_ENABLED
        )
    elif mode == Mode.GUIDED:
        flags |= mavlink2.MAV_MODE_FLAG_GUIDED_ENABLED | mavlink2.MAV_MODE_FLAG_STABILIZE_ENABLED
    elif mode in _STABILIZED_MODES:
        flags |= mavlink2.MAV_MODE_FLAG_STABILIZE_ENABLED
    else:
        flags |= mavlink2.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    if state.armed:
        flags |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    return flags


def heartbeat_fields(state: VehicleState) -> tuple[int, int, int, int, int, int]:
    """HEARTBEAT field values (type, autopilot, base_mode, custom_mode, system_status, version)."""
    status = mavlink2.MAV_STATE_ACTIVE if state.armed else mavlink2.MAV_STATE_STANDBY
    return (
        mavlink2.MAV_TYPE_FIXED_WING,
        mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode(state),
        int(state.mode),
        status,
        3,
    )


def autopilot_version(mav: mavlink2.MAVLink, system_id: int) -> Message:
    """AUTOPILOT_VERSION; uid is derived from the system id so each aircraft is distinct."""
    zeros8 = [0] * 8
    return mav.autopilot_version_encode(
        CAPABILITIES,
        FLIGHT_SW_VERSION,
        0,
        0,
        0,
        zeros8,
        zeros8,
        zeros8,
        0,
        0,
        0x5357_4152_4D00_0000 | system_id,  # "SWARM" + id
    )


def timesync_reply(mav: mavlink2.MAVLink, ts1: int, now_s: float) -> Message:
    """Answer a TIMESYNC request (tc1 == 0): our clock in tc1, the requester's stamp echoed in ts1."""
    return mav.timesync_encode(int(now_s * 1e9), ts1)


def system_time_fields(state: VehicleState, epoch_unix_s: float) -> tuple[int, int]:
    """SYSTEM_TIME on simulated time: unix = epoch + simulated seconds (so a run's logs line up)."""
    return (int((epoch_unix_s + state.time_s) * 1e6), int(state.time_s * 1000))
