"""Liveness and metrics: /healthz (JSON) and /metrics (Prometheus text)."""

from __future__ import annotations

import time

from fastapi import APIRouter
from fastapi.responses import PlainTextResponse

from gcs import metrics
from gcs.api.models import HealthOut, OriginOut
from gcs.state import GcsDep

router = APIRouter(tags=["health"])


@router.get("/healthz")
async def healthz(gcs: GcsDep) -> HealthOut:
    origin = gcs.fleet.origin()
    return HealthOut(
        status="ok",
        uptime_s=time.monotonic() - gcs.started_monotonic_s,
        aircraft=len(gcs.fleet.aircraft),
        links_up=sum(t.link.connected for t in gcs.fleet.aircraft.values()),
        ws_clients=len(gcs.fanout.subscribers),
        sink=getattr(gcs.sink, "name", type(gcs.sink).__name__),
        origin=None if origin is None else OriginOut(**origin.model_dump()),
        task_restarts=dict(gcs.task_restarts),
    )


@router.get(
    "/metrics",
    response_class=PlainTextResponse,
    responses={200: {"content": {"text/plain": {"schema": {"type": "string"}}}}},
)
async def prometheus(gcs: GcsDep) -> PlainTextResponse:
    return PlainTextResponse(metrics.render(gcs), media_type="text/plain; version=0.0.4")
