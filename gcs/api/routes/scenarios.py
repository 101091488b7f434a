"""Scenario resource: upload (YAML or JSON, validated by the scenario schema), list, read, start."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Request, status
from fastapi.concurrency import run_in_threadpool
from fastapi.exceptions import RequestValidationError

from gcs.api.models import ScenarioCreated, ScenarioOut, ScenarioStarted, ScenarioSummary
from gcs.api.routes.common import INVALID, NOT_FOUND, TOO_LARGE, UNAUTHORIZED, RunnerDep
from gcs.auth import Authorized
from gcs.scenario_input import ScenarioInputError, parse_scenario_bytes, validate_scenario
from gcs.state import GcsDep
from gcs.store import ScenarioRecord

router = APIRouter(prefix="/api/scenarios", tags=["scenarios"])

_SCENARIO_BODY = {  # the Scenario schema is merged into the components by gcs.app
    "required": True,
    "description": "A scenario file as docs/architecture.md defines it, as JSON or YAML.",
    "content": {
        "application/json": {"schema": {"$ref": "#/components/schemas/Scenario"}},
        "application/yaml": {"schema": {"type": "string"}},
    },
}


def _out(record: ScenarioRecord) -> ScenarioOut:
    return ScenarioOut(
        id=record.id,
        name=record.name,
        created_unix_s=record.created_unix_s,
        started_unix_s=record.started_unix_s,
        scenario=record.body,
    )


@router.post(
    "",
    status_code=status.HTTP_201_CREATED,
    dependencies=[Authorized],
    responses={**UNAUTHORIZED, **TOO_LARGE, **INVALID},
    openapi_extra={"requestBody": _SCENARIO_BODY},
)
async def create_scenario(request: Request, gcs: GcsDep) -> ScenarioCreated:
    """Validate and store a scenario; 422 names the offending field."""
    raw = await request.body()
    content_type = request.headers.get("content-type", "")
    try:  # off the event loop: a 256 KiB body takes a while to validate, and the loop serves telemetry
        scenario = await run_in_threadpool(lambda: validate_scenario(parse_scenario_bytes(raw, content_type)))
    except ScenarioInputError as exc:
        raise RequestValidationError(exc.errors) from exc
    record = await run_in_threadpool(gcs.store.add_scenario, scenario.name, scenario.data)
    return ScenarioCreated(id=record.id, name=record.name)


@router.get("")
async def list_scenarios(gcs: GcsDep) -> list[ScenarioSummary]:
    records = await run_in_threadpool(gcs.store.list_scenarios)
    return [
        ScenarioSummary(
            id=r.id, name=r.name, created_unix_s=r.created_unix_s, started_unix_s=r.started_unix_s
        )
        for r in records
    ]


@router.get("/{scenario_id}", responses=NOT_FOUND)
async def get_scenario(scenario_id: str, gcs: GcsDep) -> ScenarioOut:
    record = await run_in_threadpool(gcs.store.get_scenario, scenario_id)
    if record is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no scenario {scenario_id!r}")
    return _out(record)


@router.post(
    "/{scenario_id}/start",
    status_code=status.HTTP_202_ACCEPTED,
    dependencies=[Authorized],
    responses={**UNAUTHORIZED, **NOT_FOUND, **TOO_LARGE},
)
async def start_scenario(scenario_id: str, gcs: GcsDep, runner: RunnerDep) -> ScenarioStarted:
    """Record the start, take the origin and obstacles for the map, queue the timeline (`start` command)."""
    record = await run_in_threadpool(gcs.store.get_scenario, scenario_id)
    if record is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no scenario {scenario_id!r}")
    command = await runner.start_record(record)
    return ScenarioStarted.model_validate(
        {"scenario_id": record.id, "command_id": command.id, "status": command.status}
    )
