"""GET /api/commands/{id}/plan: the routes and slots the members reported over the real bus.

Two bus nodes stand in for companions and answer a formation command with Progress carrying
their routes; a node without the key sends a route in aircraft 2's name. The plan shows
exactly the two genuine routes, their flown paths drawn with the turn radius, and nothing
forged; an unknown command is a 404, a command not planned yet has no routes; the store keeps the
members a command was sent to.
"""

from __future__ import annotations

import asyncio
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
from conftest import free_udp_port
from gcs_support import ServedApp, bus_settings
from test_gcs_bus import next_command, wait_status

from companion.net.bus import SwarmBus
from companion.net.messages import Progress
from companion.net.udp import UdpBusConfig
from gcs.app import create_app

TOKEN = "plan-test-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
KEY = b"gcs-plan-test-key-0123456789"
ROUTES = {
    1: [(0.0, 0.0), (0.0, 1200.0), (900.0, 1500.0)],
    2: [(100.0, 0.0), (100.0, 900.0), (950.0, 1400.0)],
}


def test_the_plan_shows_the_routes_members_reported_and_nothing_forged(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("SWARM_KEY", KEY.decode())
    port = free_udp_port()
    settings = bus_settings(tmp_path, port, (1, 2))

    async def scenario(url: str) -> None:
        config = UdpBusConfig(port=port)
        nodes = [await SwarmBus.live(node_id=i, key=KEY, config=config) for i in (1, 2)]
        forger = await SwarmBus.live(node_id=2, key=b"wrong-key-wrong-key-wrong", config=config)
        try:
            async with httpx.AsyncClient(base_url=url, headers=AUTH) as client:
                await exchange(client, nodes, forger)
        finally:
            for bus in (*nodes, forger):
                bus.close()

    async def exchange(client: httpx.AsyncClient, nodes: list[SwarmBus], forger: SwarmBus) -> None:
        assert (await client.get("/api/commands/99/plan")).status_code == 404
        body = {"formation": {"shape": "line_abreast", "spacing_m": 80}}
        accepted = (await client.post("/api/commands/formation", json=body)).json()
        command_id = accepted["id"]
        await next_command(nodes[0], command_id)
        empty = (await client.get(f"/api/commands/{command_id}/plan")).json()
        assert (empty["members"], empty["routes"]) == ([1, 2], [])
        forged = [(0.0, 0.0), (5000.0, 5000.0)]
        forger.send(Progress(2, command_id, "executing", 1, route=forged, slot=forged[-1]), time.time())
        for ident, bus in zip((1, 2), nodes, strict=True):
            route = ROUTES[ident]
            progress = Progress(
                ident,
                command_id,
                "executing",
                2,
                planned_arrival_s=100.0 + ident,
                route=route,
                slot=route[-1],
            )
            bus.send(progress, time.time())
        await wait_status(client, command_id, "executing")
        async with asyncio.timeout(10):
            while len((plan := (await client.get(f"/api/commands/{command_id}/plan")).json())["routes"]) < 2:
                await asyncio.sleep(0.05)
        assert plan["planned_arrival_s"] == 102.0 and plan["turn_radius_m"] == 300.0
        for row in plan["routes"]:
            route = ROUTES[row["aircraft_id"]]
            assert [tuple(p) for p in row["waypoints"]] == route and tuple(row["slot"]) == route[-1]
            path = np.array(row["path"])
            assert np.allclose(path[0], route[0]) and np.allclose(path[-1], route[-1])
            assert np.hypot(*np.diff(path, axis=0).T).max() <= 25.0 + 1e-6
        assert all([5000.0, 5000.0] not in row["waypoints"] for row in plan["routes"])
        record = (await client.get(f"/api/commands/{command_id}")).json()
        assert (record["members"], record["planned_arrival_s"]) == ([1, 2], 102.0)  # as stored

    with ServedApp(create_app(settings, token=TOKEN)) as served:
        asyncio.run(scenario(served.url))
