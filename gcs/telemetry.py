"""Aircraft state from MAVLink bytes: a pure state machine per aircraft, no sockets, no clock reads.

`AircraftTelemetry.feed(data, now_s)` parses bytes with the aircraft's own `FrameParser`
(vehicle.mavlink.framing: resynchronising on garbage, counting what it drops) and folds
HEARTBEAT, GLOBAL_POSITION_INT, ATTITUDE, VFR_HUD, SYS_STATUS and HOME_POSITION into the state.
`now_s` is the caller's monotonic clock; `unix_s` its wall clock, so ages and log stamps
are both available without this module reading a clock. With MAVLink signing, messages that do
not verify (unsigned, badly signed, replayed) are dropped and counted in `signing.stats`.
"""

from __future__ import annotations

import contextlib
import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from gcs.settings import Origin
from vehicle.control import CONTROL_VALUE_NAME, Control
from vehicle.geo import LocalFrame
from vehicle.mavlink.framing import FrameParser
from vehicle.mavlink.signing import LinkSigning, SigningMode
from vehicle.model import Mode

GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = 190
AUTOPILOT_COMPONENT_ID = 1


def mode_name(custom_mode: int) -> str:
    """ArduPlane mode name for a custom mode number (vehicle.model.Mode), else MODE_<n>."""
    try:
        return Mode(custom_mode).name
    except ValueError:
        return f"MODE_{custom_mode}"


def local_xy_m(lat_deg: float, lon_deg: float, alt_m: float, origin: Origin) -> tuple[float, float]:
    """East/north metres of a point from the origin, in the local plane every part of the swarm
    uses (vehicle.geo), so the map, the planner and the companions agree to the centimetre."""
    return LocalFrame(origin.lat, origin.lon).to_local(lat_deg, lon_deg)


@dataclass(slots=True)
class LinkHealth:
    """How the ground station's link to one vehicle is doing."""

    connected: bool = False
    connects: int = 0
    disconnects: int = 0
    messages: int = 0
    bytes_in: int = 0
    foreign_messages: int = 0  # from another system id than this aircraft's
    bad_frames: int = 0
    bad_values: Counter[str] = field(default_factory=Counter)  # message type -> refused for a value
    last_seen_now_s: float | None = None
    last_seen_unix_s: float | None = None


@dataclass(slots=True)
class AircraftState:
    """Latest values per field, in docs/architecture.md units (degrees, metres, m/s)."""

    lat: float | None = None
    lon: float | None = None
    alt_msl_m: float | None = None
    alt_m: float | None = None  # above home (GLOBAL_POSITION_INT.relative_alt)
    heading_deg: float | None = None
    vn_mps: float | None = None
    ve_mps: float | None = None
    airspeed_mps: float | None = None
    groundspeed_mps: float | None = None
    climb_mps: float | None = None
    throttle_pct: int | None = None
    roll_deg: float | None = None
    pitch_deg: float | None = None
    yaw_deg: float | None = None
    mode_number: int | None = None
    armed: bool = False
    system_status: int | None = None
    battery_remaining_pct: int | None = None
    battery_voltage_v: float | None = None
    home: Origin | None = None
    control: Control | None = None  # who controls it, as the vehicle streams it (SW_CTRL)
    acks: dict[int, int] = field(default_factory=dict)  # MAV_CMD -> the latest COMMAND_ACK result
    counts: dict[str, int] = field(default_factory=dict)


def telemetry_signing(key: bytes) -> LinkSigning:
    """The ground station's signing of one aircraft link: everything the vehicle sends must verify.
    Its clock starts at the signing epoch; the link's shell advances it to the Unix time.

    It signs on link id GCS_COMPONENT_ID, not 0: a vehicle keeps one timestamp per (system,
    component, link id), and consoles such as QGroundControl are system 255, component 190 as
    we are, signing on link 0; on one stream the two clocks would reject each other's frames."""
    return LinkSigning(key, SigningMode.REQUIRED, 0.0, link_id=GCS_COMPONENT_ID)


class AircraftTelemetry:
    """One aircraft's parser and state; drive it with the bytes its TCP link delivers."""

    def __init__(self, aircraft_id: int, signing: LinkSigning | None = None) -> None:
        self.aircraft_id = aircraft_id
        self.signing = signing
        self.state = AircraftState()
        self.link = LinkHealth()
        self._parser = FrameParser(GCS_SYSTEM_ID, GCS_COMPONENT_ID)

    def link_up(self) -> None:
        self.link.connected = True
        self.link.connects += 1
        self._parser = FrameParser(GCS_SYSTEM_ID, GCS_COMPONENT_ID)

    def link_down(self) -> None:
        if self.link.connected:
            self.link.disconnects += 1
        self.link.connected = False

    def feed(self, data: bytes, now_s: float, unix_s: float) -> list[Any]:
        """Parse `data`, fold every message of this aircraft into the state, return them all."""
        self.link.bytes_in += len(data)
        bad_before = self._parser.frames_bad
        messages = self._parser.feed(data)
        self.link.bad_frames += self._parser.frames_bad - bad_before
        if self.signing is not None:
            admit = self.signing.verifier.admit
            messages = [m for m in messages if admit(m.get_msgbuf(), m.get_msgId())]
        for message in messages:
            self.handle(message, now_s, unix_s)
        return messages

    def handle(self, message: Any, now_s: float, unix_s: float) -> None:
        """Fold one decoded message into the state (ignores other systems' messages)."""
        kind = message.get_type()
        if message.get_srcSystem() != self.aircraft_id:
            self.link.foreign_messages += 1
            return
        self.link.messages += 1
        self.link.last_seen_now_s = now_s
        self.link.last_seen_unix_s = unix_s
        self.state.counts[kind] = self.state.counts.get(kind, 0) + 1
        handler = _HANDLERS.get(kind)
        if handler is not None:
            try:
                handler(self.state, message)
            except BadValue:  # out of range or not finite: this message changes nothing
                self.link.bad_values[kind] += 1


def _heartbeat(state: AircraftState, m: Any) -> None:
    if m.get_srcComponent() != AUTOPILOT_COMPONENT_ID:
        return
    state.mode_number = int(m.custom_mode)
    state.armed = bool(m.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED)
    state.system_status = int(m.system_status)


class BadValue(ValueError):
    """A field a vehicle sent that no aircraft can have (out of range, not finite)."""


def _position(lat_e7: int, lon_e7: int) -> tuple[float, float]:
    lat, lon = lat_e7 / 1e7, lon_e7 / 1e7
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise BadValue(f"position ({lat}, {lon})")
    return lat, lon


def _finite(*values: float) -> None:
    if not all(math.isfinite(v) for v in values):
        raise BadValue(f"not finite: {values}")


def _global_position(state: AircraftState, m: Any) -> None:
    state.lat, state.lon = _position(m.lat, m.lon)
    state.alt_msl_m = m.alt / 1000.0
    state.alt_m = m.relative_alt / 1000.0
    state.vn_mps = m.vx / 100.0
    state.ve_mps = m.vy / 100.0
    if m.hdg != 65535:
        state.heading_deg = m.hdg / 100.0
    if state.home is None:  # until HOME_POSITION arrives: home straight below, relative_alt above
        state.home = Origin(lat=state.lat, lon=state.lon, alt_m=state.alt_msl_m - state.alt_m)


def _attitude(state: AircraftState, m: Any) -> None:
    _finite(m.roll, m.pitch, m.yaw)
    state.roll_deg = math.degrees(m.roll)
    state.pitch_deg = math.degrees(m.pitch)
    state.yaw_deg = math.degrees(m.yaw)


def _vfr_hud(state: AircraftState, m: Any) -> None:
    _finite(m.airspeed, m.groundspeed, m.climb)
    state.airspeed_mps = float(m.airspeed)
    state.groundspeed_mps = float(m.groundspeed)
    state.climb_mps = float(m.climb)
    state.throttle_pct = int(m.throttle)
    state.heading_deg = float(m.heading)


def _sys_status(state: AircraftState, m: Any) -> None:
    state.battery_remaining_pct = None if m.battery_remaining < 0 else int(m.battery_remaining)
    state.battery_voltage_v = None if m.voltage_battery == 65535 else m.voltage_battery / 1000.0


def _home_position(state: AircraftState, m: Any) -> None:
    lat, lon = _position(m.latitude, m.longitude)
    state.home = Origin(lat=lat, lon=lon, alt_m=m.altitude / 1000.0)


def _named_value_int(state: AircraftState, m: Any) -> None:
    if m.get_srcComponent() == AUTOPILOT_COMPONENT_ID and m.name == CONTROL_VALUE_NAME:
        with contextlib.suppress(ValueError):  # a value no Control has: left as it was
            state.control = Control(m.value)


def _command_ack(state: AircraftState, m: Any) -> None:
    if m.get_srcComponent() == AUTOPILOT_COMPONENT_ID:
        state.acks[int(m.command)] = int(m.result)


_HANDLERS = {
    "HEARTBEAT": _heartbeat,
    "GLOBAL_POSITION_INT": _global_position,
    "ATTITUDE": _attitude,
    "VFR_HUD": _vfr_hud,
    "SYS_STATUS": _sys_status,
    "HOME_POSITION": _home_position,
    "NAMED_VALUE_INT": _named_value_int,
    "COMMAND_ACK": _command_ack,
}
