"""Test support for the ground-station tests (no tests here): a served app and a MAVLink peer.

`ServedApp` runs the real app under uvicorn on a free loopback port in a thread.
`MavlinkPeer` is a small TEST PEER standing in for the vehicle (which had not landed when
these tests were written): a real TCP server that sends real pymavlink-encoded MAVLink 2
frames (HEARTBEAT, GLOBAL_POSITION_INT, ATTITUDE, VFR_HUD) from system `aircraft_id`,
component 1, flying east at `speed_mps`, and records the frames the ground station sends.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import uvicorn
from fastapi import FastAPI
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from gcs.app import SERVER_OPTIONS
from gcs.settings import AircraftEndpoint, GcsSettings

ORIGIN_LAT, ORIGIN_LON = 47.0, 8.0
METRES_PER_DEG_LAT = 111_132.0


def wait_until(predicate: Callable[[], Any], timeout_s: float = 10.0, what: str = "condition") -> Any:
    """Poll `predicate` until it returns a truthy value; fail with `what` after `timeout_s`."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        threading.Event().wait(0.02)


def free_socket() -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind(("127.0.0.1", 0))
    return sock


def bus_settings(data_dir: Path, bus_port: int, ids: Iterable[int], **extra: Any) -> GcsSettings:
    """A ground station on the swarm bus whose aircraft have no MAVLink peer (their links retry):
    bus nodes in the test stand in for the companions."""
    aircraft = [AircraftEndpoint(id=i, port=1) for i in ids]
    return GcsSettings(data_dir=data_dir, swarm_bus_port=bus_port, aircraft=aircraft, **extra)


class ServedApp:
    """The app served by uvicorn on 127.0.0.1:<free port> for the duration of a `with` block."""

    def __init__(self, app: FastAPI) -> None:
        self._socket = free_socket()
        self.port = self._socket.getsockname()[1]
        self.url = f"http://127.0.0.1:{self.port}"
        self.ws_url = f"ws://127.0.0.1:{self.port}"
        config = uvicorn.Config(app, log_level="warning", lifespan="on", **SERVER_OPTIONS)
        self.server = uvicorn.Server(config)
        self._thread = threading.Thread(
            target=self.server.run, kwargs={"sockets": [self._socket]}, daemon=True
        )

    def __enter__(self) -> ServedApp:
        self._thread.start()
        wait_until(lambda: self.server.started, 15, "uvicorn to start")
        return self

    def __exit__(self, *exc: object) -> None:
        self.server.should_exit = True
        self._thread.join(15)
        self._socket.close()
        assert not self._thread.is_alive(), "uvicorn did not shut down"


class MavlinkPeer:
    """A TCP MAVLink 2 server sending one aircraft's telemetry at `rate_hz` (see module doc)."""

    def __init__(self, aircraft_id: int, rate_hz: float = 20.0, speed_mps: float = 30.0) -> None:
        self.aircraft_id = aircraft_id
        self.rate_hz = rate_hz
        self.speed_mps = speed_mps
        self._listener = free_socket()
        self._listener.listen()
        self.port = self._listener.getsockname()[1]
        self._stop = threading.Event()
        self._kick = threading.Event()
        self.received: list[Any] = []  # messages decoded from the ground station
        self.connections = 0
        self.t0 = time.monotonic()
        self._thread = threading.Thread(target=self._serve, daemon=True)

    def __enter__(self) -> MavlinkPeer:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._listener.close()
        self._thread.join(5)

    def drop_connection(self) -> None:
        """Close the current connection (the ground station must reconnect)."""
        self._kick.set()

    def position(self, elapsed_s: float) -> tuple[float, float]:
        """(lat, lon) after flying east for elapsed_s from 1 km east, 500 m north of the origin."""
        x_m = 1000.0 + self.speed_mps * elapsed_s
        y_m = 500.0 + 50.0 * self.aircraft_id
        lat = ORIGIN_LAT + y_m / METRES_PER_DEG_LAT
        lon = ORIGIN_LON + x_m / (METRES_PER_DEG_LAT * math.cos(math.radians(ORIGIN_LAT)))
        return lat, lon

    def _serve(self) -> None:
        self._listener.settimeout(0.1)
        while not self._stop.is_set():
            try:
                conn, _ = self._listener.accept()
            except (TimeoutError, OSError):
                continue
            self.connections += 1
            self._kick.clear()
            with conn:
                self._stream(conn)

    def _stream(self, conn: socket.socket) -> None:
        mav = mavlink2.MAVLink(None, self.aircraft_id, 1)
        parser = mavlink2.MAVLink(None, self.aircraft_id, 1)
        conn.settimeout(0.001)
        while not self._stop.is_set() and not self._kick.is_set():
            elapsed_s = time.monotonic() - self.t0
            lat, lon = self.position(elapsed_s)
            frames = [
                mav.heartbeat_encode(
                    mavlink2.MAV_TYPE_FIXED_WING,
                    mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA,
                    mavlink2.MAV_MODE_FLAG_SAFETY_ARMED | mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                    15,
                    mavlink2.MAV_STATE_ACTIVE,
                ),
                mav.global_position_int_encode(
                    int(elapsed_s * 1000),
                    int(lat * 1e7),
                    int(lon * 1e7),
                    300_000,
                    300_000,
                    0,
                    int(self.speed_mps * 100),
                    0,
                    9000,
                ),
                mav.attitude_encode(int(elapsed_s * 1000), 0.0, 0.05, math.radians(90), 0.0, 0.0, 0.0),
                mav.vfr_hud_encode(self.speed_mps, self.speed_mps, 90, 55, 300.0, 0.0),
            ]
            try:
                conn.sendall(b"".join(bytes(f.pack(mav)) for f in frames))
                data = conn.recv(4096)
                if not data:
                    return
                self.received.extend(parser.parse_buffer(data) or [])
            except TimeoutError:
                pass
            except OSError:
                return
            self._stop.wait(1.0 / self.rate_hz)
