"""Mission store and sequencing, ArduPilot semantics.

Seq 0 is home and never flown. NAV items (WAYPOINT 16, LOITER_UNLIM 17, LOITER_TURNS 18,
LOITER_TIME 19, RETURN_TO_LAUNCH 20, TAKEOFF 22) are flown one at a time; DO items
(DO_JUMP 177, DO_CHANGE_SPEED 178) between them take effect as the sequence passes them.
Frames: GLOBAL (0) and GLOBAL_INT (5) carry altitude above mean sea level, GLOBAL_RELATIVE_ALT
(3) and its _INT (6) altitude above home. Pure: no clock, no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from vehicle.model import MissionItem

NAV_WAYPOINT = 16
NAV_LOITER_UNLIM = 17
NAV_LOITER_TURNS = 18
NAV_LOITER_TIME = 19
NAV_RETURN_TO_LAUNCH = 20
NAV_TAKEOFF = 22
DO_JUMP = 177
DO_CHANGE_SPEED = 178

NAV_COMMANDS = frozenset(
    {NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TURNS, NAV_LOITER_TIME, NAV_RETURN_TO_LAUNCH, NAV_TAKEOFF}
)
POSITIONAL = frozenset({NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TURNS, NAV_LOITER_TIME})
SUPPORTED = NAV_COMMANDS | {DO_JUMP, DO_CHANGE_SPEED}
FRAMES_MSL = frozenset({0, 5})
FRAMES_REL = frozenset({3, 6})
_MAX_JUMP_CHAIN = 64  # DO_JUMPs followed without reaching a NAV item -> a loop with no flying


def validate(items: Sequence[MissionItem]) -> str:
    """'' if the mission can be flown, else why not (for a STATUSTEXT / MISSION_ACK)."""
    for i, item in enumerate(items):
        if item.seq != i:
            return f"item {i} has seq {item.seq}; items must be numbered 0..n-1"
        if i == 0:
            continue  # home: whatever the console sends, we keep our own home
        if item.command not in SUPPORTED:
            return f"item {i}: command {item.command} is not supported"
        if item.command in POSITIONAL:
            if item.frame not in FRAMES_MSL and item.frame not in FRAMES_REL:
                return f"item {i}: frame {item.frame} is not supported (use 0, 3, 5 or 6)"
            if not (-90.0 <= item.lat_deg <= 90.0 and -180.0 <= item.lon_deg <= 180.0):
                return f"item {i}: position ({item.lat_deg}, {item.lon_deg}) is out of range"
            if item.lat_deg == 0.0 and item.lon_deg == 0.0:
                return f"item {i}: waypoint at latitude 0, longitude 0"
            if not math.isfinite(item.alt_m) or not -1000.0 <= item.alt_m <= 20_000.0:
                return f"item {i}: altitude {item.alt_m} m is not usable"
        if item.command in (NAV_LOITER_TURNS, NAV_LOITER_TIME) and not (
            math.isfinite(item.param1) and item.param1 >= 0.0
        ):
            return f"item {i}: loiter turns/time (param1) must be a number >= 0"
        if item.command == NAV_TAKEOFF and not (math.isfinite(item.alt_m) and item.alt_m > 0.0):
            return f"item {i}: NAV_TAKEOFF needs a positive altitude"
        if item.command == DO_JUMP and not (math.isfinite(item.param1) and math.isfinite(item.param2)):
            return f"item {i}: DO_JUMP needs numeric target and repeat count"
        if item.command == DO_JUMP and not 1 <= int(item.param1) < len(items):
            return f"item {i}: DO_JUMP target {int(item.param1)} is not a mission item"
    return ""


def alt_rel_m(item: MissionItem, home_alt_msl_m: float) -> float:
    """The item's altitude above home."""
    return item.alt_m - home_alt_msl_m if item.frame in FRAMES_MSL else item.alt_m


class Mission:
    """The uploaded items, the current NAV item, and DO_JUMP counters."""

    def __init__(self) -> None:
        self.items: list[MissionItem] = []
        self.current = 0
        self._jumps_left: dict[int, int] = {}

    def load(self, items: Sequence[MissionItem]) -> None:
        self.items = list(items)
        self._jumps_left = {it.seq: int(it.param2) for it in self.items if it.command == DO_JUMP}
        self.current = 0

    @property
    def flyable(self) -> bool:
        return any(it.command in NAV_COMMANDS for it in self.items[1:])

    def first_nav(self, start: int, on_do: Callable[[MissionItem], None] | None = None) -> int | None:
        """The first NAV item at or after `start`, passing (and applying) DO items on the way."""
        return self._walk(start, on_do, consume=True)

    def peek_nav(self, after: int) -> int | None:
        """The NAV item that will follow `after`, without consuming jumps or applying DO items."""
        return self._walk(after + 1, None, consume=False)

    def _walk(self, idx: int, on_do: Callable[[MissionItem], None] | None, consume: bool) -> int | None:
        jumps = self._jumps_left if consume else dict(self._jumps_left)
        chain = 0
        while 1 <= idx < len(self.items):
            item = self.items[idx]
            if item.command in NAV_COMMANDS:
                return idx
            if item.command == DO_JUMP:
                left = jumps.get(idx, 0)
                if left != 0 and chain < _MAX_JUMP_CHAIN:
                    if left > 0:
                        jumps[idx] = left - 1
                    chain += 1
                    idx = int(item.param1)
                    continue
            elif on_do is not None:
                on_do(item)
            idx += 1
        return None
