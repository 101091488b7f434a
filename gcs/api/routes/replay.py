"""Replay routes: the flights that can be replayed and each one's timeline (station.replay).

Both need the bearer token: a timeline is nearly the whole flight record (every aircraft's
position, mode and control twice a second, every command's states), as the tlog downloads
are, so it is not left to whoever can reach the port. The page passes the token it has.

The timeline is built off the event loop by the app's `ReplayService` source (the ground
station's recorded flights, or the run folder `python -m gcs --replay DIR` serves) and sent
as one JSON document, gzipped when the client accepts it (browsers do): at 2 samples a
second, about 5 kB of JSON per aircraft-minute (a tenth of it gzipped, in a steady formation).
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, HTTPException, Path, Request, status
from fastapi.responses import Response
from fastapi.security import HTTPAuthorizationCredentials
from starlette.requests import HTTPConnection

from gcs.api.models import ReplayFlightOut, ReplayTimelineOut
from gcs.api.routes.common import INVALID, NOT_FOUND, UNAUTHORIZED
from gcs.auth import bearer_scheme, token_matches
from gcs.replay_sources import ReplayService

router = APIRouter(prefix="/api/replay", tags=["replay"])
FLIGHT_PATTERN = r"^(run|start-\d{1,18})$"


def get_replay(connection: HTTPConnection) -> ReplayService:
    replay: ReplayService = connection.app.state.replay
    return replay


ReplayDep = Annotated[ReplayService, Depends(get_replay)]


def require_replay_token(
    replay: ReplayDep,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer_scheme)],
) -> None:
    """The app's token as `Authorization: Bearer` (constant-time compare), else 401."""
    if credentials is None or credentials.scheme.lower() != "bearer":
        raise HTTPException(
            status.HTTP_401_UNAUTHORIZED, "missing bearer token", headers={"WWW-Authenticate": "Bearer"}
        )
    if not token_matches(credentials.credentials, replay.token):
        raise HTTPException(
            status.HTTP_401_UNAUTHORIZED, "invalid bearer token", headers={"WWW-Authenticate": "Bearer"}
        )


ReplayAuthorized = Depends(require_replay_token)
FlightId = Annotated[
    str,
    Path(
        max_length=32,
        pattern=FLIGHT_PATTERN,
        description="`run` (a served run folder) or `start-<command id>` (a scenario start)",
    ),
]


@router.get("/flights", dependencies=[ReplayAuthorized], responses=UNAUTHORIZED)
async def flights(replay: ReplayDep) -> list[ReplayFlightOut]:
    """What can be replayed: each scenario start the ground station recorded (oldest first) with
    its wall-clock span and the aircraft with telemetry in it; for a served run folder, the run."""
    return [ReplayFlightOut.model_validate(e.to_json()) for e in await replay.source.flights()]


@router.get(
    "/flights/{flight}",
    dependencies=[ReplayAuthorized],
    response_model=None,
    responses={
        200: {"model": ReplayTimelineOut, "description": "the flight's timeline (gzipped when accepted)"},
        **UNAUTHORIZED,
        **NOT_FOUND,
        **INVALID,
    },
)
async def timeline(flight: FlightId, request: Request, replay: ReplayDep) -> Response:
    """The flight's timeline: every aircraft sampled every `dt_s` (the last known value held),
    the commands' states, the overlay's changes and the figures of each sample (docs/gcs.md)."""
    blob = await replay.source.timeline(flight)
    if blob is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no flight {flight!r}")
    headers = {"Cache-Control": "no-store", "Vary": "Accept-Encoding"}
    if "gzip" in request.headers.get("accept-encoding", "").lower():
        headers["Content-Encoding"] = "gzip"
        return Response(blob.gzipped, media_type="application/json", headers=headers)
    return Response(blob.raw, media_type="application/json", headers=headers)
