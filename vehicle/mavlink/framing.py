"""MAVLink byte framing: turn an arbitrary byte stream into decoded messages, surviving garbage.

pymavlink's own parser consumes a whole frame's worth of bytes when a frame fails its CRC, so one
corrupted length byte can swallow the good frames after it. This framer does what the MAVLink C
library does instead: find a start marker, wait for the whole frame, check it, and on any failure
skip just that one start byte and search again, so the stream resynchronises on the next real frame.
Messages whose id is unknown cannot have their CRC checked and are treated the same way. A start
marker whose claimed frame runs past the bytes received so far is given up on as soon as a
complete valid frame is found after it (junk followed by a real command and then silence must not
leave the command waiting for bytes that never come).

Decoding is pymavlink's own except for MAVLink 2 messages of numbers only (all the telemetry),
which are built here: the CRC checked with `codec.checksum`, the fields unpacked once and set
on the same message class pymavlink builds, at less than half of `MAVLink.decode`'s cost.
The ground station reads 2000 messages a second from 50 aircraft, and lockstep runs every
companion's telemetry in one process.
"""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from vehicle.mavlink.codec import HEADER_V2, checksum

STX_V1 = 0xFE
STX_V2 = 0xFD
HEADER_V1_LEN = 6
HEADER_V2_LEN = 10
CRC_LEN = 2
SIGNATURE_LEN = 13
_MAX_BUFFER = 4096  # a frame is at most 280 bytes; more unparsed bytes than this is junk
_MARKERS = (STX_V2, STX_V1)


def _plain(cls: Any) -> bool:
    """Whether a message type has only scalar number fields (built here, not by pymavlink)."""
    return sum(cls.lengths) == len(cls.lengths) and "char" not in cls.fieldtypes


def _template(cls: Any) -> dict[str, Any]:
    """What a message object's __init__ sets besides its fields (pymavlink's own, unchanged)."""
    return {
        "_fieldnames": cls.fieldnames,
        "_type": cls.msgname,
        "_signed": False,
        "_link_id": None,
        "_instances": None,
        "_instance_field": cls.instance_field,
        "_instance_offset": cls.instance_offset,
    }


# message id -> (class, the attributes every instance starts with)
_PLAIN = {i: (cls, _template(cls)) for i, cls in mavlink2.mavlink_map.items() if _plain(cls)}


def _decode_plain(frame: bytearray, cls: Any, template: dict[str, Any]) -> Any:
    """The message of a MAVLink 2 frame of a numbers-only type, or None when its CRC fails:
    what pymavlink's decode gives (fields, header, msgbuf) without its per-field Python."""
    _, length, incompat, compat, seq, system, component, low, high = HEADER_V2.unpack_from(frame)
    body_end = HEADER_V2_LEN + length
    crc = frame[body_end] | frame[body_end + 1] << 8
    if checksum(bytes(frame[1:body_end]) + bytes((cls.crc_extra,))) != crc:
        return None
    unpacker = cls.unpacker
    wire = unpacker.unpack(bytes(frame[HEADER_V2_LEN:body_end]).ljust(unpacker.size, b"\0")[: unpacker.size])
    message = cls.__new__(cls)
    attributes = message.__dict__
    attributes.update(template)
    attributes.update(zip(cls.ordered_fieldnames, wire, strict=True))  # the wire order
    attributes["_msgbuf"] = frame
    attributes["_payload"] = frame[6:body_end]
    attributes["_crc"] = crc
    msg_id = low | high << 16
    attributes["_header"] = mavlink2.MAVLink_header(msg_id, incompat, compat, length, seq, system, component)
    return message


def frame_ids(buf: bytes | bytearray, pos: int) -> tuple[int, int, int]:
    """(message id, system id, component id) from the header of the frame whose marker is at
    `pos` (its whole header must be in `buf`)."""
    if buf[pos] == STX_V2:
        return buf[pos + 7] | buf[pos + 8] << 8 | buf[pos + 9] << 16, buf[pos + 5], buf[pos + 6]
    return buf[pos + 5], buf[pos + 3], buf[pos + 4]


def _next_marker(buf: bytearray, start: int, end: int) -> int:
    """Offset of the next start marker at or after `start` (`end` if there is none)."""
    found = [p for p in (buf.find(STX_V2, start, end), buf.find(STX_V1, start, end)) if p >= 0]
    return min(found) if found else end


def _frame_len(buf: bytearray, pos: int) -> int:
    """Length of the frame whose marker is at `pos`, from its header (needs 3 bytes)."""
    if buf[pos] == STX_V2:
        signed = buf[pos + 2] & mavlink2.MAVLINK_IFLAG_SIGNED
        return HEADER_V2_LEN + buf[pos + 1] + CRC_LEN + (SIGNATURE_LEN if signed else 0)
    return HEADER_V1_LEN + buf[pos + 1] + CRC_LEN


def split_frames(data: bytes) -> list[bytes]:
    """Well-formed MAVLink frames back to back (what an endpoint sends) as one frame each, e.g.
    for a tlog, whose records hold one frame; trailing bytes that are not a whole frame are kept
    as they are in the last item."""
    buf = bytearray(data)
    out, pos = [], 0
    while pos + 3 <= len(buf) and buf[pos] in _MARKERS:
        end = pos + _frame_len(buf, pos)
        out.append(bytes(buf[pos:end]))
        pos = end
    if pos < len(buf):
        out.append(bytes(buf[pos:]))
    return out


class FrameParser:
    """One link's receive side: `feed(bytes)` returns the valid messages found so far."""

    def __init__(self, system_id: int, component_id: int) -> None:
        self._mav = mavlink2.MAVLink(None, system_id, component_id)
        self._buf = bytearray()
        self.frames_ok = 0
        self.frames_bad = 0

    def feed(self, data: bytes) -> list[mavlink2.MAVLink_message]:
        """Append received bytes and decode every complete, valid frame in the buffer."""
        buf = self._buf
        buf.extend(data)
        out: list[mavlink2.MAVLink_message] = []
        pos = 0
        end = len(buf)
        while pos < end:
            if buf[pos] not in _MARKERS:
                self.frames_bad += 1
                pos = _next_marker(buf, pos, end)
                continue
            if end - pos < 3:
                break
            frame_len = _frame_len(buf, pos)
            if end - pos < frame_len:
                resync = self._later_frame(buf, pos + 1, end)
                if resync < 0:
                    break  # most likely a real frame still arriving: wait for the rest
                self.frames_bad += 1
                pos = resync  # a complete valid frame starts inside: the "frame" at pos was junk
                continue
            msg = self._decode(buf[pos : pos + frame_len])
            if msg is None:
                self.frames_bad += 1
                pos += 1  # resynchronise: the marker was not the start of a real frame
                continue
            out.append(msg)
            self.frames_ok += 1
            pos += frame_len
        del buf[:pos]
        if len(buf) > _MAX_BUFFER:
            self.frames_bad += 1
            del buf[: len(buf) - _MAX_BUFFER]
        return out

    def _later_frame(self, buf: bytearray, start: int, end: int) -> int:
        """Offset of the first complete, valid frame starting in buf[start:end], or -1."""
        pos = _next_marker(buf, start, end)
        while pos < end - 2:
            frame_len = _frame_len(buf, pos)
            if pos + frame_len <= end and self._decode(buf[pos : pos + frame_len]) is not None:
                return pos
            pos = _next_marker(buf, pos + 1, end)
        return -1

    def _decode(self, frame: bytearray) -> mavlink2.MAVLink_message | None:
        """Decode one candidate frame; None when it is not a valid, known, CRC-checked message."""
        if frame[0] == STX_V2:
            if frame[2] & ~mavlink2.MAVLINK_IFLAG_SIGNED:
                return None  # incompatibility flags we do not understand: drop per spec
            plain = _PLAIN.get(frame[7] | frame[8] << 8 | frame[9] << 16)
            if plain is not None:
                return _decode_plain(frame, *plain)
        try:
            msg = self._mav.decode(frame)
        except Exception:  # pymavlink raises MAVError, struct.error or worse on junk
            return None
        if isinstance(msg, mavlink2.MAVLink_unknown | mavlink2.MAVLink_bad_data):
            return None
        return msg
