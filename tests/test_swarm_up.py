"""`swarm up -n 4 --speedup 10` as a subprocess, driven only through REST and the WebSocket.

The startup assembly (catapult launch, inverted V) runs from the ground station's timeline;
then a formation switch and a drop are posted over REST. Formation offsets are read through
independent pymavlink TCP connections to each vehicle, fixes carried to one instant
(tests/test_companion_live.py `_positions`, same speedup). SIGINT
stops swarm up; every child must be gone and nothing left listening.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from conftest import SPEEDUP, check_formation, free_udp_port, stop_process
from gcs_support import free_socket
from websockets.sync.client import connect

from swarm.up_plan import vehicle_ports

TOKEN = "swarm-up-test-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def wait_for(predicate: Callable[[], Any], timeout_s: float, what: str, up: subprocess.Popen[bytes]) -> Any:
    deadline = time.monotonic() + timeout_s
    while not (value := predicate()):
        assert up.poll() is None, f"swarm up exited with {up.returncode} while waiting for {what}"
        assert time.monotonic() < deadline, f"timed out after {timeout_s} s waiting for {what}"
        time.sleep(0.2)
    return value


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.fixture
def swarm_up(tmp_path: Path) -> Iterator[dict[str, Any]]:
    yield from run_swarm_up(tmp_path)


def run_swarm_up(tmp_path: Path, *extra: str) -> Iterator[dict[str, Any]]:
    """`swarm up -n 4` (plus `extra` arguments) on free ports until the generator is closed."""
    with free_socket() as sock:
        gcs_port = sock.getsockname()[1]
    bus_port = free_udp_port()
    env = {**os.environ, "SWARM_KEY": "swarm-up-test-key-0123456789", "SWARM_GCS_TOKEN": TOKEN}
    out = (tmp_path / "up.out").open("wb")
    args = ["-n", "4", "--speedup", str(SPEEDUP), "--gcs-port", str(gcs_port), "--bus-port", str(bus_port)]
    args += extra
    up = subprocess.Popen(
        [sys.executable, "-m", "swarm", "up", *args, "--data-dir", str(tmp_path / "data")],
        stdout=out,
        stderr=subprocess.STDOUT,
        env=env,
    )
    ctx = {
        "up": up,
        "url": f"http://127.0.0.1:{gcs_port}",
        "data": tmp_path / "data",
        "out": tmp_path / "up.out",
    }
    try:
        yield ctx
    finally:
        stop_process(up)
        out.close()


def command_done(client: httpx.Client, command_id: int) -> dict[str, Any] | None:
    record: dict[str, Any] = client.get(f"/api/commands/{command_id}").json()
    assert record["status"] != "failed", record
    return record if record["status"] == "done" else None


@pytest.mark.slow
def test_swarm_up_flies_formation_commands_and_stops_cleanly(swarm_up: dict[str, Any]) -> None:
    up: subprocess.Popen[bytes] = swarm_up["up"]
    try:
        fly(swarm_up)
    except AssertionError as exc:
        logs = f"{exc}\n" + "\n".join(
            f"--- {p.name}\n{p.read_text(errors='replace')[-1200:]}"
            for p in [swarm_up["out"], *sorted((swarm_up["data"] / "logs").glob("*.log"))]
        )
        raise AssertionError(logs) from None
    pids = json.loads((swarm_up["data"] / "swarm.json").read_text())["pids"]
    assert len(pids) == 9
    up.send_signal(signal.SIGINT)
    assert up.wait(timeout=40) == 0
    assert [name for name, pid in pids.items() if alive(pid)] == []
    assert not (swarm_up["data"] / "swarm.json").exists()
    for i in range(1, 5):
        with socket.socket() as s:
            assert s.connect_ex(("127.0.0.1", vehicle_ports(i)[0])) != 0, f"vehicle {i} still listening"
    output = swarm_up["out"].read_text()
    assert (
        f"API token: {TOKEN}" in output
        and "aircraft 4: MAVLink tcp:127.0.0.1:5790 udp:127.0.0.1:14604" in output
    )
    for log in (swarm_up["data"] / "logs").glob("*.log"):
        assert "Traceback" not in log.read_text(errors="replace"), log.name


def fly(ctx: dict[str, Any]) -> None:
    up = ctx["up"]
    with httpx.Client(base_url=ctx["url"], headers=AUTH, timeout=10) as client:

        def aircraft_with_fix() -> bool:
            try:
                rows = client.get("/api/aircraft").json()
            except httpx.TransportError:
                return False
            return len([r for r in rows if r["x_m"] is not None]) == 4

        wait_for(aircraft_with_fix, 120, "four aircraft in GET /api/aircraft", up)
        with connect(f"{ctx['url'].replace('http', 'ws')}/api/telemetry?token={TOKEN}", open_timeout=5) as ws:
            frame = json.loads(ws.recv(timeout=5))
        assert frame["type"] == "telemetry" and sorted(a["id"] for a in frame["aircraft"]) == [1, 2, 3, 4]

        def assembly() -> dict[str, Any] | None:
            commands = client.get("/api/commands").json()
            assert all(c["status"] != "failed" for c in commands), commands
            return next((c for c in commands if c["kind"] == "assemble" and c["status"] != "queued"), None)

        launching = wait_for(assembly, 120, "the startup assembly on its way", up)
        # posted during the launch: queued behind the assembly, flown after it
        v = client.post(
            "/api/commands/formation", json={"formation": {"shape": "v", "spacing_m": 100}}
        ).json()
        assert (v["status"], v["queued_behind"]) == ("queued", launching["id"]), v
        wait_for(lambda: command_done(client, launching["id"]), 120, "the startup assembly", up)
        running = wait_for(
            lambda: (r := client.get(f"/api/commands/{v['id']}").json())["status"] == "executing" and r,
            60,
            "the queued V to be flown",
            up,
        )
        assert running["queued_behind"] is None
        # a preempting line abreast supersedes the V while it flies
        body = {"formation": {"shape": "line_abreast", "spacing_m": 100}, "preempt": True}
        line = client.post("/api/commands/formation", json=body).json()
        # issued at once; on loopback the members may have answered before the reply is built
        assert line["status"] in ("sent", "planning", "executing"), line
        superseded = client.get(f"/api/commands/{v['id']}").json()
        assert (superseded["status"], superseded["reason"]) == (
            "superseded",
            f"superseded by command {line['id']}",
        )
        record = wait_for(lambda: command_done(client, line["id"]), 90, "the preempting line abreast", up)
        assert record["metrics"]["reporting_aircraft"] == 4
        check_formation(client, [1, 2, 3, 4], "line_abreast")
        assert client.get(f"/api/commands/{v['id']}").json()["status"] == "superseded"  # final stays

        drop = client.post("/api/commands/drop", json={"aircraft": [4]}).json()
        wait_for(lambda: command_done(client, drop["id"]), 90, "the reform after the drop", up)
        check_formation(client, [1, 2, 3], "line_abreast")
