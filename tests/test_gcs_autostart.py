"""`--autostart`: the ground station uploads and starts a scenario itself once every aircraft
has a fix (docker compose has no `swarm up` to do it), and never twice across restarts.

A real `python -m vehicle` gives the fix; no swarm bus, so the started timeline ends failed
("no swarm bus"), which is not what is tested here: the upload and the start are.
"""

from __future__ import annotations

from pathlib import Path

import httpx
import pytest
from gcs_support import ServedApp, wait_until
from mavlink_support import vehicle_process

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


def autostarted(settings: GcsSettings) -> tuple[str, list[dict[str, object]], list[str]]:
    """Serve the app until its autostart has decided: (what it did, scenarios, command kinds)."""
    app = create_app(settings, token="t")
    with ServedApp(app) as served, httpx.Client(base_url=served.url) as client:
        task = wait_until(lambda: getattr(app.state, "autostart", None), 10, "the autostart task")
        wait_until(task.done, 60, "the autostart to decide (a fix first)")
        scenarios = client.get("/api/scenarios").json()
        kinds = [c["kind"] for c in client.get("/api/commands").json()]
    return task.result(), scenarios, kinds


def test_the_scenario_starts_once_every_aircraft_has_a_fix_and_not_again_after_a_restart(
    tmp_path: Path,
) -> None:
    settings = GcsSettings(data_dir=tmp_path, aircraft=[AircraftEndpoint(id=VEHICLE_ID)], autostart="default")
    with vehicle_process(VEHICLE_ID, speedup=4.0):
        outcome, first, kinds = autostarted(settings)
        assert outcome == "started" and [r["name"] for r in first] == ["swarm-up-default-1"]
        assert first[0]["started_unix_s"] and kinds.count("start") == 1, (first, kinds)
        outcome, again, kinds = autostarted(settings)  # a restart on the same store
    assert outcome == "started before" and again == first and kinds.count("start") == 1, (again, kinds)
