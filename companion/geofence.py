"""The scenario's geofence as the companion hands it to its vehicle: fence items and FENCE_* values.

A command's setup carries the geofence in the local plane (`companion.net.commands.Geofence`);
the vehicle takes it over MAVLink as MAV_MISSION_TYPE_FENCE items in a global frame (one
MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION per vertex, param1 = the vertex count, or one
MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, param1 = the radius) and the parameters FENCE_ENABLE,
FENCE_ACTION, FENCE_ALT_MIN, FENCE_ALT_MAX and FENCE_MARGIN (`vehicle.fence`, docs/mavlink.md).
"""

from __future__ import annotations

from collections.abc import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from companion.net.commands import Geofence
from vehicle.model import MissionItem

ToGeodetic = Callable[[float, float], tuple[float, float]]


def fence_items(fence: Geofence, to_geodetic: ToGeodetic) -> list[MissionItem]:
    """The fence's inclusion zone as MAV_MISSION_TYPE_FENCE items (seq from 0, no home item)."""
    if fence.circle is not None:
        lat, lon = to_geodetic(*fence.circle.center)
        command = mavlink2.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
        return [
            MissionItem(
                0, command, mavlink2.MAV_FRAME_GLOBAL, fence.circle.radius_m, lat_deg=lat, lon_deg=lon
            )
        ]
    assert fence.polygon is not None
    count = float(len(fence.polygon))
    command = mavlink2.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
    items = []
    for seq, (x, y) in enumerate(fence.polygon):
        lat, lon = to_geodetic(x, y)
        items.append(MissionItem(seq, command, mavlink2.MAV_FRAME_GLOBAL, count, lat_deg=lat, lon_deg=lon))
    return items


def fence_params(fence: Geofence) -> dict[str, float]:
    """The FENCE_* parameter values that enforce the fence as the scenario says."""
    return {
        "FENCE_ACTION": float(fence.action_value),
        "FENCE_ALT_MIN": fence.min_alt_m,
        "FENCE_ALT_MAX": fence.max_alt_m,
        "FENCE_MARGIN": fence.margin_m,
        "FENCE_ENABLE": 1.0,
    }
