"""Where aircraft `id` serves MAVLink (docs/architecture.md): TCP 5760 + 10*(id-1), UDP 14600 + id.

Its own module, free of the simulator, so the ground station, the launcher and the health
checks can use it without importing JSBSim.
"""

from __future__ import annotations

TCP_BASE_PORT = 5760
UDP_BASE_PORT = 14600  # clear of 14550/14551, where QGroundControl and MAVProxy listen
MAX_VEHICLE_ID = 250  # MAVLink system ids 251..255 are ground stations by convention


def tcp_port(vehicle_id: int) -> int:
    return TCP_BASE_PORT + 10 * (vehicle_id - 1)


def udp_port(vehicle_id: int) -> int:
    return UDP_BASE_PORT + vehicle_id
