"""`--autostart`: the ground station uploads and starts a scenario itself before its API takes
a command (swarm up and docker compose pass it), and never twice across restarts.

No swarm bus and no aircraft heard, so the started timeline waits for the swarm: what is tested
here is the upload, the start, and that a command posted at once queues behind the launch.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import httpx
import pytest
from gcs_support import ServedApp

from gcs.app import create_app
from gcs.autostart import autostart_scenario
from gcs.settings import AircraftEndpoint, GcsSettings
from station.scenario import ScenarioError

VEHICLE_ID = 39
PAPER = Path(__file__).resolve().parents[1] / "scenarios" / "paper"


def test_autostart_values_resolve_or_fail_in_one_line() -> None:
    assert autostart_scenario("default", 4).name == "swarm-up-default-4"
    assert autostart_scenario(str(PAPER / "paper-6.2-scene1.yaml"), 8).aircraft.count == 8
    for value, count, message in [
        ("default", 0, "needs the aircraft list"),
        (str(PAPER / "paper-6.2-scene1.yaml"), 4, "8 aircraft, but the ground station lists 4"),
        ("missing.yaml", 4, "missing.yaml: cannot read"),
    ]:
        with pytest.raises(ScenarioError, match=message):
            autostart_scenario(value, count)


def autostarted(
    settings: GcsSettings,
) -> tuple[str, list[dict[str, object]], list[dict[str, Any]], dict[str, Any]]:
    """Serve the app, post a switch at once: (what the autostart did, scenarios, commands, the switch)."""
    app = create_app(settings, token="t")
    with (
        ServedApp(app) as served,
        httpx.Client(base_url=served.url, headers={"Authorization": "Bearer t"}) as client,
    ):
        outcome: str = app.state.autostart  # decided before the API opened
        posted = client.post("/api/commands/formation", json={"formation": {"shape": "column"}}).json()
        scenarios = client.get("/api/scenarios").json()
        commands = client.get("/api/commands").json()
    return outcome, scenarios, commands, posted


def test_the_scenario_starts_before_the_api_opens_and_not_again_after_a_restart(tmp_path: Path) -> None:
    settings = GcsSettings(data_dir=tmp_path, aircraft=[AircraftEndpoint(id=VEHICLE_ID)], autostart="default")
    outcome, first, commands, posted = autostarted(settings)
    assert outcome == "started" and [r["name"] for r in first] == ["swarm-up-default-1"]
    kinds = [c["kind"] for c in commands]
    assert first[0]["started_unix_s"] and kinds.count("start") == 1, (first, kinds)
    (assemble,) = [c for c in commands if c["kind"] == "assemble"]
    assert assemble["status"] == "queued"  # the timeline waits for the swarm to be heard
    assert posted["status"] == "queued" and posted["queued_behind"] == assemble["id"], posted
    outcome, again, commands, _ = autostarted(settings)  # a restart on the same store
    kinds = [c["kind"] for c in commands]
    assert outcome == "started before" and again == first and kinds.count("start") == 1, (again, kinds)
