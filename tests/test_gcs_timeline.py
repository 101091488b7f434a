"""The ground station plays a started scenario's timeline on the real swarm bus, on the swarm clock.

Three real `SwarmBus.live` nodes stand in for companions (the live companions are covered by
tests/test_swarm_up.py): they beacon, and answer each Command with Progress when the test
says so. The ground station runs at speedup 10 with an epoch 100 s in the past, so its swarm
clock is 900 s ahead of the wall clock: a bus node on the wall clock would have every frame
rejected (outside the 10 s window). The director's rules themselves are tested on a fake
clock in tests/test_director.py; tests/test_gcs_runner.py drives the runner on one.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from pathlib import Path
from typing import Any

import httpx
import pytest
from conftest import free_udp_port
from gcs_support import ServedApp, wait_until

from companion.net.bus import SwarmBus
from companion.net.clock import SwarmClock
from companion.net.commands import Faults, order_of
from companion.net.faults import FaultConfig
from companion.net.messages import Ack, Beacon, Command, Progress
from companion.net.udp import UdpBusConfig
from gcs.app import create_app
from gcs.settings import AircraftEndpoint, GcsSettings
from station.ground import timeline_of
from station.scenario import load_scenario, parse_scenario
from swarm.lockstep import LockstepRun, RunOptions

TOKEN = "timeline-test-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
KEY = b"gcs-timeline-test-key-0123456789"
SPEEDUP = 10.0
PAPER = Path(__file__).parent.parent / "scenarios" / "paper"
SCENARIO: dict[str, Any] = {
    "name": "timeline-test",
    "aircraft": {"count": 3, "launch": {"point": [0, 0], "interval_s": 5, "heading_deg": 90}},
    "timeline": [
        {"command": "assemble", "point": [0, 2000], "formation": {"shape": "inverted_v", "spacing_m": 100}},
        {"command": "switch", "formation": {"shape": "v", "spacing_m": 100}},
        {"command": "drop", "aircraft": [3], "at_s": 30},
        {"command": "switch", "formation": {"shape": "line_abreast", "spacing_m": 80}},
    ],
}


@pytest.mark.parametrize("path", sorted(PAPER.glob("*.yaml")), ids=lambda p: p.stem)
def test_timeline_entries_are_the_scenario_entries_after_its_faults(path: Path) -> None:
    scenario = load_scenario(path)
    steps = timeline_of(scenario)
    run = LockstepRun(scenario, RunOptions())
    assert run.medium.faults.perfect  # until the station's faults command reaches the medium
    for order in run.station.step(0.0):
        run._issue(order, 0.0)
    if scenario.network.faulty():  # the scenario's faults, first
        first, *steps = steps
        assert isinstance(first.spec, Faults)
        assert run.medium.faults.config == scenario.network.fault_config()  # lockstep: on its medium
        live = Faults.model_validate(first.spec.changes()).fault_config(FaultConfig(loss=0.5))  # from the bus
        assert live == scenario.network.fault_config()  # every channel field: the old faults are gone
    else:
        assert run.medium.faults.perfect
    assert [e.spec for e in steps] == scenario.timeline
    assert [e.at_s for e in steps] == [getattr(entry, "at_s", 0.0) for entry in scenario.timeline]


class StandIns:
    """Bus nodes 1..3 on the swarm clock: beacon every 0.1 s wall, record every Command."""

    def __init__(self, buses: dict[int, SwarmBus], clock: SwarmClock) -> None:
        self.buses = buses
        self.clock = clock
        self.commands: list[tuple[float, Command]] = []  # (swarm time heard, command)
        self.beaconing = asyncio.Event()

    async def run(self) -> None:
        while True:
            now = self.clock()
            for i, bus in self.buses.items():
                if self.beaconing.is_set():
                    bus.send(Beacon(i, now, 0.0, 0.0, 300.0, 30.0, 0.0, 90.0, 0, 65535), now)
                for env in bus.receive(now):
                    m = env.message
                    if isinstance(m, Command) and env.sender_id == 255:
                        bus.send(Ack(i, m.command_id), now)  # else the ground station sends it again
                        if i == 1 and m.command_id not in {c.command_id for _, c in self.commands}:
                            self.commands.append((now, m))
            await asyncio.sleep(0.1)

    def report(self, ids: list[int], command_id: int, status: str) -> None:
        now = self.clock()
        detail = "no route" if status == "failed" else ""
        for i in ids:
            self.buses[i].send(Progress(i, command_id, status, 1, {"slot_error_m": float(i)}, detail), now)

    async def command(self, count: int, timeout_s: float = 10.0) -> Command:
        async with asyncio.timeout(timeout_s):
            while len(self.commands) < count:
                await asyncio.sleep(0.05)
        return self.commands[count - 1][1]


async def status_of(client: httpx.AsyncClient, command_id: int, want: str, timeout_s: float = 10.0) -> dict:
    async with asyncio.timeout(timeout_s):
        while (record := (await client.get(f"/api/commands/{command_id}")).json())["status"] != want:
            await asyncio.sleep(0.05)
    return record


def served_timeline(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[ServedApp, int, SwarmClock]:
    monkeypatch.setenv("SWARM_KEY", KEY.decode())
    port = free_udp_port()
    epoch = time.time() - 100.0
    settings = GcsSettings(
        data_dir=tmp_path,
        swarm_bus_port=port,
        speedup=SPEEDUP,
        epoch=epoch,
        aircraft=[AircraftEndpoint(id=i, port=1) for i in (1, 2, 3)],  # no MAVLink peers needed
    )
    return ServedApp(create_app(settings, token=TOKEN)), port, SwarmClock(epoch, SPEEDUP)


async def with_stand_ins(port: int, clock: SwarmClock, body: Any) -> None:
    config = UdpBusConfig(port=port)
    buses = {
        i: await SwarmBus.live(node_id=i, key=KEY, config=config, clock=clock, speedup=SPEEDUP)
        for i in (1, 2, 3)
    }
    stand_ins = StandIns(buses, clock)
    task = asyncio.create_task(stand_ins.run())
    try:
        await body(stand_ins)
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task
        for bus in buses.values():
            bus.close()


def test_start_plays_the_timeline_one_command_after_the_other(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    served, port, clock = served_timeline(tmp_path, monkeypatch)
    expected = timeline_of(parse_scenario(SCENARIO))

    async def play(swarm: StandIns) -> None:
        async with httpx.AsyncClient(base_url=served.url, headers=AUTH) as client:
            scenario_id = (await client.post("/api/scenarios", json=SCENARIO)).json()["id"]
            started = (await client.post(f"/api/scenarios/{scenario_id}/start")).json()
            start_id = started["command_id"]
            await status_of(client, start_id, "executing")
            await asyncio.sleep(1.0)  # no beacons yet: the timeline must wait for the swarm
            listed = (await client.get("/api/commands")).json()
            assert [(c["kind"], c["status"]) for c in listed][-1] == ("start", "executing")
            assert {c["status"] for c in listed[:-1]} == {"queued"} and len(listed) == 1 + len(expected)
            assert swarm.commands == []
            swarm.beaconing.set()
            ids = []
            for k, (spec, at_s) in enumerate((e.spec, e.at_s) for e in expected):
                command = await swarm.command(k + 1)
                heard_s = swarm.commands[k][0]
                order = order_of(command)
                assert order.spec == spec
                if k == 0:  # the assembly is planned with the scenario's launch, in id order
                    assert order.setup is not None and order.setup.launch is not None
                    assert order.setup.launch.order == [1, 2, 3]
                ids.append(command.command_id)
                record = (await client.get(f"/api/commands/{command.command_id}")).json()
                assert record["scenario_id"] == scenario_id and record["kind"] == spec.command
                if spec.command == "drop":
                    assert heard_s - swarm.commands[0][0] >= at_s - 1.5  # heard within a 0.1 s poll
                members = [1, 2] if k >= 2 else [1, 2, 3]
                swarm.report(members[:-1], command.command_id, "done")
                await asyncio.sleep(0.5)  # one member still flying: nothing else may be sent
                assert len(swarm.commands) == k + 1
                assert (await client.get(f"/api/commands/{command.command_id}")).json()["status"] != "done"
                swarm.report(members[-1:], command.command_id, "done")
                done = await status_of(client, command.command_id, "done")
                assert done["metrics"]["slot_error_m"] == members[-1]
            start = await status_of(client, start_id, "done")
            assert start["kind"] == "start" and len(ids) == len(set(ids)) == 4

    with served:
        asyncio.run(with_stand_ins(port, clock, play))


def test_a_failed_command_fails_the_start_with_its_reason(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    served, port, clock = served_timeline(tmp_path, monkeypatch)

    async def play(swarm: StandIns) -> None:
        swarm.beaconing.set()
        async with httpx.AsyncClient(base_url=served.url, headers=AUTH) as client:
            scenario_id = (await client.post("/api/scenarios", json=SCENARIO)).json()["id"]
            start_id = (await client.post(f"/api/scenarios/{scenario_id}/start")).json()["command_id"]
            assemble = await swarm.command(1)
            swarm.report([2], assemble.command_id, "failed")
            failed = await status_of(client, assemble.command_id, "failed")
            assert failed["reason"] == "aircraft 2: no route"
            switch = await swarm.command(2)  # the queue goes on: each command ends on its own
            assert switch.kind == "switch"
            for k in (2, 3, 4):
                command = swarm.commands[k - 1][1] if k == 2 else await swarm.command(k, timeout_s=10.0)
                swarm.report([1, 2] if k > 2 else [1, 2, 3], command.command_id, "done")
            start = await status_of(client, start_id, "failed")
            assert start["reason"] == f"command {assemble.command_id} (assemble): aircraft 2: no route"

    with served:
        asyncio.run(with_stand_ins(port, clock, play))


def test_a_timeline_still_playing_fails_when_the_ground_station_stops(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    served, _port, _clock = served_timeline(tmp_path, monkeypatch)
    with served:  # no companion ever beacons: the timeline waits for the swarm
        scenario_id = httpx.post(f"{served.url}/api/scenarios", json=SCENARIO, headers=AUTH).json()["id"]
        started = httpx.post(f"{served.url}/api/scenarios/{scenario_id}/start", headers=AUTH).json()
        url = f"{served.url}/api/commands/{started['command_id']}"
        wait_until(lambda: httpx.get(url).json()["status"] == "executing", what="the start executing")
    again, _port, _clock = served_timeline(tmp_path, monkeypatch)
    with again:
        start = httpx.get(f"{again.url}/api/commands/{started['command_id']}").json()
        first = httpx.get(f"{again.url}/api/commands/{started['command_id'] + 1}").json()  # its first entry
    assert (start["status"], start["reason"]) == ("failed", "the ground station stopped")
    assert (first["status"], first["reason"]) == ("failed", "the ground station stopped")
