"""Telemetry logs in the .tlog format MAVProxy, MAVExplorer and pymavlink read.

A .tlog is a flat sequence of records: an 8-byte big-endian timestamp in microseconds since
the Unix epoch, then one raw MAVLink frame. Frames arrive in arbitrary chunks from a link, so
the writer splits them with its own parser before stamping; bytes that do not parse are
not logged. Timestamps are the caller's clock: simulated time in the lockstep runtime
(`epoch_unix_s` + scenario seconds), so the logs of one run line up.
"""

from __future__ import annotations

import struct
from pathlib import Path
from types import TracebackType
from typing import BinaryIO

from pymavlink.dialects.v20 import ardupilotmega as mavlink

_STAMP = struct.Struct(">Q")


def _single_frame(data: bytes) -> bool:
    """True if `data` is exactly one MAVLink 2 frame (magic, payload length, optional signature)."""
    if len(data) < 12 or data[0] != 0xFD:
        return False
    size = 12 + data[1] + (13 if data[2] & 0x01 else 0)
    return len(data) == size


class TlogWriter:
    """Appends every complete MAVLink frame of a byte stream to a .tlog file."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._file: BinaryIO = path.open("wb")
        self._parser = mavlink.MAVLink(None)
        self._parser.robust_parsing = True
        self.frames = 0

    def write(self, data: bytes, unix_time_s: float) -> None:
        if _single_frame(data):  # the endpoint hands out one frame per chunk: no parsing needed
            self._file.write(_STAMP.pack(round(unix_time_s * 1e6)))
            self._file.write(data)
            self.frames += 1
            return
        try:
            messages = self._parser.parse_buffer(data) or []
        except mavlink.MAVError:
            return
        if not messages:
            return
        stamp = _STAMP.pack(round(unix_time_s * 1e6))
        out = self._file
        for msg in messages:
            if msg.get_type() == "BAD_DATA":
                continue
            out.write(stamp)
            out.write(msg.get_msgbuf())
            self.frames += 1

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
