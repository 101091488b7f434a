"""Telemetry WebSocket: every client gets the fleet frame when telemetry arrives, or is dropped.

One task (`broadcast_frames`, owned by the app lifespan) builds and serialises each frame
once and publishes it to the fan-out; each client's sender only forwards its queue, so a
slow reader can never slow the broadcaster or the other clients.

The frame's `commands` are the newest `RECENT_COMMANDS` as the store holds them (the one
place that has every command: REST and timeline commands, `start` commands, earlier runs),
read off the event loop at most every `COMMANDS_REFRESH_S` and only while a client listens,
so the store is not queried per frame whatever the rate.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import sqlite3
import time
from collections.abc import Callable, Sequence
from typing import Any
from urllib.parse import urlsplit

from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from fastapi.concurrency import run_in_threadpool

from gcs.auth import token_matches
from gcs.fanout import Subscriber
from gcs.state import GcsDep, GcsState
from gcs.store import CommandRecord, Store

log = logging.getLogger(__name__)
router = APIRouter(tags=["telemetry"])
CLOSE_TRY_AGAIN_LATER = 1013
CLOSE_POLICY_VIOLATION = 1008
RECENT_COMMANDS = 20  # command rows in a frame, newest first
COMMANDS_REFRESH_S = 0.5  # the rows are read from the store at most this often (event-loop seconds)
IDLE_FRAME_S = 1.0  # with no telemetry arriving, a frame still goes out this often


def command_row(record: CommandRecord) -> dict[str, Any]:
    """A frame's row for one command: GET /api/commands without body, times and the other metrics."""
    panel = record.panel(record.updated_unix_s).to_json()
    del panel["t_s"]
    return {"id": record.id, "kind": record.kind, **panel, "scenario_id": record.scenario_id}


def recent_commands(store: Store, limit: int = RECENT_COMMANDS) -> list[dict[str, Any]]:
    """The newest `limit` commands as frame rows, newest first (blocking: call it off the loop)."""
    return [command_row(r) for r in store.list_commands(limit)]


def strict_json(value: Any) -> str:
    """JSON as browsers parse it: a non-finite number (which `JSON.parse` refuses) becomes null."""
    try:
        return json.dumps(value, separators=(",", ":"), allow_nan=False)
    except ValueError:
        return json.dumps(_finite(value), separators=(",", ":"), allow_nan=False)


def _finite(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def build_frame(
    gcs: GcsState,
    seq: int,
    now_s: float,
    unix_s: float,
    commands: Sequence[dict[str, Any]] = (),
    swarm_s: float | None = None,
) -> dict[str, Any]:
    """One telemetry frame: every aircraft as GET /api/aircraft shows it, origin, map overlay,
    the recent command rows (`recent_commands`) and the runner's latest figures (the plots');
    `swarm_s`, the swarm clock, puts the rows' planned arrivals in time."""
    origin = gcs.fleet.origin()
    return {
        "type": "telemetry",
        "seq": seq,
        "unix_s": unix_s,
        "swarm_s": swarm_s,
        "origin": None if origin is None else origin.model_dump(),
        "aircraft": gcs.fleet.view(now_s),
        "overlay": gcs.overlay,
        "commands": list(commands),
        "figures": gcs.figures.report(),
    }


async def broadcast_frames(gcs: GcsState, swarm_clock: Callable[[], float] | None = None) -> None:
    """Publish a frame as soon as new telemetry has arrived, but at most telemetry_rate_hz frames a
    second (what arrives meanwhile shares the next frame), and at least every IDLE_FRAME_S so
    ages and link health move on a silent link; the command rows are re-read every
    COMMANDS_REFRESH_S. Pushing on arrival keeps the wait for a frame under one period instead
    of adding a whole tick to the age of what arrived."""
    min_gap_s = 1.0 / gcs.settings.telemetry_rate_hz
    loop = asyncio.get_running_loop()
    last_s = -math.inf
    seq = 0
    commands: list[dict[str, Any]] = []
    commands_read_s = -math.inf
    while True:
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout_at(max(loop.time(), last_s + IDLE_FRAME_S)):
                await gcs.telemetry_arrived.wait()
        if (wait_s := last_s + min_gap_s - loop.time()) > 0:
            await asyncio.sleep(wait_s)
        gcs.telemetry_arrived.clear()
        last_s = loop.time()
        if not gcs.fanout.subscribers:
            continue
        if last_s >= commands_read_s + COMMANDS_REFRESH_S:
            commands_read_s = last_s
            try:
                commands = await run_in_threadpool(recent_commands, gcs.store)
            except sqlite3.Error:  # the frames go on with the rows read last
                log.exception("reading the recent commands for the telemetry frame failed")
        swarm_s = None if swarm_clock is None else swarm_clock()
        frame = build_frame(gcs, seq, time.monotonic(), time.time(), commands, swarm_s)
        gcs.fanout.publish(strict_json(frame))
        seq += 1


async def _forward(websocket: WebSocket, subscriber: Subscriber) -> None:
    while True:
        await websocket.send_text(await subscriber.queue.get())


async def _read_until_closed(websocket: WebSocket) -> None:
    with contextlib.suppress(WebSocketDisconnect):
        while True:
            await websocket.receive_text()


def refusal(websocket: WebSocket, token: str) -> str | None:
    """Why a WebSocket handshake is refused, or None: the token must come as `?token=` (a
    browser cannot set headers on a WebSocket), and a browser's Origin must be this server's
    own, so no other web page can read the telemetry through a visitor's browser."""
    presented = websocket.query_params.get("token")
    if presented is None or not token_matches(presented, token):
        return "missing or invalid token (?token=)"
    origin = websocket.headers.get("origin")
    if origin is not None and urlsplit(origin).netloc != websocket.headers.get("host"):
        return f"foreign origin {origin[:100]}"
    return None


@router.websocket("/api/telemetry")
async def telemetry(websocket: WebSocket, gcs: GcsDep) -> None:
    """JSON frames {type, seq, unix_s, swarm_s, origin, aircraft: [...], overlay, commands: [...],
    figures}; read-only; needs `?token=` and, from a browser, this server's own Origin (else
    closed before it opens)."""
    why = refusal(websocket, gcs.token)
    if why is not None:
        gcs.ws_refused += 1
        await websocket.close(code=CLOSE_POLICY_VIOLATION, reason=why)
        return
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
