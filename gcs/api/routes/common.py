"""Shared route helpers: the documented error responses and handing a command to the sink."""

from __future__ import annotations

from typing import Any

from fastapi.concurrency import run_in_threadpool

from companion.net.commands import CommandSpec
from gcs.api.models import ErrorOut, ValidationErrorsOut
from gcs.sink import OutboundCommand, SinkError
from gcs.state import GcsState
from gcs.store import CommandRecord

UNAUTHORIZED: dict[int | str, dict[str, Any]] = {
    401: {"model": ErrorOut, "description": "missing or bad token"}
}
TOO_LARGE: dict[int | str, dict[str, Any]] = {413: {"model": ErrorOut, "description": "body too large"}}
UNPARSEABLE: dict[int | str, dict[str, Any]] = {
    400: {"model": ErrorOut, "description": "the body is not decodable JSON"}
}
INVALID: dict[int | str, dict[str, Any]] = {
    422: {"model": ValidationErrorsOut, "description": "invalid input; loc names the field"}
}
NOT_FOUND: dict[int | str, dict[str, Any]] = {404: {"model": ErrorOut, "description": "no such id"}}


async def submit_command(
    gcs: GcsState,
    kind: str,
    spec: CommandSpec | None,
    body: dict[str, Any],
    scenario_id: str | None = None,
) -> CommandRecord:
    """Store the command (`pending`) with `kind` and `body` as the client sees them, hand the typed
    `spec` to the sink: `sent` if it took it, `failed` if it cannot."""
    record = await run_in_threadpool(gcs.store.add_command, kind, body, scenario_id)
    gcs.commands_accepted[kind] += 1
    try:
        delivered = await gcs.sink.submit(OutboundCommand(record.id, spec, gcs.setup))
    except SinkError as exc:
        updated = await run_in_threadpool(
            gcs.store.update_command, record.id, "failed", None, {"error": str(exc)}
        )
    else:
        updated = await run_in_threadpool(gcs.store.update_command, record.id, "sent") if delivered else None
    return updated or record
