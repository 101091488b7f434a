"""The port plan and the aircraft ids it serves (docs/architecture.md, README "Ports and identities").

Aircraft `id` (1..MAX_AIRCRAFT_ID) is MAVLink system id `id`. Its vehicle serves MAVLink 2 on
TCP 5760 + 10*(id-1) (ArduPilot SITL's numbering) and UDP 14600 + id. The other ports of a swarm:

- 14550, 14551 (UDP): QGroundControl and MAVProxy, where consoles listen (CONSOLE_PORTS);
- 47474 (UDP): the swarm bus (BUS_PORT);
- 8400 (TCP): the ground station's HTTP (GCS_HTTP_PORT), above the last vehicle TCP port
  (8250 for id 250), so no aircraft's port is the ground station's;
- with the bus over Zenoh across hosts: 7447 (TCP) the Zenoh router, 17447 + id (TCP) where
  companion `id` listens as a Zenoh peer, 17447 the ground station's (fixed, so a firewall
  can name the bus's ports), 7446 (UDP multicast) Zenoh's scouting.

MAVLink system ids 251..255 are ground stations by convention (255 is the ground station's id
on the bus, `companion.net.messages.GCS_ID`), so aircraft ids stop at 250, on the bus and in
scenarios as on live vehicles. `port_collisions` checks the plan; tests/test_port_plan.py runs it.

Its own module, free of the simulator, so the ground station, the launcher and the health
checks can use it without importing JSBSim.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Mapping

MAX_AIRCRAFT_ID = 250
TCP_BASE_PORT = 5760
UDP_BASE_PORT = 14600
CONSOLE_PORTS = (14550, 14551)  # QGroundControl, MAVProxy
BUS_PORT = 47474
GCS_HTTP_PORT = 8400
ZENOH_ROUTER_PORT = 7447  # Zenoh's usual port
ZENOH_PEER_BASE_PORT = 17447


def tcp_port(vehicle_id: int) -> int:
    return TCP_BASE_PORT + 10 * (vehicle_id - 1)


def udp_port(vehicle_id: int) -> int:
    return UDP_BASE_PORT + vehicle_id


def zenoh_peer_port(node_id: int) -> int:
    """Where bus node `node_id` listens as a Zenoh peer across hosts (0: the ground station)."""
    return ZENOH_PEER_BASE_PORT + node_id


def port_plan(
    aircraft_ids: Iterable[int], gcs_http_port: int = GCS_HTTP_PORT, bus_port: int = BUS_PORT
) -> dict[str, int]:
    """Every port of a swarm of these aircraft, by owner (`vehicle-<id>/tcp`, `gcs/http`, ...).

    TCP and UDP are separate port spaces, but the plan keeps every port distinct anyway, so one
    number names one thing whatever the protocol."""
    plan = {"gcs/http": gcs_http_port, "bus/udp": bus_port, "zenoh-router/tcp": ZENOH_ROUTER_PORT}
    plan.update({f"console-{k}/udp": port for k, port in enumerate(CONSOLE_PORTS, start=1)})
    plan["gcs/zenoh"] = zenoh_peer_port(0)
    for i in aircraft_ids:
        plan[f"vehicle-{i}/tcp"] = tcp_port(i)
        plan[f"vehicle-{i}/udp"] = udp_port(i)
        plan[f"companion-{i}/zenoh"] = zenoh_peer_port(i)
    return plan


def port_collisions(plan: Mapping[str, int]) -> list[str]:
    """What is wrong with a port plan: owners sharing a port, ports outside 1..65535."""
    counts = Counter(plan.values())
    shared = sorted({port for port, n in counts.items() if n > 1})
    problems = [
        f"port {port} is " + " and ".join(sorted(k for k, v in plan.items() if v == port)) for port in shared
    ]
    problems += [
        f"{owner}: port {port} outside 1..65535" for owner, port in plan.items() if not 1 <= port <= 65535
    ]
    return problems
