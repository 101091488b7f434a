"""MAVLink bytes to pymavlink messages, several times cheaper than pymavlink's own parser.

pymavlink's `parse_buffer` walks the stream byte by byte in Python and checks each CRC in
Python: about 15 us a message here, the largest cost of the ground station (2000 messages a
second from 50 aircraft) and of the companions' telemetry in lockstep. `FrameReader.feed` finds
each frame with one header unpack, checks its CRC with pymavlink's C CRC and builds the same
message objects (fields, header, msgbuf) for messages of numbers only; messages with text or
array fields, MAVLink 1 frames and unknown ids are handed to pymavlink's own `decode`.
Bytes that are no frame (garbage, a bad CRC) are skipped one at a time, as pymavlink's robust
parsing does, and come out as one BAD_DATA message per run of them. A frame cut across two
`feed` calls waits for its end. Signatures are not checked here (the link's `LinkSigning`
verifier does that with the raw frame, `get_msgbuf()`).
"""

from __future__ import annotations

import struct
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

_V2_HEADER = struct.Struct("<BBBBBBBHB")  # magic, len, incompat, compat, seq, sys, comp, id lo16, hi8
_MAGIC_V1, _MAGIC_V2 = mavlink2.PROTOCOL_MARKER_V1, mavlink2.PROTOCOL_MARKER_V2
_SIGNED = mavlink2.MAVLINK_IFLAG_SIGNED
_SIGNATURE_BYTES = mavlink2.MAVLINK_SIGNATURE_BLOCK_LEN
_V1_OVERHEAD = 8  # magic, len, seq, sys, comp, id, crc (2)
_V2_OVERHEAD = 12  # 10 header bytes, crc (2)
_crc = mavlink2.mcrf4xx


def _plain(cls: Any) -> bool:
    """Whether a message type has only scalar number fields (the fast path builds those)."""
    return sum(cls.lengths) == len(cls.lengths) and "char" not in cls.fieldtypes


def _template(cls: Any) -> dict[str, Any]:
    """What a message object's __init__ sets besides its fields (pymavlink's own, unchanged)."""
    return {
        "_fieldnames": cls.fieldnames, "_type": cls.msgname, "_signed": False, "_link_id": None,
        "_instances": None, "_instance_field": cls.instance_field, "_instance_offset": cls.instance_offset,
    }  # fmt: skip


# message id -> (class, the attributes every instance starts with)
_PLAIN = {msg_id: (cls, _template(cls)) for msg_id, cls in mavlink2.mavlink_map.items() if _plain(cls)}


class FrameReader:
    """One link's byte stream in, its messages out (pymavlink objects, BAD_DATA for garbage)."""

    def __init__(self) -> None:
        self._buf = b""
        self._decoder = mavlink2.MAVLink(None)
        self._decoder.robust_parsing = True

    def feed(self, data: bytes) -> list[Any]:
        buf = self._buf + data if self._buf else bytes(data)
        out: list[Any] = []
        i, end, junk_from = 0, len(buf), -1
        while i < end:
            magic = buf[i]
            if magic == _MAGIC_V2:
                if end - i < _V2_OVERHEAD:
                    break
                length, incompat = buf[i + 1], buf[i + 2]
                size = length + _V2_OVERHEAD + (_SIGNATURE_BYTES if incompat & _SIGNED else 0)
                body_end = i + 10 + length
            elif magic == _MAGIC_V1:
                if end - i < _V1_OVERHEAD:
                    break
                length = buf[i + 1]
                size = length + _V1_OVERHEAD
                body_end = i + 6 + length
            else:
                if junk_from < 0:
                    junk_from = i
                i += 1
                continue
            if end - i < size:
                break  # the rest of this frame comes with the next read
            message = self._message(buf, i, size, body_end, magic)
            if message is None:  # not a frame after all: skip its magic byte
                if junk_from < 0:
                    junk_from = i
                i += 1
                continue
            if junk_from >= 0:
                out.append(mavlink2.MAVLink_bad_data(buf[junk_from:i], "not a MAVLink frame"))
                junk_from = -1
            out.append(message)
            i += size
        if junk_from >= 0:
            out.append(mavlink2.MAVLink_bad_data(buf[junk_from:i], "not a MAVLink frame"))
        self._buf = buf[i:]
        return out

    def _message(self, buf: bytes, start: int, size: int, body_end: int, magic: int) -> Any:
        """The message of the frame at `start`, or None when its CRC does not match."""
        if magic == _MAGIC_V2:
            _, length, incompat, compat, seq, system, component, low, high = _V2_HEADER.unpack_from(
                buf, start
            )
            msg_id = low | high << 16
        else:
            length, seq, system, component, msg_id = buf[start + 1 : start + 6]
            incompat = compat = 0
        cls = mavlink2.mavlink_map.get(msg_id)
        frame = buf[start : start + size]
        if cls is None:
            return mavlink2.MAVLink_unknown(msg_id, frame)
        crc = buf[body_end] | buf[body_end + 1] << 8
        if _crc(buf[start + 1 : body_end] + bytes((cls.crc_extra,)), 0xFFFF) != crc:
            return None
        plain = _PLAIN.get(msg_id) if magic == _MAGIC_V2 else None
        if plain is None:
            try:
                return self._decoder.decode(bytearray(frame))
            except mavlink2.MAVError:
                return None
        cls, template = plain
        unpacker = cls.unpacker
        wire = unpacker.unpack(buf[start + 10 : body_end].ljust(unpacker.size, b"\0")[: unpacker.size])
        message = cls.__new__(cls)  # what cls(*fields) builds, without its per-field Python
        attributes = message.__dict__
        attributes.update(template)
        attributes.update(zip(cls.ordered_fieldnames, wire, strict=True))  # the wire order
        attributes["_msgbuf"] = bytearray(frame)
        attributes["_payload"] = frame[6 : body_end - start]
        attributes["_crc"] = crc
        header = mavlink2.MAVLink_header(msg_id, incompat, compat, length, seq, system, component)
        attributes["_header"] = header
        return message
