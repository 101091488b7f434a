"""The companion's MAVLink client of its own vehicle: telemetry in, missions and commands out.

A pure state machine over one byte link: `receive(data, now_s)` feeds bytes from the vehicle,
`poll(now_s)` returns the bytes to send (heartbeat, stream requests, mission-upload frames,
command retries). No sockets and no clock reads: the live runtime and the lockstep runtime
carry the bytes and pass the time.

It speaks as the vehicle's onboard computer: same system id, component 191. Given a
`LinkSigning` it signs every frame it sends and drops whatever its vehicle sends that does not
verify (unsigned, badly signed, replayed), counting it in `signing.stats`; its owner advances
the signing clock with the Unix time.

Who controls the vehicle (`control`, a `vehicle.control.Control`) is what the vehicle says in
its NAMED_VALUE_INT `CONTROL_VALUE_NAME`, SWARM until it has said anything. While it is not
SWARM (a console took the aircraft over, or the vehicle flies its failsafe) the link sends no
command and no mission (`commanding` is False; what is asked is counted in `withheld` and
dropped) and the retries and mission upload pending when control went are dropped; telemetry,
heartbeats and stream requests go on.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Any, ClassVar

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicle.control import CONTROL_VALUE_NAME, Control
from vehicle.mavlink.framing import FrameParser
from vehicle.mavlink.signing import LinkSigning, Signer
from vehicle.model import MissionItem, Mode

COMPANION_COMPONENT_ID = 191
AUTOPILOT_COMPONENT_ID = 1
RETRY_S = 1.0
MAX_RETRIES = 5
HEARTBEAT_PERIOD_S = 1.0
# Telemetry the companion needs, and how often (Hz); 0 turns off a default stream it never reads,
# which saves the vehicle encoding it and the companion parsing it.
STREAMS_HZ = {
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 5.0,
    mavlink.MAVLINK_MSG_ID_VFR_HUD: 2.0,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 0.0,
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: 0.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: 0.0,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: 0.0,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 0.0,
    mavlink.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT: 0.0,
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: 0.0,
    mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: 0.0,
}
STREAM_REFRESH_S = 10.0
NAV_WATCH_HZ = 2.0  # NAV_CONTROLLER_OUTPUT while circling on the layer (`watch_nav`)


class _Outbox:
    """File-like sink so pymavlink's own send() numbers and packs frames for us (one frame per
    write, signed here when there is a signer)."""

    def __init__(self, signer: Signer | None = None) -> None:
        self.chunks: list[bytes] = []
        self.signer = signer

    def write(self, data: bytes) -> None:
        self.chunks.append(bytes(data) if self.signer is None else self.signer.sign_frame(data))

    def take(self) -> bytes:
        out = b"".join(self.chunks)
        self.chunks.clear()
        return out


class TransferStatus(Enum):
    IDLE = "idle"
    PENDING = "pending"
    ACCEPTED = "accepted"
    FAILED = "failed"


@dataclass(slots=True)
class OwnState:
    """The latest telemetry of the companion's own vehicle."""

    time_s: float = -1.0  # receive time of the latest position, companion clock
    lat_deg: float = 0.0
    lon_deg: float = 0.0
    alt_msl_m: float = 0.0
    alt_rel_m: float = 0.0
    vn_mps: float = 0.0
    ve_mps: float = 0.0
    heading_deg: float = 0.0
    airspeed_mps: float = 0.0
    groundspeed_mps: float = 0.0
    mode: int = -1
    armed: bool = False
    mission_current: int = -1
    last_reached: int = -1
    heartbeat_s: float = -1.0
    # guidance, while it is watched (`watch_nav`): off the circle it flies, off its altitude
    nav_s: float = -1.0
    xtrack_error_m: float = 0.0
    alt_error_m: float = 0.0


@dataclass(slots=True)
class _Pending:
    """A frame we sent and will resend until the matching answer arrives."""

    message: mavlink.MAVLink_message
    sent_s: float
    tries: int = 1


class VehicleLink:
    """MAVLink client of one vehicle (system `system_id`, autopilot component 1)."""

    def __init__(self, system_id: int, signing: LinkSigning | None = None) -> None:
        self.system_id = system_id
        self.signing = signing
        self._out = _Outbox(None if signing is None else signing.signer)
        self._mav = mavlink.MAVLink(self._out, system_id, COMPANION_COMPONENT_ID)
        self._mav.robust_parsing = True
        self._parser = FrameParser(system_id, COMPANION_COMPONENT_ID)
        self.state = OwnState()
        self._next_heartbeat_s = 0.0
        self._next_stream_request_s = 0.0
        self.streams_hz = dict(STREAMS_HZ)  # what the vehicle is asked to stream now
        self._commands: dict[int, _Pending] = {}
        self.command_results: dict[int, int] = {}
        self._mission: list[MissionItem] = []
        self._mission_pending: _Pending | None = None
        self.mission_status = TransferStatus.IDLE
        self.mission_error = ""
        self.reached: list[int] = []
        self.control = Control.SWARM  # who controls the vehicle, as it last said
        self.withheld = 0  # commands and missions asked for while control was not SWARM
        self.unknown_control = 0  # control values heard that are no Control

    @property
    def commanding(self) -> bool:
        """Whether the companion commands its vehicle: only while the swarm controls it."""
        return self.control is Control.SWARM

    # -- bytes in -------------------------------------------------------------------------
    def receive(self, data: bytes, now_s: float) -> None:
        messages = self._parser.feed(data)
        verifier = None if self.signing is None else self.signing.verifier
        for msg in messages:
            if msg.get_srcSystem() != self.system_id or msg.get_srcComponent() != AUTOPILOT_COMPONENT_ID:
                continue
            if verifier is not None and not verifier.admit(msg.get_msgbuf(), msg.get_msgId()):
                continue
            handler = self._handlers.get(msg.get_msgId())
            if handler is not None:
                handler(self, msg, now_s)

    def _on_heartbeat(self, msg: mavlink.MAVLink_heartbeat_message, now_s: float) -> None:
        self.state.mode = msg.custom_mode
        self.state.armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        self.state.heartbeat_s = now_s

    def _on_position(self, msg: mavlink.MAVLink_global_position_int_message, now_s: float) -> None:
        s = self.state
        s.time_s = now_s
        s.lat_deg = msg.lat * 1e-7
        s.lon_deg = msg.lon * 1e-7
        s.alt_msl_m = msg.alt * 1e-3
        s.alt_rel_m = msg.relative_alt * 1e-3
        s.vn_mps = msg.vx * 0.01
        s.ve_mps = msg.vy * 0.01
        if msg.hdg != 65535:
            s.heading_deg = msg.hdg * 0.01

    def _on_vfr_hud(self, msg: mavlink.MAVLink_vfr_hud_message, now_s: float) -> None:
        self.state.airspeed_mps = msg.airspeed
        self.state.groundspeed_mps = msg.groundspeed

    def _on_mission_current(self, msg: mavlink.MAVLink_mission_current_message, now_s: float) -> None:
        self.state.mission_current = msg.seq

    def _on_item_reached(self, msg: mavlink.MAVLink_mission_item_reached_message, now_s: float) -> None:
        self.state.last_reached = msg.seq
        self.reached.append(msg.seq)

    def _on_command_ack(self, msg: mavlink.MAVLink_command_ack_message, now_s: float) -> None:
        if msg.result == mavlink.MAV_RESULT_IN_PROGRESS:
            return
        self._commands.pop(msg.command, None)
        self.command_results[msg.command] = msg.result

    def _on_mission_request(self, msg: mavlink.MAVLink_message, now_s: float) -> None:
        if self.mission_status is not TransferStatus.PENDING or msg.mission_type != 0:
            return
        if not 0 <= msg.seq < len(self._mission):
            return
        item = self._mission[msg.seq]
        frame = self._mav.mission_item_int_encode(
            self.system_id,
            AUTOPILOT_COMPONENT_ID,
            item.seq,
            item.frame,
            item.command,
            0,
            int(item.autocontinue),
            item.param1,
            item.param2,
            item.param3,
            item.param4,
            round(item.lat_deg * 1e7),
            round(item.lon_deg * 1e7),
            item.alt_m,
            mavlink.MAV_MISSION_TYPE_MISSION,
        )
        self._mav.send(frame)
        self._mission_pending = _Pending(frame, now_s)

    def _on_mission_ack(self, msg: mavlink.MAVLink_mission_ack_message, now_s: float) -> None:
        if self.mission_status is not TransferStatus.PENDING or msg.mission_type != 0:
            return
        self._mission_pending = None
        if msg.type == mavlink.MAV_MISSION_ACCEPTED:
            self.mission_status = TransferStatus.ACCEPTED
        else:
            self.mission_status = TransferStatus.FAILED
            self.mission_error = f"vehicle refused the mission (MAV_MISSION_RESULT {msg.type})"

    def _on_nav_controller_output(
        self, msg: mavlink.MAVLink_nav_controller_output_message, now_s: float
    ) -> None:
        s = self.state
        s.nav_s, s.xtrack_error_m, s.alt_error_m = now_s, msg.xtrack_error, msg.alt_error

    def _on_named_value_int(self, msg: mavlink.MAVLink_named_value_int_message, now_s: float) -> None:
        if msg.name != CONTROL_VALUE_NAME:
            return
        try:
            control = Control(msg.value)
        except ValueError:
            self.unknown_control += 1  # a value this build does not know: control stays as it was
            return
        if control is not Control.SWARM and self.control is Control.SWARM:
            self._commands.clear()  # not one more retry of what the companion asked before
            if self.mission_status is TransferStatus.PENDING:
                self._mission_pending = None
                self.mission_status = TransferStatus.IDLE
        self.control = control

    _handlers: ClassVar[dict[int, Callable[[VehicleLink, Any, float], None]]] = {
        mavlink.MAVLINK_MSG_ID_HEARTBEAT: _on_heartbeat,
        mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: _on_position,
        mavlink.MAVLINK_MSG_ID_VFR_HUD: _on_vfr_hud,
        mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: _on_mission_current,
        mavlink.MAVLINK_MSG_ID_MISSION_ITEM_REACHED: _on_item_reached,
        mavlink.MAVLINK_MSG_ID_COMMAND_ACK: _on_command_ack,
        mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_INT: _on_mission_request,
        mavlink.MAVLINK_MSG_ID_MISSION_REQUEST: _on_mission_request,
        mavlink.MAVLINK_MSG_ID_MISSION_ACK: _on_mission_ack,
        mavlink.MAVLINK_MSG_ID_NAMED_VALUE_INT: _on_named_value_int,
        mavlink.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT: _on_nav_controller_output,
    }

    # -- requests -------------------------------------------------------------------------
    def upload_mission(self, items: Sequence[MissionItem], now_s: float) -> None:
        """Start uploading `items` (seq 0 = home, ArduPilot convention); replaces any transfer.
        Withheld (not sent) while the companion is not `commanding`."""
        if not items:
            raise ValueError("a mission needs at least the home item")
        if not self.commanding:
            self.withheld += 1
            return
        self._mission = list(items)
        self.mission_status = TransferStatus.PENDING
        self.mission_error = ""
        frame = self._mav.mission_count_encode(
            self.system_id, AUTOPILOT_COMPONENT_ID, len(items), mavlink.MAV_MISSION_TYPE_MISSION
        )
        self._mav.send(frame)
        self._mission_pending = _Pending(frame, now_s)

    def command(self, command: int, params: Sequence[float], now_s: float) -> None:
        """Send COMMAND_LONG (7 params, missing ones 0), resent until acknowledged; withheld
        (not sent) while the companion is not `commanding`."""
        if not self.commanding:
            self.withheld += 1
            return
        p = [*params, *([0.0] * (7 - len(params)))]
        self.command_results.pop(command, None)
        frame = self._mav.command_long_encode(self.system_id, AUTOPILOT_COMPONENT_ID, command, 0, *p)
        self._mav.send(frame)
        self._commands[command] = _Pending(frame, now_s)

    def set_mode(self, mode: Mode, now_s: float) -> None:
        self.command(
            mavlink.MAV_CMD_DO_SET_MODE, [mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, int(mode)], now_s
        )

    def set_airspeed(self, airspeed_mps: float, now_s: float) -> None:
        self.command(mavlink.MAV_CMD_DO_CHANGE_SPEED, [0.0, airspeed_mps, -1.0], now_s)

    def watch_nav(self, on: bool, now_s: float) -> None:
        """Stream NAV_CONTROLLER_OUTPUT at `NAV_WATCH_HZ` (on) or not at all (off, the default):
        the companion reads it only while its aircraft circles on its layer."""
        rate_hz = NAV_WATCH_HZ if on else STREAMS_HZ[mavlink.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT]
        if self.streams_hz[mavlink.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT] != rate_hz:
            self.streams_hz[mavlink.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT] = rate_hz
            self._next_stream_request_s = now_s  # asked for at the next poll

    def set_mission_current(self, seq: int, now_s: float) -> None:
        self.command(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, [float(seq)], now_s)

    # -- bytes out ------------------------------------------------------------------------
    def poll(self, now_s: float) -> bytes:
        if now_s >= self._next_heartbeat_s:
            self._next_heartbeat_s = now_s + HEARTBEAT_PERIOD_S
            self._mav.send(
                self._mav.heartbeat_encode(
                    mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0
                )
            )
        if now_s >= self._next_stream_request_s:
            self._next_stream_request_s = now_s + STREAM_REFRESH_S
            for msg_id, rate_hz in self.streams_hz.items():
                self._mav.send(
                    self._mav.command_long_encode(
                        self.system_id,
                        AUTOPILOT_COMPONENT_ID,
                        mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                        0,
                        msg_id,
                        1e6 / rate_hz if rate_hz > 0 else -1.0,
                        0,
                        0,
                        0,
                        0,
                        0,
                    )
                )
        self._retry(now_s)
        return self._out.take()

    def _retry(self, now_s: float) -> None:
        for command, pending in list(self._commands.items()):
            if now_s - pending.sent_s < RETRY_S:
                continue
            if pending.tries >= MAX_RETRIES:
                del self._commands[command]
                self.command_results[command] = mavlink.MAV_RESULT_FAILED
                continue
            self._resend(pending, now_s)
        mission = self._mission_pending
        if mission is not None and now_s - mission.sent_s >= RETRY_S:
            if mission.tries >= MAX_RETRIES:
                self._mission_pending = None
                self.mission_status = TransferStatus.FAILED
                self.mission_error = "mission upload timed out"
            else:
                self._resend(mission, now_s)

    def _resend(self, pending: _Pending, now_s: float) -> None:
        self._mav.send(pending.message)
        pending.sent_s = now_s
        pending.tries += 1
