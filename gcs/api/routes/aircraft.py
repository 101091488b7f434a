"""Aircraft resource: the latest MAVLink state of every aircraft the ground station listens to,
and handing an aircraft taken over by a console (or in its failsafe) back to the swarm."""

from __future__ import annotations

import asyncio
import time
from typing import Annotated

from fastapi import APIRouter, HTTPException, Path, status
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from gcs.api.models import AircraftOut, ReleaseOut
from gcs.api.routes.common import CONFLICT, NOT_FOUND, UNAUTHORIZED
from gcs.auth import Authorized
from gcs.state import GcsDep
from vehicle.control import RELEASE_COMMAND
from vehicle.ports import MAX_AIRCRAFT_ID

router = APIRouter(prefix="/api/aircraft", tags=["aircraft"])
AircraftId = Annotated[int, Path(ge=1, le=MAX_AIRCRAFT_ID)]
RELEASE_TRIES = 3  # the command protocol: resend an unanswered COMMAND_LONG
RELEASE_TRY_S = 1.0  # wall seconds to wait for its COMMAND_ACK each time


@router.get("")
async def list_aircraft(gcs: GcsDep) -> list[AircraftOut]:
    return [AircraftOut.model_validate(a) for a in gcs.fleet.view(time.monotonic())]


@router.get("/{aircraft_id:int}", responses=NOT_FOUND)
async def get_aircraft(aircraft_id: AircraftId, gcs: GcsDep) -> AircraftOut:
    view = gcs.fleet.view_one(aircraft_id, time.monotonic())
    if view is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"aircraft {aircraft_id} is not configured")
    return AircraftOut.model_validate(view)


@router.post(
    "/{aircraft_id:int}/release",
    dependencies=[Authorized],
    responses={**UNAUTHORIZED, **NOT_FOUND, **CONFLICT, 504: {"description": "the vehicle did not answer"}},
)
async def release(aircraft_id: AircraftId, gcs: GcsDep) -> ReleaseOut:
    """Hand an aircraft a console took over (or in its failsafe) back to the swarm: the vehicle
    takes MAV_CMD_USER_1 (param1 = 1) from the ground station; the next command includes it."""
    link = gcs.links.get(aircraft_id)
    if link is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"aircraft {aircraft_id} is not configured")
    acks = link.telemetry.state.acks
    for _ in range(RELEASE_TRIES):
        acks.pop(RELEASE_COMMAND, None)
        if not link.send(link.release_message()):
            raise HTTPException(status.HTTP_409_CONFLICT, f"aircraft {aircraft_id} is not connected")
        deadline = time.monotonic() + RELEASE_TRY_S
        while RELEASE_COMMAND not in acks and time.monotonic() < deadline:
            await asyncio.sleep(0.02)
        if RELEASE_COMMAND in acks:
            break
    result = acks.get(RELEASE_COMMAND)
    if result is None:
        why = f"aircraft {aircraft_id} did not answer the release"
        raise HTTPException(status.HTTP_504_GATEWAY_TIMEOUT, why)
    if result != mavlink2.MAV_RESULT_ACCEPTED:
        results = mavlink2.enums["MAV_RESULT"]
        name = results[result].name if result in results else str(result)
        raise HTTPException(status.HTTP_409_CONFLICT, f"aircraft {aircraft_id} refused the release: {name}")
    control = link.telemetry.state.control
    return ReleaseOut.model_validate(
        {"id": aircraft_id, "result": "accepted", "control": None if control is None else control.label}
    )
