"""Per-aircraft telemetry logs (.tlog: 8-byte big-endian microsecond stamp + raw MAVLink frame).

The one tlog writer of the project: the ground station logs what it receives, the lockstep
runtime what each vehicle sends (stamped with simulated time, so a run's logs line up). Both
hand it whole frames. Signed frames are logged unsigned (signature removed, CRC redone), as the
MAVLink signing spec asks, so a log never holds material to attack the key with.

Files rotate at `max_bytes` and only `keep_files` rotated files are kept, so a long-running
swarm's logs stay under (keep_files + 1) * max_bytes per aircraft. MAVProxy, pymavlink's
mavlogdump and QGroundControl read this format.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import BinaryIO

from vehicle.mavlink.signing import strip_signature


class RotatingTlog:
    """aircraft-<id>.tlog, rotated to .1, .2, ... (.1 newest); oldest beyond the cap deleted."""

    def __init__(self, directory: Path, aircraft_id: int, max_bytes: int, keep_files: int) -> None:
        directory.mkdir(parents=True, exist_ok=True)
        self.path = directory / f"aircraft-{aircraft_id}.tlog"
        self.max_bytes = max_bytes
        self.keep_files = keep_files
        self._file: BinaryIO | None = None
        self._size = 0

    def write(self, frame: bytes, unix_s: float) -> None:
        record = struct.pack(">Q", int(unix_s * 1e6)) + strip_signature(frame)
        if self._file is None:
            self._open()
        if self._size + len(record) > self.max_bytes and self._size > 0:
            self._rotate()
        assert self._file is not None
        self._file.write(record)
        self._size += len(record)

    def flush(self) -> None:
        if self._file is not None:
            self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def files(self) -> list[Path]:
        """The current file and the rotated ones that exist, newest first."""
        candidates = [self.path] + [self._rotated(i) for i in range(1, self.keep_files + 1)]
        return [p for p in candidates if p.exists()]

    def _rotated(self, index: int) -> Path:
        return self.path.with_name(f"{self.path.name}.{index}")

    def _open(self) -> None:
        self._file = self.path.open("ab")
        self._size = self.path.stat().st_size

    def _rotate(self) -> None:
        self.close()
        self._rotated(self.keep_files).unlink(missing_ok=True)
        for index in range(self.keep_files - 1, 0, -1):
            if self._rotated(index).exists():
                self._rotated(index).rename(self._rotated(index + 1))
        self.path.rename(self._rotated(1))
        self._open()
