"""`python -m swarm.healthcheck`: is this swarm process really working? (container health checks)

Each check asks the process for what only a working one produces, not merely an open port:
- `vehicle ID`: a MAVLink HEARTBEAT from system ID on its TCP port (the simulation loop runs);
- `companion ID`: a frame from node ID on the swarm bus that verifies with the swarm key
  (the companion is up, keyed and broadcasting its beacons), on UDP or, with `--bus zenoh`
  and the companion's Zenoh flags, on Zenoh;
- `gcs`: `GET /healthz` answers 200.
Exit 0 when healthy, 1 otherwise, with one line on stdout saying what was seen (Docker keeps
it in `docker inspect`). Stdlib and pymavlink only (and zenoh for a Zenoh bus): it runs every
few seconds.
"""

from __future__ import annotations

import argparse
import queue
import socket
import sys
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path

from companion.net.bus_args import BusConfig, add_bus_arguments, bus_config_of
from companion.net.keys import MissingKeyError, resolve_key
from companion.net.udp import LOOPBACK_BROADCAST, UdpBusConfig, open_broadcast_socket
from companion.net.wire import WireError, decode, peek
from companion.net.zenoh_bus import ZenohBusConfig, ZenohBusError, close_session, open_session
from vehicle.ports import BUS_PORT, GCS_HTTP_PORT, tcp_port

HEARTBEAT_ID = 0  # MAVLink message id of HEARTBEAT


def vehicle_healthy(aircraft_id: int, host: str, timeout_s: float) -> str | None:
    """None when a HEARTBEAT from `aircraft_id` arrives in time, else what went wrong."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2

    parser = mavlink2.MAVLink(None, 255, 191)
    parser.robust_parsing = True
    deadline = time.monotonic() + timeout_s
    try:
        with socket.create_connection((host, tcp_port(aircraft_id)), timeout=timeout_s) as sock:
            while (left := deadline - time.monotonic()) > 0:
                sock.settimeout(left)
                data = sock.recv(4096)
                if not data:
                    return "the vehicle closed the connection"
                for msg in parser.parse_buffer(data) or []:
                    if msg.get_msgId() == HEARTBEAT_ID and msg.get_srcSystem() == aircraft_id:
                        return None
    except OSError as exc:
        return f"MAVLink TCP {host}:{tcp_port(aircraft_id)}: {exc}"
    return f"no HEARTBEAT from system {aircraft_id} in {timeout_s:g} s"


def companion_healthy(
    aircraft_id: int, bus: BusConfig, key_file: Path | None, timeout_s: float
) -> str | None:
    """None when a frame signed by node `aircraft_id` is heard on the bus in time."""
    try:
        key = resolve_key(key_file)
        frames = (
            _udp_frames(bus, timeout_s) if isinstance(bus, UdpBusConfig) else _zenoh_frames(bus, timeout_s)
        )
        for frame in frames:
            try:
                if peek(frame).sender_id == aircraft_id and decode(frame, key).sender_id == aircraft_id:
                    return None
            except WireError:
                continue
    except (MissingKeyError, OSError, ZenohBusError) as exc:
        return str(exc)
    return f"no verified frame from companion {aircraft_id} on {bus.describe()} in {timeout_s:g} s"


def _udp_frames(bus: UdpBusConfig, timeout_s: float) -> Iterator[bytes]:
    """The datagrams on the bus port until `timeout_s` has passed."""
    deadline = time.monotonic() + timeout_s
    with open_broadcast_socket(bus) as sock:
        sock.setblocking(True)
        while (left := deadline - time.monotonic()) > 0:
            sock.settimeout(left)
            try:
                yield sock.recv(65536)
            except OSError:
                return


def _zenoh_frames(bus: ZenohBusConfig, timeout_s: float) -> Iterator[bytes]:
    """The frames published on the bus's key until `timeout_s` has passed."""
    arrived: queue.Queue[bytes] = queue.Queue()
    deadline = time.monotonic() + timeout_s
    session = open_session(bus)
    try:
        session.declare_subscriber(bus.key, lambda sample: arrived.put(sample.payload.to_bytes()))
        while (left := deadline - time.monotonic()) > 0:
            try:
                yield arrived.get(timeout=left)
            except queue.Empty:
                return
    finally:
        close_session(session)


def gcs_healthy(port: int, timeout_s: float) -> str | None:
    url = f"http://127.0.0.1:{port}/healthz"
    try:
        with urllib.request.urlopen(url, timeout=timeout_s) as response:
            return None if response.status == 200 else f"{url} answered {response.status}"
    except (OSError, urllib.error.URLError) as exc:
        return f"{url}: {exc}"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m swarm.healthcheck", description=__doc__.splitlines()[0])
    parser.add_argument("--timeout", type=float, default=5.0, help="seconds to wait (default 5)")
    kinds = parser.add_subparsers(dest="kind", required=True)
    vehicle = kinds.add_parser("vehicle", help="a HEARTBEAT on the vehicle's MAVLink TCP port")
    vehicle.add_argument("id", type=int)
    vehicle.add_argument("--host", default="127.0.0.1")
    companion = kinds.add_parser("companion", help="a verified frame from the companion on the bus")
    companion.add_argument("id", type=int)
    companion.add_argument("--bus-port", type=int, default=BUS_PORT)
    companion.add_argument("--broadcast", default=LOOPBACK_BROADCAST)
    companion.add_argument("--key-file", type=Path, help="swarm key file (else SWARM_KEY)")
    add_bus_arguments(companion)
    gcs = kinds.add_parser("gcs", help="GET /healthz on the ground station")
    gcs.add_argument("--port", type=int, default=GCS_HTTP_PORT)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.kind == "vehicle":
        problem = vehicle_healthy(args.id, args.host, args.timeout)
    elif args.kind == "companion":
        try:
            bus = bus_config_of(args, UdpBusConfig(port=args.bus_port, broadcast_addr=args.broadcast))
        except ValueError as exc:
            print(f"companion: {exc}")
            return 2
        problem = companion_healthy(args.id, bus, args.key_file, args.timeout)
    else:
        problem = gcs_healthy(args.port, args.timeout)
    print(f"{args.kind}: {problem or 'healthy'}")
    return 1 if problem else 0


if __name__ == "__main__":
    sys.exit(main())
