"""Command resource: formation, avoid, drop and fault-injection commands, and their status."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Path, status
from fastapi.concurrency import run_in_threadpool

from gcs.api.bodies import AvoidCommand, CommandBody, DropCommand, FaultsCommand, FormationCommand
from gcs.api.models import CommandAccepted, CommandOut
from gcs.api.routes.common import NOT_FOUND, TOO_LARGE, UNAUTHORIZED, UNPARSEABLE, submit_command
from gcs.auth import Authorized
from gcs.state import GcsDep, GcsState

router = APIRouter(prefix="/api/commands", tags=["commands"])
MAX_COMMAND_ID = 2**32 - 1  # the swarm bus carries command ids as u32
_POST: dict[str, Any] = {
    "status_code": status.HTTP_202_ACCEPTED,
    "dependencies": [Authorized],
    "responses": {**UNAUTHORIZED, **TOO_LARGE, **UNPARSEABLE},
}


async def _accept(gcs: GcsState, kind: str, body: CommandBody, only_set: bool = False) -> CommandAccepted:
    """Store and hand on; `only_set` stores just the fields the client gave (a partial change)."""
    dumped = body.model_dump(mode="json", exclude_unset=only_set, exclude_none=not only_set)
    record = await submit_command(gcs, kind, body.to_spec(), dumped)
    return CommandAccepted(id=record.id, kind=record.kind, status=record.status)  # type: ignore[arg-type]


@router.post("/formation", **_POST)
async def formation(body: FormationCommand, gcs: GcsDep) -> CommandAccepted:
    """Switch the swarm to a formation (the timeline's `switch` entry)."""
    return await _accept(gcs, "formation", body)


@router.post("/avoid", **_POST)
async def avoid(body: AvoidCommand, gcs: GcsDep) -> CommandAccepted:
    """Cross an obstacle field in sub-formations, then reform; the map shows the obstacles."""
    accepted = await _accept(gcs, "avoid", body)
    gcs.overlay = {
        "area": body.area.model_dump(mode="json"),
        "obstacles": [o.model_dump(mode="json") for o in body.obstacles],
    }
    return accepted


@router.post("/drop", **_POST)
async def drop(body: DropCommand, gcs: GcsDep) -> CommandAccepted:
    """Take aircraft out of the swarm (drop-out handling)."""
    return await _accept(gcs, "drop", body)


@router.post("/faults", **_POST)
async def faults(body: FaultsCommand, gcs: GcsDep) -> CommandAccepted:
    """Change the bus's fault injection (loss, delay, loss per round); keys not given stay as they are."""
    return await _accept(gcs, "faults", body, only_set=True)


@router.get("", summary="Recent commands, newest first")
async def list_commands(gcs: GcsDep) -> list[CommandOut]:
    records = await run_in_threadpool(gcs.store.list_commands)
    return [CommandOut.model_validate(r, from_attributes=True) for r in records]


@router.get("/{command_id:int}", responses=NOT_FOUND)
async def get_command(command_id: Annotated[int, Path(ge=1, le=MAX_COMMAND_ID)], gcs: GcsDep) -> CommandOut:
    record = await run_in_threadpool(gcs.store.get_command, command_id)
    if record is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no command {command_id}")
    return CommandOut.model_validate(record, from_attributes=True)
