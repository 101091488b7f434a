"""Autostart: the ground station starts one scenario by itself before its API takes a command.

`--autostart FILE` (`swarm up` and docker compose pass it) uploads the scenario file and starts
it as `POST /api/scenarios` + `/start` would, and `--autostart default` does so with the
scenario `swarm up` flies by default for the aircraft listed (catapult at the origin,
inverted V). It runs in the lifespan before the API opens, so the swarm's own launch and
assembly are queued first and a command posted at start-up waits behind them; the start's
timeline itself waits until every aircraft is heard on the swarm bus.
A restarted ground station (compose restarts it; its store lives on a volume) does not start
the same scenario twice: a stored scenario of that name that was started already is left alone,
unless `--autostart-again` says the swarm is a fresh one (swarm up).
"""

from __future__ import annotations

import logging
from pathlib import Path

from fastapi.concurrency import run_in_threadpool

from gcs.runner import CommandRunner
from gcs.state import GcsState
from station.scenario import Scenario, ScenarioError, default_scenario, load_scenario
from vehicle.ports import MAX_AIRCRAFT_ID

log = logging.getLogger(__name__)
DEFAULT = "default"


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


async def run_autostart(state: GcsState, runner: CommandRunner, scenario: Scenario) -> str:
    """Upload and start `scenario` unless it ran before (and `autostart_again` is off); returns
    what it did ("started" or "started before")."""
    stored = await run_in_threadpool(state.store.list_scenarios)
    if not state.settings.autostart_again and any(
        r.name == scenario.name and r.started_unix_s for r in stored
    ):
        log.info("autostart: scenario %r was started before; not starting it again", scenario.name)
        return "started before"
    body = scenario.model_dump(mode="json")
    record = await run_in_threadpool(state.store.add_scenario, scenario.name, body)
    command = await runner.start_record(record)
    log.info("autostart: scenario %r (%s) started, command %d", scenario.name, record.id, command.id)
    return "started"
