"""The vehicle's geofence: inclusion zones uploaded as MAV_MISSION_TYPE_FENCE, and breach checks.

The fence is what a client uploaded with the mission protocol (mission_type FENCE):
MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION items (param1 = the polygon's vertex count, the
vertices in order) and MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION items (param1 = radius, m), in
global frames. As ArduPilot, the aircraft must be inside every inclusion zone. The altitude
band comes from the parameters: FENCE_ALT_MAX above home always, FENCE_ALT_MIN (when > 0)
once the aircraft has climbed above it this flight (the catapult climb-out is no breach).
`breach` answers what is wrong now, short enough for a STATUSTEXT ('' when nothing); the
endpoint decides what to do.
Pure: positions in, text out; zones are kept in the home's local plane (`vehicle.geo`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from vehicle.geo import LocalFrame
from vehicle.model import Home, MissionItem

M = mavlink2
POLYGON = M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
CIRCLE = M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
FENCE_COMMANDS = frozenset({POLYGON, CIRCLE})
MAX_VERTICES = 100


@dataclass(frozen=True, slots=True)
class _Zone:
    """One inclusion zone in the local plane: a polygon (vertices) or a circle (centre, radius)."""

    vertices: tuple[tuple[float, float], ...] = ()
    center: tuple[float, float] = (0.0, 0.0)
    radius_m: float = 0.0

    def contains(self, x: float, y: float) -> bool:
        if not self.vertices:
            return math.hypot(x - self.center[0], y - self.center[1]) <= self.radius_m
        inside = False  # ray casting toward +x
        v = self.vertices
        for k in range(len(v)):
            (x1, y1), (x2, y2) = v[k - 1], v[k]
            if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
                inside = not inside
        return inside


def validate(items: Sequence[MissionItem]) -> str:
    """'' when `items` are a fence this vehicle can enforce, else why not."""
    k = 0
    while k < len(items):
        item = items[k]
        if item.command not in FENCE_COMMANDS:
            return f"fence item {k}: command {item.command} is no inclusion polygon vertex or circle"
        if item.command == CIRCLE:
            if not (math.isfinite(item.param1) and item.param1 > 0.0):
                return f"fence item {k}: circle radius {item.param1:g} must be > 0"
            k += 1
            continue
        count = int(item.param1) if math.isfinite(item.param1) else 0
        if not 3 <= count <= MAX_VERTICES:
            return f"fence item {k}: polygon vertex count {item.param1:g} outside [3, {MAX_VERTICES}]"
        group = items[k : k + count]
        if len(group) < count or any(i.command != POLYGON or int(i.param1) != count for i in group):
            return f"fence item {k}: polygon of {count} vertices is not {count} vertex items in a row"
        k += count
    return ""


class Fence:
    """The uploaded fence of one aircraft (items as uploaded, zones in the home's local plane)."""

    def __init__(self) -> None:
        self.items: list[MissionItem] = []
        self._zones: tuple[_Zone, ...] = ()
        self._frame_home: tuple[float, float] | None = None
        self._frame: LocalFrame | None = None
        self.floor_armed = False  # climbed above FENCE_ALT_MIN this flight

    def set(self, items: Sequence[MissionItem]) -> str:
        """Store `items` ('' on success, else why they were refused and the fence is unchanged)."""
        problem = validate(items)
        if problem:
            return problem
        self.items = list(items)
        self._frame_home = None  # zones rebuilt at the next check, around the then-current home
        return ""

    def _zones_for(self, home: Home) -> tuple[_Zone, ...]:
        key = (home.lat_deg, home.lon_deg)
        if self._frame_home != key:
            frame = self._frame = LocalFrame(*key)
            zones, k = [], 0
            while k < len(self.items):
                item = self.items[k]
                if item.command == CIRCLE:
                    zones.append(
                        _Zone(center=frame.to_local(item.lat_deg, item.lon_deg), radius_m=item.param1)
                    )
                    k += 1
                    continue
                count = int(item.param1)
                group = self.items[k : k + count]
                zones.append(_Zone(vertices=tuple(frame.to_local(i.lat_deg, i.lon_deg) for i in group)))
                k += count
            self._zones, self._frame_home = tuple(zones), key
        return self._zones

    def breach(
        self, home: Home, lat_deg: float, lon_deg: float, alt_rel_m: float, alt_min_m: float, alt_max_m: float
    ) -> str:
        """What is breached at this position ('' when nothing): outside a zone, or the altitude band."""
        if alt_min_m > 0.0 and alt_rel_m > alt_min_m:
            self.floor_armed = True
        if alt_rel_m > alt_max_m:
            return f"above the {alt_max_m:g} m ceiling"
        if self.floor_armed and alt_rel_m < alt_min_m:
            return f"below the {alt_min_m:g} m floor"
        zones = self._zones_for(home) if self.items else ()
        if zones and self._frame is not None:
            x, y = self._frame.to_local(lat_deg, lon_deg)
            for zone in zones:
                if not zone.contains(x, y):
                    return "outside the " + ("polygon" if zone.vertices else "circle")
        return ""
