"""Telemetry stream rates per link: defaults, SET_MESSAGE_INTERVAL and REQUEST_DATA_STREAM.

Each link keeps its own interval per message id. Sending is slot-aligned on the endpoint clock
(a message with interval T is due when floor(now / T) moves on), so links asking for the same rate
fall due in the same poll and share one encoding of the message.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

M = mavlink2
# Periods are multiples of 0.2 s, so the slots of all default streams coincide and a poll that
# sends anything sends several messages from one state read (5 state reads per second). These are
# ground-station rates (MAVProxy asks for 4 Hz); a client wanting more asks SET_MESSAGE_INTERVAL.
DEFAULT_RATES_HZ: dict[int, float] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: 2.0,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 5.0,
    M.MAVLINK_MSG_ID_ATTITUDE: 5.0,
    M.MAVLINK_MSG_ID_VFR_HUD: 5.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 0.2,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    M.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT: 2.0,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: 0.5,
    M.MAVLINK_MSG_ID_NAMED_VALUE_INT: 1.0,  # SW_CTRL, who controls the aircraft (vehicle.control)
}
MAX_RATE_HZ = 100.0
_SLOT_EPS = 1e-6

# The legacy REQUEST_DATA_STREAM groups, mapped as ArduPilot maps them (its SRx_* parameters).
STREAM_GROUPS: dict[int, tuple[int, ...]] = {
    M.MAV_DATA_STREAM_EXTENDED_STATUS: (
        M.MAVLINK_MSG_ID_SYS_STATUS,
        M.MAVLINK_MSG_ID_GPS_RAW_INT,
        M.MAVLINK_MSG_ID_MISSION_CURRENT,
        M.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT,
    ),
    M.MAV_DATA_STREAM_POSITION: (M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,),
    M.MAV_DATA_STREAM_EXTRA1: (M.MAVLINK_MSG_ID_ATTITUDE,),
    M.MAV_DATA_STREAM_EXTRA2: (M.MAVLINK_MSG_ID_VFR_HUD,),
    M.MAV_DATA_STREAM_EXTRA3: (
        M.MAVLINK_MSG_ID_SYSTEM_TIME,
        M.MAVLINK_MSG_ID_BATTERY_STATUS,
        M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
        M.MAVLINK_MSG_ID_HOME_POSITION,
    ),
}
STREAM_GROUPS[M.MAV_DATA_STREAM_ALL] = tuple(m for group in STREAM_GROUPS.values() for m in group)


class LinkStreams:
    """One link's stream table: interval in seconds per message id (0 = off) and when each is due."""

    __slots__ = ("intervals_s", "next_due_s")

    def __init__(self, defaults_hz: dict[int, float] | None = None) -> None:
        rates = DEFAULT_RATES_HZ if defaults_hz is None else defaults_hz
        self.intervals_s: dict[int, float] = {}
        self.next_due_s: dict[int, float] = {}
        for msg_id, hz in rates.items():
            self.set_interval(msg_id, 1.0 / hz if hz > 0 else 0.0)

    def set_interval(self, msg_id: int, interval_s: float) -> None:
        """Set a stream's interval (due at once); 0 turns it off. Faster than MAX_RATE_HZ is capped."""
        if interval_s > 0.0:
            interval_s = max(interval_s, 1.0 / MAX_RATE_HZ)
        self.intervals_s[msg_id] = interval_s
        self.next_due_s[msg_id] = 0.0 if interval_s > 0.0 else math.inf

    def set_rate(self, msg_ids: Iterable[int], rate_hz: float) -> None:
        for msg_id in msg_ids:
            self.set_interval(msg_id, 1.0 / rate_hz if rate_hz > 0 else 0.0)

    def interval_s(self, msg_id: int) -> float:
        return self.intervals_s.get(msg_id, 0.0)

    def take_all_due(self, now_s: float) -> list[int]:
        """The message ids due at `now_s`, each scheduled on to its next slot."""
        due = [msg_id for msg_id, t in self.next_due_s.items() if t <= now_s]
        intervals, next_due = self.intervals_s, self.next_due_s
        for msg_id in due:
            interval = intervals[msg_id]
            next_due[msg_id] = (math.floor(now_s / interval + _SLOT_EPS) + 1.0) * interval
        return due

    def earliest_due_s(self) -> float:
        """Earliest time any stream on this link falls due (inf when all are off)."""
        return min(self.next_due_s.values(), default=math.inf)


MAX_INTERVAL_US = 2**31 - 1  # what MESSAGE_INTERVAL.interval_us (int32) can report back


def interval_request_s(msg_id: int, interval_us: float) -> float | None:
    """SET_MESSAGE_INTERVAL param2 to seconds: -1 off, 0 default, > 0 microseconds; None if
    invalid (not finite, or beyond MESSAGE_INTERVAL's int32 microseconds: 35 minutes)."""
    if not math.isfinite(interval_us) or interval_us > MAX_INTERVAL_US:
        return None
    if interval_us == -1:
        return 0.0
    if interval_us == 0:
        hz = DEFAULT_RATES_HZ.get(msg_id, 0.0)
        return 1.0 / hz if hz > 0 else 0.0
    if interval_us > 0:
        return interval_us / 1e6
    return None
