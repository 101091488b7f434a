"""Aircraft resource: the latest MAVLink state of every aircraft the ground station listens to."""

from __future__ import annotations

import time
from typing import Annotated

from fastapi import APIRouter, HTTPException, Path, status

from gcs.api.models import AircraftOut
from gcs.api.routes.common import NOT_FOUND
from gcs.state import GcsDep
from vehicle.ports import MAX_AIRCRAFT_ID

router = APIRouter(prefix="/api/aircraft", tags=["aircraft"])


@router.get("")
async def list_aircraft(gcs: GcsDep) -> list[AircraftOut]:
    return [AircraftOut.model_validate(a) for a in gcs.fleet.view(time.monotonic())]


@router.get("/{aircraft_id:int}", responses=NOT_FOUND)
async def get_aircraft(
    aircraft_id: Annotated[int, Path(ge=1, le=MAX_AIRCRAFT_ID)], gcs: GcsDep
) -> AircraftOut:
    view = gcs.fleet.view_one(aircraft_id, time.monotonic())
    if view is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"aircraft {aircraft_id} is not configured")
    return AircraftOut.model_validate(view)
