"""Telemetry WebSocket: every client gets the fleet frame at the configured rate, or is dropped.

One task (`broadcast_frames`, owned by the app lifespan) builds and serialises each frame
once and publishes it to the fan-out; each client's sender only forwards its queue, so a
slow reader can never slow the broadcaster or the other clients.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import time
from typing import Any

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from gcs.fanout import Subscriber
from gcs.state import GcsDep, GcsState

router = APIRouter(tags=["telemetry"])
CLOSE_TRY_AGAIN_LATER = 1013


def build_frame(gcs: GcsState, seq: int, now_s: float, unix_s: float) -> dict[str, Any]:
    """One telemetry frame: every aircraft as GET /api/aircraft shows it, plus origin and map overlay."""
    origin = gcs.fleet.origin()
    return {
        "type": "telemetry",
        "seq": seq,
        "unix_s": unix_s,
        "origin": None if origin is None else origin.model_dump(),
        "aircraft": gcs.fleet.view(now_s),
        "overlay": gcs.overlay,
    }


async def broadcast_frames(gcs: GcsState) -> None:
    """Publish a frame every 1/telemetry_rate_hz seconds, on a drift-free schedule."""
    period_s = 1.0 / gcs.settings.telemetry_rate_hz
    loop = asyncio.get_running_loop()
    next_s = loop.time()
    seq = 0
    while True:
        if gcs.fanout.subscribers:
            frame = build_frame(gcs, seq, time.monotonic(), time.time())
            gcs.fanout.publish(json.dumps(frame, separators=(",", ":")))
            seq += 1
        next_s = max(next_s + period_s, loop.time())
        await asyncio.sleep(next_s - loop.time())


async def _forward(websocket: WebSocket, subscriber: Subscriber) -> None:
    while True:
        await websocket.send_text(await subscriber.queue.get())


async def _read_until_closed(websocket: WebSocket) -> None:
    with contextlib.suppress(WebSocketDisconnect):
        while True:
            await websocket.receive_text()


@router.websocket("/api/telemetry")
async def telemetry(websocket: WebSocket, gcs: GcsDep) -> None:
    """JSON frames {type, seq, unix_s, origin, aircraft: [...], overlay}; read-only, no token needed."""
    await websocket.accept()
    subscriber = gcs.fanout.subscribe()
    sender = asyncio.create_task(_forward(websocket, subscriber))
    reader = asyncio.create_task(_read_until_closed(websocket))
    subscriber.on_drop = sender.cancel
    try:
        await asyncio.wait({sender, reader}, return_when=asyncio.FIRST_COMPLETED)
    finally:
        gcs.fanout.unsubscribe(subscriber)
        for task in (sender, reader):
            task.cancel()
        await asyncio.gather(sender, reader, return_exceptions=True)
    if subscriber.dropped:
        with contextlib.suppress(Exception):
            async with asyncio.timeout(1.0):
                await websocket.close(CLOSE_TRY_AGAIN_LATER, "too slow: fell behind the telemetry stream")
