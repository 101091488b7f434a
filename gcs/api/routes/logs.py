"""Log downloads: each aircraft's tlog, or every aircraft's in one zip, optionally cut to an interval.

The tlogs are the whole flight record, so unlike the other reads these routes need the bearer
token. A download is a snapshot: the route flushes the aircraft's tlog and opens its files with
their sizes on the event loop, where the MAVLink links write and rotate them, so no rotation
can fall between listing and opening; the reading, cutting (`vehicle.mavlink.tlog_read`) and
zipping then run in worker threads as the response streams, never on the event loop.
"""

from __future__ import annotations

import logging
import os
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, BinaryIO
from urllib.parse import urlencode

from fastapi import APIRouter, Depends, HTTPException, Query, status
from fastapi.exceptions import RequestValidationError
from fastapi.responses import StreamingResponse

from companion.net.kinds import TERMINAL_STATES
from gcs.api.models import ErrorOut, IntervalOut
from gcs.api.routes.aircraft import AircraftId
from gcs.api.routes.common import INVALID, UNAUTHORIZED
from gcs.auth import Authorized
from gcs.settings import GcsSettings
from gcs.state import GcsDep, GcsState
from gcs.store import CommandRecord
from vehicle.mavlink.tlog_read import MAX_STAMP_S, read_interval, stamp_us, tlog_files

log = logging.getLogger(__name__)
router = APIRouter(tags=["logs"])
TLOG_DIR = "tlogs"  # under data_dir, where the app's RotatingTlogs write
ZIP_COMPRESS_LEVEL = 1  # deflate's fastest: the stream goes out at its pace, and tlogs still shrink ~3x
Snapshot = list[tuple[BinaryIO, int]]  # open files, oldest first, with the bytes to read of each


class TlogResponse(StreamingResponse):
    media_type = "application/octet-stream"


class ZipResponse(StreamingResponse):
    media_type = "application/zip"


def _binary(media_type: str, description: str) -> dict[int | str, dict[str, Any]]:
    return {
        200: {
            "description": description,
            "content": {media_type: {"schema": {"type": "string", "format": "binary"}}},
        }
    }


def _not_found(description: str) -> dict[int | str, dict[str, Any]]:
    return {404: {"model": ErrorOut, "description": description}}


StartS = Annotated[
    float | None,
    Query(
        ge=0,
        le=MAX_STAMP_S,
        allow_inf_nan=False,
        description="Unix s: only records stamped at or after it",
    ),
]
EndS = Annotated[
    float | None,
    Query(
        ge=0,
        le=MAX_STAMP_S,
        allow_inf_nan=False,
        description="Unix s: only records stamped at or before it (not before start_s)",
    ),
]


@dataclass(frozen=True, slots=True)
class Interval:
    """A download's [start_s, end_s] (Unix s; None = open), as the tlog's microsecond stamps."""

    start_s: float | None = None
    end_s: float | None = None

    def stamps_us(self) -> tuple[int | None, int | None]:
        return (
            None if self.start_s is None else stamp_us(self.start_s),
            None if self.end_s is None else stamp_us(self.end_s),
        )


def interval_query(start_s: StartS = None, end_s: EndS = None) -> Interval:
    """The query's interval; an end before the start is a 422 naming `end_s`, as any bad value."""
    if start_s is not None and end_s is not None and end_s < start_s:
        raise RequestValidationError(
            [
                {
                    "type": "value_error",
                    "loc": ("query", "end_s"),
                    "msg": "end_s is before start_s",
                    "input": end_s,
                    "ctx": {"start_s": start_s},
                }
            ]
        )
    return Interval(start_s, end_s)


IntervalDep = Annotated[Interval, Depends(interval_query)]


def tlog_dir(settings: GcsSettings) -> Path:
    return settings.data_dir / TLOG_DIR


def snapshot(gcs: GcsState, aircraft_id: int) -> Snapshot:
    """Flush the aircraft's tlog and open its files as they are now (see the module docstring:
    call it on the event loop, with no await between the flush and the last open)."""
    link = gcs.links.get(aircraft_id)
    if link is not None and link.tlog is not None:
        try:
            link.tlog.flush()
        except OSError as exc:  # what is on disk is still a log; the writer will report its own error
            log.warning("aircraft %d tlog flush failed: %s", aircraft_id, exc)
    opened: Snapshot = []
    try:
        for path in tlog_files(tlog_dir(gcs.settings), aircraft_id):
            try:
                file = path.open("rb")
            except FileNotFoundError:  # removed by something other than our writer
                continue
            opened.append((file, os.fstat(file.fileno()).st_size))
    except BaseException:
        close(opened)
        raise
    return opened


def close(opened: Snapshot) -> None:
    for file, _ in opened:
        file.close()


def tlog_chunks(opened: Snapshot, interval: Interval) -> Iterator[bytes]:
    """The snapshot's records within the interval, one tlog; the files are closed at the end
    (or when the client goes away and the generator is dropped)."""
    try:
        yield from read_interval(opened, *interval.stamps_us())
    finally:
        close(opened)


class _ZipSink:
    """What zipfile writes into: the bytes are taken out after each write, so the zip streams."""

    def __init__(self) -> None:
        self.parts: list[bytes] = []

    def write(self, data: bytes, /) -> int:
        self.parts.append(bytes(data))
        return len(data)

    def flush(self) -> None:
        pass

    def close(self) -> None:
        pass

    def drain(self) -> bytes:
        data, self.parts = b"".join(self.parts), []
        return data


def zip_chunks(members: list[tuple[str, Snapshot]], interval: Interval) -> Iterator[bytes]:
    """A zip of one tlog member per (name, snapshot), streamed (data descriptors, no seeking);
    every snapshot's files are closed at the end."""
    sink = _ZipSink()
    try:
        with zipfile.ZipFile(
            sink, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=ZIP_COMPRESS_LEVEL
        ) as archive:
            for name, opened in members:
                bound = sum(size for _, size in opened)
                with archive.open(name, "w", force_zip64=bound > zipfile.ZIP64_LIMIT) as member:
                    for chunk in read_interval(opened, *interval.stamps_us()):
                        member.write(chunk)
                        if data := sink.drain():
                            yield data
                close(opened)
        yield sink.drain()
    finally:
        for _, opened in members:
            close(opened)


def _download_headers(filename: str) -> dict[str, str]:
    """Saved under its name; never cached (the flight record, fetched with the token)."""
    return {"Content-Disposition": f'attachment; filename="{filename}"', "Cache-Control": "no-store"}


@router.get(
    "/api/aircraft/{aircraft_id:int}/tlog",
    dependencies=[Authorized],
    response_class=StreamingResponse,  # no media type of its own: the errors stay JSON in the schema
    responses={
        **_binary("application/octet-stream", "the aircraft's tlog, oldest record first"),
        **UNAUTHORIZED,
        **_not_found("the aircraft is not configured, or has no tlog yet"),
        **INVALID,
    },
)
async def aircraft_tlog(aircraft_id: AircraftId, interval: IntervalDep, gcs: GcsDep) -> TlogResponse:
    """One aircraft's tlog: its rotated files oldest first, then the current one, as one tlog
    (MAVProxy, mavlogdump and QGroundControl read it), cut to [start_s, end_s] when given."""
    if aircraft_id not in gcs.fleet.aircraft:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"aircraft {aircraft_id} is not configured")
    opened = snapshot(gcs, aircraft_id)
    if not opened:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"aircraft {aircraft_id} has no tlog yet")
    return TlogResponse(
        tlog_chunks(opened, interval), headers=_download_headers(f"aircraft-{aircraft_id}.tlog")
    )


@router.get(
    "/api/tlogs.zip",
    dependencies=[Authorized],
    response_class=StreamingResponse,
    responses={
        **_binary("application/zip", "one member aircraft-<id>.tlog per aircraft with a tlog"),
        **UNAUTHORIZED,
        **_not_found("no aircraft has a tlog yet"),
        **INVALID,
    },
)
async def all_tlogs(interval: IntervalDep, gcs: GcsDep) -> ZipResponse:
    """Every aircraft's tlog in one zip (each as GET /api/aircraft/{id}/tlog gives it, same
    interval); aircraft that have no tlog yet have no member."""
    members: list[tuple[str, Snapshot]] = []
    try:
        for aircraft_id in gcs.fleet.aircraft:
            opened = snapshot(gcs, aircraft_id)
            if opened:
                members.append((f"aircraft-{aircraft_id}.tlog", opened))
    except BaseException:
        for _, opened in members:
            close(opened)
        raise
    if not members:
        raise HTTPException(status.HTTP_404_NOT_FOUND, "no aircraft has a tlog yet")
    return ZipResponse(zip_chunks(members, interval), headers=_download_headers("tlogs.zip"))


def command_logs(record: CommandRecord, member_ids: list[int]) -> tuple[IntervalOut, dict[str, str]]:
    """A command's interval as the store knows it (stored, then final: its last update) and the
    path of each member's tlog over it (open-ended while the command is not final)."""
    start_s = record.created_unix_s
    # never before the start (a wall clock stepped back in between), so the link is never a 422
    end_s = max(record.updated_unix_s, start_s) if record.status in TERMINAL_STATES else None
    interval = IntervalOut(start_s=start_s, end_s=end_s)
    query = {"start_s": repr(start_s)}
    if end_s is not None:
        query["end_s"] = repr(end_s)
    encoded = urlencode(query)
    return interval, {str(i): f"/api/aircraft/{i}/tlog?{encoded}" for i in sorted(member_ids)}
