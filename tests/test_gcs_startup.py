"""A formation command while the whole swarm waits on its catapults, with no launch queued, is
refused (409 with the reason); once a scenario that assembles the swarm is started it queues
behind the launch. An aircraft not heard yet is not known to be on its catapult."""

from __future__ import annotations

from pathlib import Path

import httpx
from gcs_support import ServedApp

from companion.net.commands import Drop, Formation, Switch
from gcs.app import create_app
from gcs.fleet import Fleet
from gcs.settings import AircraftEndpoint, GcsSettings
from station.director import Timing
from station.ground import NOT_LAUNCHED, GroundStation
from station.scenario import default_scenario

TOKEN = "startup-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
SWITCH = {"formation": {"shape": "column", "spacing_m": 120}}


def on_the_catapult(fleet: Fleet) -> None:
    for telemetry in fleet.aircraft.values():
        telemetry.state.mode_number = 13  # TAKEOFF, disarmed: waiting for its launch
        telemetry.state.armed = False


def test_a_switch_on_the_catapult_is_refused_until_a_launch_is_queued(tmp_path: Path) -> None:
    settings = GcsSettings(data_dir=tmp_path, aircraft=[AircraftEndpoint(id=1), AircraftEndpoint(id=2)])
    app = create_app(settings, token=TOKEN)
    with ServedApp(app) as served, httpx.Client(base_url=served.url, headers=AUTH) as client:
        unheard = client.post("/api/commands/switch", json=SWITCH)
        assert unheard.status_code == 202  # nothing heard: not known to be on the catapult
        on_the_catapult(app.state.gcs.fleet)
        refused = client.post("/api/commands/formation", json=SWITCH)
        assert (refused.status_code, refused.json()["detail"]) == (409, NOT_LAUNCHED)
        assert client.post("/api/commands/drop", json={"aircraft": [2]}).status_code == 202
        scenario = client.post("/api/scenarios", json=default_scenario(2).model_dump(mode="json")).json()
        assert client.post(f"/api/scenarios/{scenario['id']}/start").status_code == 202
        queued = client.post("/api/commands/switch", json=SWITCH)
        assert queued.status_code == 202 and queued.json()["status"] == "queued", queued.json()
        kinds = [c["kind"] for c in client.get("/api/commands").json()]
        assert kinds.count("switch") == 2 and "assemble" in kinds  # the refused one was never stored


def test_the_refusal_rule() -> None:
    station = GroundStation([1, 2], Timing())
    switch = Switch(formation=Formation(shape="v"))
    assert station.refusal(switch, on_catapult=True) == NOT_LAUNCHED
    assert station.refusal(switch, on_catapult=False) is None
    assert station.refusal(Drop(aircraft=[1]), on_catapult=True) is None
    start = station.start(default_scenario(2), 0.0)
    assert station.refusal(switch, on_catapult=True) is None  # the launch is queued
    station.director.supersede(start.entry_ids, 1.0, "superseded")
    assert station.refusal(switch, on_catapult=True) == NOT_LAUNCHED  # and no longer


def test_the_fleet_is_on_its_catapults_only_when_every_aircraft_says_so() -> None:
    fleet = Fleet([1, 2], None, 5.0)
    assert not fleet.on_catapult()
    on_the_catapult(fleet)
    assert fleet.on_catapult()
    fleet.aircraft[2].state.armed = True  # launched
    assert not fleet.on_catapult()
