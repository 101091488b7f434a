"""Reading a flight's tlogs for a replay: one aircraft's records, decoded as the live ground
station decodes them, onto a replay grid.

Each record of the aircraft's files (`vehicle.mavlink.tlog_read.walk`: whole frames whose CRC
checks) within the grid's span (and `LEAD_S` before it, so the state at its first sample is
known) goes through `gcs.telemetry.AircraftTelemetry`, the live ground station's own parser and
folding of HEARTBEAT, GLOBAL_POSITION_INT, VFR_HUD, HOME_POSITION and NAMED_VALUE_INT (pymavlink
message classes), and the state it leaves is held onto every sample after it
(`station.replay.TrackBuilder`). Only those message types are decoded, only this aircraft's, and
of the frequent ones (GLOBAL_POSITION_INT and VFR_HUD, 5 to 10 a second, and HEARTBEAT) only the
newest before each sample: the state a sample shows is the same, for a fraction of the
decoding (about 6 messages a second of the 30 a vehicle sends). Every record counts for the
link's age. One pass, in the order the records were written.

A file's records are in the order they were written (one writer, appending), so the span's
first record is found by bisection over the file (a few small reads), and the reading stops
past its end: a short flight in a long log costs about its own bytes.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import BinaryIO

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from gcs.telemetry import AUTOPILOT_COMPONENT_ID, AircraftState, AircraftTelemetry, mode_name
from station.replay import Grid, Known, Track, TrackBuilder
from vehicle.mavlink.framing import frame_ids
from vehicle.mavlink.tlog_read import STAMP_LEN, walk

LEAD_S = 10.0  # records read before the span: the state at its first sample (modes are sent at 1 Hz)
AFTER_S = 30.0  # records may come a little out of order: the reading stops this far past the span
CHUNK_BYTES = 1 << 20
PROBE_BYTES = 640  # more than two whole records: a probe finds the stamp of one
_HEARTBEAT = mavlink2.MAVLINK_MSG_ID_HEARTBEAT
_GLOBAL_POSITION_INT = mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
_VFR_HUD = mavlink2.MAVLINK_MSG_ID_VFR_HUD
_HOME_POSITION = mavlink2.MAVLINK_MSG_ID_HOME_POSITION
_NAMED_VALUE_INT = mavlink2.MAVLINK_MSG_ID_NAMED_VALUE_INT
HANDLED = frozenset({_HEARTBEAT, _GLOBAL_POSITION_INT, _VFR_HUD, _HOME_POSITION, _NAMED_VALUE_INT})
LATEST_ONLY = frozenset({_GLOBAL_POSITION_INT, _VFR_HUD, _HEARTBEAT})  # the newest before a sample tells all
AUTOPILOT_ONLY = frozenset({_HEARTBEAT, _NAMED_VALUE_INT})  # the live state takes these from component 1 only
Source = tuple[BinaryIO, int]  # an open file and the bytes of it to read


def known_of(state: AircraftState) -> Known:
    """The replay's view of the live state (the fields of an aircraft row a replay shows)."""
    return Known(
        lat=state.lat,
        lon=state.lon,
        alt_msl_m=state.alt_msl_m,
        alt_m=state.alt_m,
        heading_deg=state.heading_deg,
        airspeed_mps=state.airspeed_mps,
        groundspeed_mps=state.groundspeed_mps,
        mode=None if state.mode_number is None else mode_name(state.mode_number),
        armed=state.armed,
        control=None if state.control is None else state.control.label,
        home=state.home,
    )


def _stamp_at(file: BinaryIO, offset: int, size: int) -> int | None:
    """The stamp of the first whole record at or after `offset` within a probe, or None."""
    file.seek(offset)
    buf = file.read(min(PROBE_BYTES, size - offset))
    records, _ = walk(buf, final=False)
    return records[0][0] if records else None


def first_offset(file: BinaryIO, size: int, stamp_us: int) -> int:
    """An offset at or before the first record stamped `stamp_us` or later (by bisection)."""
    low, high = 0, size
    while high - low > 4 * PROBE_BYTES:
        middle = (low + high) // 2
        found = _stamp_at(file, middle, size)
        if found is None or found >= stamp_us:
            high = middle
        else:
            low = middle
    return low


def records(source: Source, start_us: int, end_us: int) -> Iterator[tuple[int, bytes, int, int]]:
    """(stamp us, buffer, record start, record end) of the file's whole records stamped within
    [start_us, end_us], read in chunks from the span's first record; stops once records are well
    past the end (the frame is buffer[start + 8 : end])."""
    file, size = source
    offset = first_offset(file, size, start_us)
    file.seek(offset)
    left = size - offset
    pending = b""
    stop_us = end_us + int(AFTER_S * 1e6)
    while True:
        chunk = file.read(min(CHUNK_BYTES, left)) if left > 0 else b""
        left -= len(chunk)
        final = not chunk
        buf = pending + chunk if pending else chunk
        found, done = walk(buf, final=final)
        pending = buf[done:]
        for stamp, start, end in found:
            if stamp > stop_us:
                return
            if start_us <= stamp <= end_us:
                yield stamp, buf, start, end
        if final:
            return


Latest = dict[tuple[int, int], tuple[int, int, bytes]]  # (id, component) -> (place in the log, stamp, frame)


def _decode_latest(telemetry: AircraftTelemetry, latest: Latest) -> bool:
    """Fold the newest frame of each latest-only kind, in the order they were written (the
    records of one instant share a stamp); whether any was a message."""
    changed = False
    for _, stamp, frame in sorted(latest.values(), key=lambda kept: kept[0]):
        changed |= bool(telemetry.feed(frame, stamp / 1e6, stamp / 1e6))
    latest.clear()
    return changed


def read_track(sources: Sequence[Source], aircraft_id: int, grid: Grid, member: bool = True) -> Track:
    """One aircraft's track on `grid` from its tlog files (oldest first), decoded as the live
    ground station decodes its link (see the module docstring). One pass: the records between
    two samples are folded into the state before the later sample is filled; of the frequent
    kinds only the newest of them is decoded, then."""
    builder = TrackBuilder(aircraft_id, grid, member)
    telemetry = AircraftTelemetry(aircraft_id)
    start_us = int((grid.start_unix_s - LEAD_S) * 1e6)
    end_us = int(grid.end_unix_s * 1e6)
    latest: Latest = {}  # the newest of each latest-only kind since the last sample
    written = 0
    known: Known | None = None
    changed = False  # the state moved on since `known` was taken (taken only when a sample needs it)
    newest_s: float | None = None  # the newest record since the last sample
    next_s = builder.next_unix_s()
    for source in sources:
        for stamp, buf, start, end in records(source, start_us, end_us):
            unix_s = stamp / 1e6
            if unix_s > next_s:  # every sample before this record is complete
                changed |= _decode_latest(telemetry, latest)
                if newest_s is not None:
                    builder.seen(newest_s)
                if changed:
                    known, changed = known_of(telemetry.state), False
                builder.hold(known, unix_s)
                next_s = builder.next_unix_s()
            newest_s = unix_s
            f = start + STAMP_LEN
            msg_id, system, component = frame_ids(buf, f)
            if msg_id not in HANDLED or system != aircraft_id:
                continue  # changes nothing the replay shows (another system's: ignored live too)
            if component != AUTOPILOT_COMPONENT_ID and msg_id in AUTOPILOT_ONLY:
                continue
            written += 1
            if msg_id in LATEST_ONLY:
                latest[(msg_id, component)] = (written, stamp, buf[f:end])
            else:
                changed |= bool(telemetry.feed(buf[f:end], unix_s, unix_s))
    changed |= _decode_latest(telemetry, latest)
    if newest_s is not None:
        builder.seen(newest_s)
    return builder.finish(known_of(telemetry.state) if changed else known)
