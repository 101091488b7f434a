"""The ground station against the real vehicle: `python -m vehicle` (JSBSim + autopilot) on loopback.

The vehicle starts airborne heading east; the ground station connects to its docs/architecture.md TCP
port and REST and WebSocket show it flying: GUIDED, armed, ~300 m up, x growing.
"""

from __future__ import annotations

import json
import random
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from gcs_support import ServedApp, wait_until
from websockets.sync.client import connect

from gcs.app import create_app
from gcs.settings import AircraftEndpoint, GcsSettings, Origin
from vehicle.ports import tcp_port as vehicle_tcp_port


def port_free(kind: int, port: int) -> bool:
    with socket.socket(socket.AF_INET, kind) as sock:
        try:
            sock.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def free_aircraft_id() -> int:
    """An id whose docs/architecture.md ports are free (other suites may run vehicles 1..n meanwhile)."""
    for ident in random.sample(range(100, 250), 150):
        if port_free(socket.SOCK_STREAM, vehicle_tcp_port(ident)) and port_free(
            socket.SOCK_DGRAM, 14600 + ident
        ):
            return ident
    raise RuntimeError("no free vehicle ports")


@pytest.fixture
def vehicle(tmp_path: Path) -> Iterator[int]:
    ident = free_aircraft_id()
    log = (tmp_path / "vehicle.log").open("wb")
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "vehicle",
            "--id",
            str(ident),
            "--airborne-alt",
            "300",
            "--heading",
            "90",
            "--lat",
            "47.0",
            "--lon",
            "8.0",
            "--params-file",
            str(tmp_path / "params.json"),
            "--status-every",
            "0",
        ],
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    try:
        yield ident
    finally:
        process.terminate()
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(5)
        log.close()


def test_ground_station_tracks_the_real_vehicle(tmp_path: Path, vehicle: int) -> None:
    settings = GcsSettings(
        data_dir=tmp_path / "data",
        aircraft=[AircraftEndpoint(id=vehicle)],  # port from the id, as docs/architecture.md gives it
        origin=Origin(lat=47.0, lon=8.0),
        reconnect_min_s=0.1,
        reconnect_max_s=0.5,
    )
    with ServedApp(create_app(settings, token="t")) as served:
        url = f"{served.url}/api/aircraft/{vehicle}"
        first = wait_until(
            lambda: (a := httpx.get(url).json())["x_m"] is not None and a, 30, "vehicle telemetry"
        )
        assert first["mode"] == "GUIDED" and first["armed"] is True
        assert first["alt_m"] == pytest.approx(300.0, abs=20.0)
        assert first["airspeed_mps"] == pytest.approx(30.0, abs=5.0)
        assert first["heading_deg"] == pytest.approx(90.0, abs=10.0)
        later = wait_until(
            lambda: (a := httpx.get(url).json())["x_m"] > first["x_m"] + 20 and a, 10, "eastward flight"
        )
        assert abs(later["y_m"]) < 50.0
        with connect(f"{served.ws_url}/api/telemetry?token=t", open_timeout=5) as ws:
            frame = json.loads(ws.recv(timeout=5))
        assert frame["aircraft"][0]["id"] == vehicle and frame["aircraft"][0]["link"]["healthy"]
