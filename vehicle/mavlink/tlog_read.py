"""Reading the tlogs `RotatingTlog` writes: one aircraft's files oldest first, cut to an interval.

A record is an 8-byte big-endian microsecond stamp and one MAVLink frame, with nothing between
records, so the records of an aircraft's files taken oldest first (.N ... .1, then the current
file) are one valid tlog. `walk` finds the records by checking each frame (its length, a known
message id and its CRC) rather than trusting lengths alone: a ground station killed mid-write
leaves a partial record, and the restarted one appends after it (the writer opens with "ab"),
so a partial record can sit in the middle of a file. A record that does not check is skipped a
byte at a time until the next one that does; a partial record at the end of a file (the one
being written, or a crash) is dropped, never an error. Only the ardupilotmega dialect's
messages check, which is every message the ground station logs (its parser keeps no others).

No I/O but `tlog_files` (a directory listing) and `read_interval` (reading files it is handed).
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import BinaryIO

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from vehicle.mavlink.codec import checksum
from vehicle.mavlink.framing import (
    CRC_LEN,
    HEADER_V1_LEN,
    HEADER_V2_LEN,
    SIGNATURE_LEN,
    STX_V1,
    STX_V2,
    frame_ids,
)

STAMP = struct.Struct(">Q")  # as RotatingTlog.write stamps
STAMP_LEN = STAMP.size
MAX_STAMP_S = float(2**64 // 10**6)  # the latest time a record's u64 microsecond stamp can hold
_SIGNED = mavlink2.MAVLINK_IFLAG_SIGNED
_CRC_EXTRA = {msg_id: bytes((cls.crc_extra,)) for msg_id, cls in mavlink2.mavlink_map.items()}
READ_CHUNK_BYTES = 1 << 20

Record = tuple[int, int, int]  # (stamp_us, start, end) in the buffer walked


def stamp_us(unix_s: float) -> int:
    """The stamp RotatingTlog gives a frame that arrived at `unix_s` (truncated microseconds),
    so an interval in seconds selects exactly the records stamped within it."""
    return int(unix_s * 1e6)


def tlog_files(directory: Path, aircraft_id: int) -> list[Path]:
    """`aircraft-<id>.tlog` and its rotated files, oldest first (.N highest first, .1, then the
    current one): the order their records were written in. Any rotated number counts, so files a
    run with a larger `tlog_keep_files` left are read too."""
    base = f"aircraft-{aircraft_id}.tlog"
    if not directory.is_dir():
        return []
    rotated: list[tuple[int, Path]] = []
    for path in directory.glob(f"{base}.*"):
        suffix = path.name[len(base) + 1 :]
        if suffix.isascii() and suffix.isdigit() and path.is_file():
            rotated.append((int(suffix), path))
    current = directory / base
    ordered = [path for _, path in sorted(rotated, reverse=True)]
    return ordered + ([current] if current.is_file() else [])


def _record_end(buf: bytes, pos: int, size: int) -> int:
    """The end of the whole, valid record starting at `pos` (whose frame marker is at pos + 8);
    0 when it is not one; -1 when it may be one but runs past `size`."""
    frame = pos + STAMP_LEN
    if frame + 3 > size:
        return -1
    length = buf[frame + 1]
    if buf[frame] == STX_V2:
        incompat = buf[frame + 2]
        if incompat & ~_SIGNED:
            return 0  # flags no MAVLink 2 peer may set: not a frame
        header = HEADER_V2_LEN
        end = frame + header + length + CRC_LEN + (SIGNATURE_LEN if incompat & _SIGNED else 0)
    else:
        header = HEADER_V1_LEN
        end = frame + header + length + CRC_LEN
    if end > size:
        return -1
    extra = _CRC_EXTRA.get(frame_ids(buf, frame)[0])
    if extra is None:
        return 0
    body_end = frame + header + length
    crc = buf[body_end] | buf[body_end + 1] << 8
    return end if checksum(buf[frame + 1 : body_end] + extra) == crc else 0


def _next_candidate(buf: bytes, after: int, size: int) -> int:
    """The first record start after `after` whose frame marker is where a record's would be."""
    start = after + 1 + STAMP_LEN
    found = [p for p in (buf.find(STX_V2, start, size), buf.find(STX_V1, start, size)) if p >= 0]
    return (min(found) if found else size) - STAMP_LEN


def walk(buf: bytes, final: bool) -> tuple[list[Record], int]:
    """Every whole, valid record in `buf` as (stamp_us, start, end), and the offset up to which
    `buf` is done with. Not `final`: a record that may still be completing stops the walk there
    (the caller keeps the rest for its next bytes). `final`: it is a partial record, skipped."""
    size = len(buf)
    out: list[Record] = []
    pos = 0
    while pos + STAMP_LEN < size:
        if buf[pos + STAMP_LEN] in (STX_V2, STX_V1):
            end = _record_end(buf, pos, size)
            if end > 0:
                out.append((STAMP.unpack_from(buf, pos)[0], pos, end))
                pos = end
                continue
            if end < 0 and not final:
                break
        pos = _next_candidate(buf, pos, size)
    return out, size if final else pos


class TlogCut:
    """One file's records, fed in chunks, kept when stamped within [start_us, end_us] (either
    bound None = open). `finish()` at the file's end: a partial last record is dropped there, so
    it is never joined with the next file's first bytes. `records` and `dropped_bytes` count
    what was kept and what was not a record at all."""

    def __init__(self, start_us: int | None = None, end_us: int | None = None) -> None:
        self.start_us = start_us
        self.end_us = end_us
        self.records = 0
        self.dropped_bytes = 0
        self._pending = b""

    def feed(self, chunk: bytes) -> bytes:
        buf = self._pending + chunk if self._pending else chunk
        records, done = walk(buf, final=False)
        self._pending = buf[done:]
        return self._select(buf, records, done)

    def finish(self) -> bytes:
        buf, self._pending = self._pending, b""
        records, done = walk(buf, final=True)
        return self._select(buf, records, done)

    def _select(self, buf: bytes, records: list[Record], done: int) -> bytes:
        self.dropped_bytes += done - sum(end - start for _, start, end in records)
        low, high = self.start_us, self.end_us
        spans: list[list[int]] = []
        for stamp, start, end in records:
            if (low is not None and stamp < low) or (high is not None and stamp > high):
                continue
            self.records += 1
            if spans and spans[-1][1] == start:
                spans[-1][1] = end  # contiguous: one slice for a run of kept records
            else:
                spans.append([start, end])
        view = memoryview(buf)
        return b"".join(view[start:end] for start, end in spans)


def cut(data: bytes, start_us: int | None = None, end_us: int | None = None) -> bytes:
    """The records of one file's bytes stamped within [start_us, end_us], partial ones dropped."""
    cutter = TlogCut(start_us, end_us)
    return cutter.feed(data) + cutter.finish()


def read_interval(
    sources: Iterable[tuple[BinaryIO, int]],
    start_us: int | None = None,
    end_us: int | None = None,
    chunk_bytes: int = READ_CHUNK_BYTES,
) -> Iterator[bytes]:
    """The records within [start_us, end_us] of each (open file, bytes to read) in turn (oldest
    first), in chunks of about `chunk_bytes`: one tlog. Each file is read only up to its size as
    given, so a snapshot taken at one instant stays one however the writer carries on."""
    for file, size in sources:
        cutter = TlogCut(start_us, end_us)
        left = size
        while left > 0:
            data = file.read(min(chunk_bytes, left))
            if not data:
                break
            left -= len(data)
            if out := cutter.feed(data):
                yield out
        if out := cutter.finish():
            yield out
