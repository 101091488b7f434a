"""The live map draws what the swarm planned (real headless Chromium).

Four bus nodes stand in for the companions: they answer a switch with Progress carrying the
routes `swarm plan` (the same planner) gives for it. The map draws exactly those routes, point
for point what GET /api/commands/{id}/plan returns, with a slot per aircraft; the commands
panel shows the planned arrival counting down against the swarm clock and 4 of 4 members
reporting; hold, which plans no route, clears them. No console errors.
"""

from __future__ import annotations

import asyncio
import re
import threading
import time
from pathlib import Path
from typing import Any

import httpx
import pytest
from conftest import free_udp_port
from gcs_support import ServedApp, bus_settings, wait_until
from playwright.sync_api import Page, expect
from test_gcs_page import PageWatch, page

from companion.net.bus import SwarmBus
from companion.net.messages import Command, Progress
from companion.net.udp import UdpBusConfig
from gcs.app import create_app
from gcs.settings import Origin
from station.scenario import parse_scenario
from swarm.plan_cmd import plan_command

__all__ = ["page"]  # the browser fixture, shared with test_gcs_page

TOKEN = "page-plan-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
KEY = b"page-plan-test-key-0123456789"
IDS = (1, 2, 3, 4)
SCENARIO = {
    "name": "page-plan",
    "aircraft": {"count": 4, "initial": {"positions": [[0, 0], [0, 150], [0, 300], [0, 450]]}},
    "timeline": [{"command": "switch", "formation": {"shape": "v", "spacing_m": 100}}],
}


class Companions:
    """Bus nodes 1..4 that answer every switch with its planned routes, in a thread of their own."""

    def __init__(self, port: int, routes: dict[int, dict[str, Any]]) -> None:
        self.port, self.routes = port, routes
        self.stop = threading.Event()
        self.thread = threading.Thread(target=lambda: asyncio.run(self._run()), daemon=True)

    def __enter__(self) -> Companions:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        self.thread.join(10)

    async def _run(self) -> None:
        config = UdpBusConfig(port=self.port)
        nodes = [await SwarmBus.live(node_id=i, key=KEY, config=config) for i in IDS]
        try:
            await asyncio.gather(*(self._answer(ident, bus) for ident, bus in zip(IDS, nodes, strict=True)))
        finally:
            for bus in nodes:
                bus.close()

    async def _answer(self, ident: int, bus: SwarmBus) -> None:
        while not self.stop.is_set():
            try:
                envelope = await asyncio.wait_for(bus.recv(), 0.2)
            except TimeoutError:
                continue
            command = envelope.message
            if not isinstance(command, Command):
                continue
            if command.kind == "switch":
                row = self.routes[ident]
                route = [tuple(p) for p in row["waypoints"]]
                arrival = command.issued_s + row["arrival_s"]
                report = Progress(
                    ident, command.command_id, "executing", 3, {}, "", arrival, True, {}, route, route[-1]
                )
            else:
                report = Progress(ident, command.command_id, "executing", 0)
            bus.send(report, time.time())


@pytest.mark.slow
def test_the_map_draws_the_routes_the_members_reported(
    tmp_path: Path, page: Page, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("SWARM_KEY", KEY.decode())
    planned = plan_command(parse_scenario(SCENARIO), 1)
    routes = {row["id"]: row for row in planned["aircraft"]}
    port = free_udp_port()
    settings = bus_settings(tmp_path, port, IDS, origin=Origin(lat=47.0, lon=8.0, alt_m=0.0))
    with ServedApp(create_app(settings, token=TOKEN)) as served, Companions(port, routes):
        watch = PageWatch(page)
        page.goto(f"{served.url}/#token={TOKEN}")
        expect(page.locator("#link-status")).to_have_text("telemetry: live")
        with httpx.Client(base_url=served.url, headers=AUTH) as client:
            posted = client.post(
                "/api/commands/formation", json={"formation": {"shape": "v", "spacing_m": 100}}
            )
            command_id = posted.json()["id"]

            def all_routes() -> dict[str, Any] | None:
                plan: dict[str, Any] = client.get(f"/api/commands/{command_id}/plan").json()
                return plan if len(plan["routes"]) == len(IDS) else None

            plan = wait_until(all_routes, 15, "every member's route reported")
            drawn = wait_until(
                lambda: (d := page.evaluate("() => gcsMap.planDrawn()")) and len(d) == len(IDS) and d,
                15,
                "the routes drawn",
            )
            assert [d["aircraft_id"] for d in drawn] == list(IDS)
            for row, shown in zip(plan["routes"], drawn, strict=True):
                assert shown["points"] == row["path"], row["aircraft_id"]  # point for point
                assert row["waypoints"] == routes[row["aircraft_id"]]["waypoints"]
            expect(page.locator(".leaflet-overlay-pane path.plan")).to_have_count(len(IDS))
            expect(page.locator(".leaflet-overlay-pane path.slot")).to_have_count(len(IDS))
            row = page.locator(f'#commands-table tbody tr[data-id="{command_id}"]')
            expect(row.locator("td.reporting")).to_have_text("4/4")
            expect(row.locator("td.arrives")).to_have_text(re.compile(r"^in \d+ s$"))
            client.post("/api/commands/hold")
            expect(page.locator(".leaflet-overlay-pane path.plan")).to_have_count(0, timeout=15_000)
    assert watch.errors == [] and watch.external == []
