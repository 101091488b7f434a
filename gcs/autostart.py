"""Autostart: the ground station starts one scenario by itself once every aircraft reports a fix.

Where nobody drives the REST API at start-up (docker compose; `swarm up` uploads and starts
its scenario itself), `--autostart FILE` uploads the scenario file and starts it as
`POST /api/scenarios` + `/start` would, and `--autostart default` does so with the scenario
`swarm up` flies by default for the aircraft listed (catapult at the origin, inverted V).
A restarted ground station (compose restarts it; its store lives on a volume) does not start
the same scenario twice: a stored scenario of that name that was started already is left alone.
"""

from __future__ import annotations

import asyncio
import logging
from pathlib import Path

from fastapi.concurrency import run_in_threadpool

from gcs.runner import CommandRunner
from gcs.state import GcsState
from station.scenario import Scenario, ScenarioError, default_scenario, load_scenario
from vehicle.ports import MAX_AIRCRAFT_ID

log = logging.getLogger(__name__)
DEFAULT = "default"
POLL_S = 0.5  # wall seconds between looks at the fleet


def autostart_scenario(value: str, aircraft_count: int) -> Scenario:
    """The scenario `--autostart VALUE` names; ScenarioError (one line) when it cannot be used."""
    if value == DEFAULT:
        if not 1 <= aircraft_count <= MAX_AIRCRAFT_ID:
            raise ScenarioError("--autostart default needs the aircraft list (--aircraft)")
        return default_scenario(aircraft_count)
    scenario = load_scenario(Path(value))
    if scenario.aircraft.count != aircraft_count:
        raise ScenarioError(
            f"{value}: {scenario.aircraft.count} aircraft, but the ground station lists {aircraft_count}"
        )
    return scenario


def every_aircraft_has_fix(state: GcsState) -> bool:
    return all(t.state.lat is not None for t in state.fleet.aircraft.values())


async def run_autostart(state: GcsState, runner: CommandRunner, scenario: Scenario) -> str:
    """Wait for a fix from every aircraft, then upload and start `scenario` unless it ran before;
    returns what it did ("started" or "started before")."""
    while not every_aircraft_has_fix(state):
        await asyncio.sleep(POLL_S)
    stored = await run_in_threadpool(state.store.list_scenarios)
    if any(r.name == scenario.name and r.started_unix_s for r in stored):
        log.info("autostart: scenario %r was started before; not starting it again", scenario.name)
        return "started before"
    body = scenario.model_dump(mode="json")
    record = await run_in_threadpool(state.store.add_scenario, scenario.name, body)
    command = await runner.start_record(record)
    log.info("autostart: scenario %r (%s) started, command %d", scenario.name, record.id, command.id)
    return "started"
