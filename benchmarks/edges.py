"""What the edges let through, measured: the figures of docs/security.md.

1. The vehicle's UDP port (a real vehicle process, the kinematic stand-in being enough for
   the port): N sockets each send garbage, then one valid HEARTBEAT each; datagrams sent back
   per datagram received.
2. The bus: forged, replayed and mutated frames against a node (accepted must be 0) and the
   cost of a signed frame whose counter jumps by 2^30 against a plain next frame.
3. Scenario bodies over REST (a real ground station on loopback): alias bomb, nesting, huge
   integers: status and milliseconds per request.

Prints one JSON line per measurement. Run: .venv/bin/python benchmarks/edges.py [--sources N]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import random
import socket
import sys
import tempfile
import time
from pathlib import Path

import httpx

from companion.net.messages import Beacon
from companion.net.node import BusNode
from companion.net.replay import ReplayGuard
from vehicle.live import LiveConfig, LiveVehicle
from vehicle.mavlink import MavlinkEndpoint
from vehicle.ports import udp_port

ROOT = Path(__file__).resolve().parents[1]
VEHICLE_ID = 30
KEY = b"edges-benchmark-key-0123456789"


def _test_support() -> None:
    """The test support on the path: the same inputs the tests feed."""
    sys.path[:0] = [str(ROOT), str(ROOT / "tests")]


def emit(**fields: object) -> None:
    print(json.dumps({"benchmark": "edges", **fields}), flush=True)


def _heartbeat() -> bytes:
    from pymavlink.dialects.v20 import ardupilotmega as m

    mav = m.MAVLink(None, 255, 190)
    return bytes(mav.heartbeat_encode(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(mav))


def _drain(socks: list[socket.socket]) -> int:
    got = 0
    for s in socks:
        while True:
            try:
                s.recv(65536)
                got += 1
            except BlockingIOError:
                break
    return got


async def udp_port_figures(sources: int) -> None:
    from tests.mavlink_support import KinematicAircraft

    aircraft = KinematicAircraft()
    endpoint = MavlinkEndpoint(aircraft, VEHICLE_ID)
    vehicle = LiveVehicle(aircraft, endpoint, LiveConfig(VEHICLE_ID, status_every_s=0), log=lambda _: None)
    stop = asyncio.Event()
    task = asyncio.create_task(vehicle.run(stop))
    await asyncio.sleep(0.5)
    target = ("127.0.0.1", udp_port(VEHICLE_ID))
    socks = []
    for _ in range(sources):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        s.setblocking(False)
        socks.append(s)
    try:
        for s in socks:
            s.sendto(os.urandom(random.randrange(8, 280)), target)
        await asyncio.sleep(5.0)
        back = _drain(socks)
        emit(case="udp garbage", sources=sources, received=sources, sent_back=back, links=len(endpoint.links))
        for s in socks:
            s.sendto(_heartbeat(), target)
        await asyncio.sleep(5.0)
        back = _drain(socks)
        emit(
            case="udp valid heartbeat from every source",
            sources=sources,
            received=sources,
            sent_back_in_5s=back,
            links=len(endpoint.links),
        )
    finally:
        for s in socks:
            s.close()
        stop.set()
        await task


def bus_figures() -> None:
    tx, rx = BusNode(3, KEY, boot_s=0.0), BusNode(9, KEY, boot_s=0.0)
    forger = BusNode(3, b"not-the-swarm-key-at-all-000000", boot_s=1.0)
    genuine = [tx.seal(Beacon(3, 0.0, 0.0, 0.0, 300.0, 30.0, 0.0, 90.0, 0, k), 0.0) for k in range(200)]
    accepted = sum(rx.open(f, 0.0) is not None for f in genuine)
    attacks = [forger.seal(Beacon(3, 0.0, 0.0, 0.0, 300.0, 30.0, 0.0, 90.0, 0, k), 0.0) for k in range(1000)]
    attacks += genuine * 5  # replays
    rng = random.Random(1)
    for f in genuine:
        for _ in range(5):
            m = bytearray(f)
            m[rng.randrange(len(m))] ^= 1 << rng.randrange(8)
            attacks.append(bytes(m))
    forged_in = sum(rx.open(f, 0.0) is not None for f in attacks)
    emit(case="bus frames", genuine_accepted=accepted, attack_frames=len(attacks), attack_accepted=forged_in)
    guard = ReplayGuard(10.0)
    guard.check(3, 1, 1, 0.0, 0.0)
    t0 = time.perf_counter()
    for k in range(2, 10_002):
        guard.check(3, 1, k, 0.0, 0.0)
    next_us = (time.perf_counter() - t0) / 10_000 * 1e6
    t0 = time.perf_counter()
    counter = 10_001
    for _ in range(1000):
        counter += 2**30
        guard.check(3, 1, counter, 0.0, 0.0)
    jump_us = (time.perf_counter() - t0) / 1000 * 1e6
    emit(case="bus counter jump 2^30", next_frame_us=round(next_us, 2), jump_us=round(jump_us, 2))


def body_figures() -> None:
    from gcs_support import ServedApp
    from test_documents import HUGE, alias_bomb, deep_json, deep_yaml

    from gcs.app import create_app
    from gcs.settings import AircraftEndpoint, GcsSettings

    token = "edges-token"
    auth = {"Authorization": f"Bearer {token}"}
    bodies = {
        "yaml alias bomb": (alias_bomb().encode(), "application/yaml"),
        "yaml depth 100000": (deep_yaml(100_000).encode(), "application/yaml"),
        "json depth 100000": (deep_json(100_000).encode(), "application/json"),
        "json 5000-digit integer": (('{"name": "n", "x": ' + HUGE + "}").encode(), "application/json"),
        "json delay_ms 1e300": (
            json.dumps({"name": "n", "aircraft": {"count": 2}, "network": {"delay_ms": 1e300}}).encode(),
            "application/json",
        ),
    }
    with tempfile.TemporaryDirectory() as tmp:
        settings = GcsSettings(data_dir=Path(tmp), aircraft=[AircraftEndpoint(id=1)])
        with (
            ServedApp(create_app(settings, token=token)) as served,
            httpx.Client(base_url=served.url) as client,
        ):
            for case, (body, media) in bodies.items():
                t0 = time.perf_counter()
                got = client.post("/api/scenarios", content=body, headers={**auth, "content-type": media})
                emit(
                    case=f"body {case}",
                    bytes=len(body),
                    status=got.status_code,
                    ms=round((time.perf_counter() - t0) * 1e3, 1),
                )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sources", type=int, default=1000)
    args = parser.parse_args()
    _test_support()
    asyncio.run(udp_port_figures(args.sources))
    bus_figures()
    body_figures()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
