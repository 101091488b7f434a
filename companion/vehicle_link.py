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

The geofence goes up beside the mission (`upload_fence`): the FENCE_* parameters with
PARAM_SET (each resent until the vehicle's PARAM_VALUE says it holds), then the fence items
as MAV_MISSION_TYPE_FENCE, a transfer of its own (the vehicle runs one per mission type).
"""

from __future__ import annotations

from collections import deque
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
REACHED_KEPT = 64  # MISSION_ITEM_REACHED seqs remembered (a long flight must not grow them)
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
# What a plan run's energy check reads (companion.endurance), asked for when a run starts
BATTERY_PARAMS = ("BATT_CAPACITY", "BATT_LOW_MAH", "BATT_CRT_MAH")
NAV_WATCH_HZ = 2.0  # NAV_CONTROLLER_OUTPUT while circling on the layer (`watch_nav`)
NAV_PERIOD_DECAY = 0.9  # per message: the longest recent interval, forgotten this slowly
WATCHED = (mavlink.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT, mavlink.MAVLINK_MSG_ID_HOME_POSITION)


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
    nav_period_s: float = 0.0  # NAV_CONTROLLER_OUTPUT's period (companion clock), slowly forgotten
    xtrack_error_m: float = 0.0
    alt_error_m: float = 0.0
    wp_dist_m: float = 0.0  # to the waypoint, or the centre of the circle it flies
    home_deg: tuple[float, float] | None = None  # (lat, lon), while watched
    # the pack, from the latest BATTERY_STATUS (None: not heard yet)
    battery_consumed_mah: float | None = None
    battery_remaining_pct: int = -1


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
        self.reached: deque[int] = deque(maxlen=REACHED_KEPT)  # newest MISSION_ITEM_REACHED seqs
        self.control = Control.SWARM  # who controls the vehicle, as it last said
        self.battery_params: dict[str, float] = {}  # BATTERY_PARAMS as the vehicle last sent them
        self._fence: list[MissionItem] = []
        self._fence_pending: _Pending | None = None
        self.fence_status = TransferStatus.IDLE
        self.fence_error = ""
        self._param_sets: dict[str, tuple[float, _Pending]] = {}  # name -> (value, PARAM_SET resent)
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
        if msg.mission_type == mavlink.MAV_MISSION_TYPE_FENCE:
            if self.fence_status is TransferStatus.PENDING and 0 <= msg.seq < len(self._fence):
                self._fence_pending = self._send_item(self._fence[msg.seq], msg.mission_type, now_s)
            return
        if self.mission_status is not TransferStatus.PENDING or msg.mission_type != 0:
            return
        if not 0 <= msg.seq < len(self._mission):
            return
        self._mission_pending = self._send_item(self._mission[msg.seq], msg.mission_type, now_s)

    def _send_item(self, item: MissionItem, mission_type: int, now_s: float) -> _Pending:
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
            mission_type,
        )
        self._mav.send(frame)
        return _Pending(frame, now_s)

    def _on_mission_ack(self, msg: mavlink.MAVLink_mission_ack_message, now_s: float) -> None:
        if msg.mission_type == mavlink.MAV_MISSION_TYPE_FENCE:
            if self.fence_status is TransferStatus.PENDING:
                self._fence_pending = None
                accepted = msg.type == mavlink.MAV_MISSION_ACCEPTED
                self.fence_status = TransferStatus.ACCEPTED if accepted else TransferStatus.FAILED
                self.fence_error = (
                    "" if accepted else f"vehicle refused the fence (MAV_MISSION_RESULT {msg.type})"
                )
            return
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
        if s.nav_s >= 0.0:  # two messages read at once must not make the period look short
            s.nav_period_s = max(now_s - s.nav_s, NAV_PERIOD_DECAY * s.nav_period_s)
        s.nav_s, s.xtrack_error_m, s.alt_error_m = now_s, msg.xtrack_error, msg.alt_error
        s.wp_dist_m = msg.wp_dist

    def _on_home_position(self, msg: mavlink.MAVLink_home_position_message, now_s: float) -> None:
        self.state.home_deg = (msg.latitude * 1e-7, msg.longitude * 1e-7)

    def _on_battery_status(self, msg: mavlink.MAVLink_battery_status_message, now_s: float) -> None:
        if msg.current_consumed >= 0:
            self.state.battery_consumed_mah = float(msg.current_consumed)
        self.state.battery_remaining_pct = msg.battery_remaining

    def _on_param_value(self, msg: mavlink.MAVLink_param_value_message, now_s: float) -> None:
        name = msg.param_id.rstrip("\x00") if isinstance(msg.param_id, str) else ""
        asked = self._param_sets.get(name)
        if asked is not None and abs(float(msg.param_value) - asked[0]) <= 1e-3 * max(1.0, abs(asked[0])):
            del self._param_sets[name]  # the vehicle holds the value we set
        if name in BATTERY_PARAMS:
            self.battery_params[name] = float(msg.param_value)  # C-cast: integers arrive as floats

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
            if self.fence_status is TransferStatus.PENDING:
                self._fence_pending = None
                self.fence_status = TransferStatus.IDLE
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
        mavlink.MAVLINK_MSG_ID_HOME_POSITION: _on_home_position,
        mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: _on_battery_status,
        mavlink.MAVLINK_MSG_ID_PARAM_VALUE: _on_param_value,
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
        self._mission_pending = self._send_count(len(items), mavlink.MAV_MISSION_TYPE_MISSION, now_s)

    def upload_fence(self, items: Sequence[MissionItem], params: dict[str, float], now_s: float) -> None:
        """Set the FENCE_* `params` (PARAM_SET, resent until the vehicle echoes them) and upload
        `items` as the vehicle's fence (MAV_MISSION_TYPE_FENCE, seq from 0); replaces any fence
        transfer. Withheld (not sent) while the companion is not `commanding`."""
        if not self.commanding:
            self.withheld += 1
            return
        for name, value in params.items():
            frame = self._mav.param_set_encode(
                self.system_id, AUTOPILOT_COMPONENT_ID, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32
            )
            self._mav.send(frame)
            self._param_sets[name] = (value, _Pending(frame, now_s))
        self._fence = list(items)
        self.fence_status = TransferStatus.PENDING
        self.fence_error = ""
        self._fence_pending = self._send_count(len(items), mavlink.MAV_MISSION_TYPE_FENCE, now_s)

    def _send_count(self, count: int, mission_type: int, now_s: float) -> _Pending:
        """MISSION_COUNT starting an upload of `mission_type`, resent until the vehicle asks."""
        frame = self._mav.mission_count_encode(self.system_id, AUTOPILOT_COMPONENT_ID, count, mission_type)
        self._mav.send(frame)
        return _Pending(frame, now_s)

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
        """Stream NAV_CONTROLLER_OUTPUT and HOME_POSITION at `NAV_WATCH_HZ` (on) or not at all
        (off, the default): the companion reads them only while its aircraft circles on its layer."""
        for msg_id in WATCHED:
            rate_hz = NAV_WATCH_HZ if on else STREAMS_HZ[msg_id]
            if self.streams_hz[msg_id] != rate_hz:
                self.streams_hz[msg_id] = rate_hz
                self._next_stream_request_s = now_s  # asked for at the next poll

    def request_battery(self, now_s: float) -> None:
        """Ask for one BATTERY_STATUS (MAV_CMD_REQUEST_MESSAGE, resent until acknowledged) and the
        BATTERY_PARAMS (PARAM_REQUEST_READ): no stream, so the telemetry's timing stays as it is."""
        self.command(mavlink.MAV_CMD_REQUEST_MESSAGE, [float(mavlink.MAVLINK_MSG_ID_BATTERY_STATUS)], now_s)
        for name in BATTERY_PARAMS:
            self._mav.send(
                self._mav.param_request_read_encode(self.system_id, AUTOPILOT_COMPONENT_ID, name.encode(), -1)
            )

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
            if self._gave_up(pending, now_s):
                del self._commands[command]
                self.command_results[command] = mavlink.MAV_RESULT_FAILED
        if self._gave_up(self._mission_pending, now_s):
            self._mission_pending = None
            self.mission_status = TransferStatus.FAILED
            self.mission_error = "mission upload timed out"
        if self._gave_up(self._fence_pending, now_s):
            self._fence_pending = None
            self.fence_status = TransferStatus.FAILED
            self.fence_error = "fence upload timed out"
        for name, (_, pending) in list(self._param_sets.items()):
            if self._gave_up(pending, now_s):
                del self._param_sets[name]
                self.fence_error = f"{name} not confirmed by the vehicle"

    def _gave_up(self, pending: _Pending | None, now_s: float) -> bool:
        """Resend `pending` if its answer is overdue; True once it has had all its tries."""
        if pending is None or now_s - pending.sent_s < RETRY_S:
            return False
        if pending.tries >= MAX_RETRIES:
            return True
        self._resend(pending, now_s)
        return False

    def _resend(self, pending: _Pending, now_s: float) -> None:
        self._mav.send(pending.message)
        pending.sent_s = now_s
        pending.tries += 1
