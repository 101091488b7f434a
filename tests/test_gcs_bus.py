"""Commands go onto the real swarm bus (UDP broadcast on loopback) and Progress comes back.

Two bus nodes stand in for the companions (which do not exist yet): real `SwarmBus.live`
nodes with the swarm key, receiving the ground station's signed Command and answering
with Progress. The ground station's stored status follows: sent -> executing -> done.
"""

from __future__ import annotations

import asyncio
import time
from pathlib import Path

import httpx
import pytest
from conftest import free_udp_port
from gcs_support import ServedApp, bus_settings

from companion.net.bus import SwarmBus
from companion.net.commands import Drop, order_of
from companion.net.messages import Ack, Command, Progress
from companion.net.udp import UdpBusConfig
from companion.net.wire import MAX_FRAME_BYTES
from gcs.app import create_app

TOKEN = "bus-test-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
KEY = b"gcs-bus-test-key-0123456789"


async def next_command(bus: SwarmBus, command_id: int) -> Command:
    """The Command with this id as `bus` receives it (earlier ones are skipped)."""
    async with asyncio.timeout(10):
        while True:
            envelope = await bus.recv()
            message = envelope.message
            if isinstance(message, Command) and message.command_id == command_id:
                assert envelope.sender_id == 255
                return message


def test_commands_cross_the_bus_and_progress_updates_status(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("SWARM_KEY", KEY.decode())
    port = free_udp_port()
    settings = bus_settings(tmp_path, port, (1, 2))  # two aircraft expected, no MAVLink peer

    async def scenario(url: str) -> None:
        config = UdpBusConfig(port=port)
        one = await SwarmBus.live(node_id=1, key=KEY, config=config)
        two = await SwarmBus.live(node_id=2, key=KEY, config=config)
        forger = await SwarmBus.live(node_id=1, key=b"wrong-key-wrong-key-wrong", config=config)
        try:
            await exchange(url, one, two, forger)
        finally:
            for bus in (one, two, forger):
                bus.close()

    async def exchange(url: str, one: SwarmBus, two: SwarmBus, forger: SwarmBus) -> None:
        async with httpx.AsyncClient(base_url=url, headers=AUTH) as client:
            body = {"formation": {"shape": "line_abreast", "spacing_m": 80}}
            accepted = (await client.post("/api/commands/formation", json=body)).json()
            assert accepted["status"] == "sent"
            got = await next_command(one, accepted["id"])
            assert (got.command_id, got.kind) == (accepted["id"], "switch")  # REST formation = a switch
            assert got.body["formation"]["shape"] == "line_abreast"
            assert (await next_command(two, accepted["id"])).kind == "switch"

            def progress(node: int, status: str, rounds: int, err_m: float) -> Progress:
                return Progress(node, accepted["id"], status, rounds, {"formation_error_max_m": err_m})

            one.send(progress(1, "executing", 3, 4.0), time.time())
            await wait_status(client, accepted["id"], "executing")
            one.send(progress(1, "done", 5, 2.0), time.time())
            two.send(progress(2, "executing", 6, 9.0), time.time())
            await wait_status(client, accepted["id"], "executing")
            two.send(progress(2, "done", 7, 1.5), time.time())
            final = await wait_status(client, accepted["id"], "done")
            assert final["comm_rounds"] == 7
            assert final["metrics"]["formation_error_max_m"] == 2.0  # worst of the latest reports
            # a member refusing a command fails it (the dropped aircraft 2 is no member of its drop)
            refused = (await client.post("/api/commands/drop", json={"aircraft": [2]})).json()
            assert order_of(await next_command(two, refused["id"])).spec == Drop(aircraft=[2])
            one.send(Ack(1, refused["id"], ok=False, detail="cannot re-form"), time.time())
            await wait_status(client, refused["id"], "failed")
            # progress signed with the wrong key is rejected: the genuine report after it wins
            faults = (await client.post("/api/commands/faults", json={"loss": 0.2})).json()
            faults_command = await next_command(one, faults["id"])
            assert (faults_command.kind, faults_command.body) == (
                "faults",
                {"loss": 0.2},
            )  # only what was set
            forger.send(Progress(1, faults["id"], "done", 1, {}), time.time())
            forger.send(Progress(2, faults["id"], "done", 1, {}), time.time())
            one.send(Progress(1, faults["id"], "executing", 1, {}), time.time())
            await wait_status(client, faults["id"], "executing")
            assert (await client.get("/healthz")).json()["sink"] == "swarm-bus"
            # a command too large for one bus frame is stored and marked failed, with the reason
            many = [{"center": [i * 10.0, 0.0], "radius_m": 5.0} for i in range(MAX_FRAME_BYTES // 16)]
            area = {"center": [0, 0], "length_m": 9000, "width_m": 100}
            body = {"area": area, "obstacles": many, "reform": {"shape": "v"}}
            too_big = await client.post("/api/commands/avoid", json=body)
            assert too_big.status_code == 202 and too_big.json()["status"] == "failed"
            stored = (await client.get(f"/api/commands/{too_big.json()['id']}")).json()
            assert "cannot put command" in stored["reason"]

    with ServedApp(create_app(settings, token=TOKEN)) as served:
        asyncio.run(scenario(served.url))
        statuses = [c["status"] for c in httpx.get(f"{served.url}/api/commands").json()]
        assert statuses == ["failed", "executing", "failed", "done"]  # newest first


async def wait_status(client: httpx.AsyncClient, command_id: int, status: str) -> dict[str, object]:
    async with asyncio.timeout(10):
        while True:
            record = (await client.get(f"/api/commands/{command_id}")).json()
            if record["status"] == status:
                return record
            await asyncio.sleep(0.02)
