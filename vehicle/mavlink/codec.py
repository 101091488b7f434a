"""The vehicle's MAVLink 2 encoder: one sender identity, one sequence counter, bytes out.

Every outgoing message is packed here exactly once; the endpoint then hands the same bytes to each
link that should receive them (so a broadcast costs one encoding however many clients listen).

Two ways in: `pack(msg)` packs any pymavlink message object; `pack_fields(layout, values)` packs
a message straight from its field values (declaration order), skipping the pymavlink message
object. Telemetry uses the second: it is several times cheaper per message and byte-identical
(tests compare both). `Layout` reads the wire order, struct and CRC extra from the pymavlink
class, so the dialect stays the single definition of the format.
"""

from __future__ import annotations

import operator
import struct
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, TypeAlias

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

if TYPE_CHECKING:
    from vehicle.mavlink.signing import Signer

Message: TypeAlias = mavlink2.MAVLink_message
HEADER_V2 = struct.Struct("<BBBBBBBHB")  # magic, len, incompat, compat, seq, sys, comp, msgid lo16, hi8
_CRC = struct.Struct("<H")
_crc16: Callable[[bytes, int], int] | None = getattr(mavlink2, "mcrf4xx", None)


def checksum(data: bytes) -> int:
    """MAVLink's CRC-16/MCRF4XX of `data` (header after the magic byte, payload, CRC extra)."""
    if _crc16 is not None:
        return _crc16(data, 0xFFFF)
    return int(mavlink2.x25crc(data).crc)


class Layout:
    """Wire layout of one fixed-size message type (no array fields), taken from pymavlink."""

    __slots__ = ("crc_extra", "msg_id", "name", "reorder", "struct")

    def __init__(self, cls: type[Message]) -> None:
        if any(n > 1 for n in cls.lengths):
            raise ValueError(f"{cls.msgname} has array fields; pack it with Encoder.pack")
        wire_from_decl = [0] * len(cls.orders)
        for decl_index, wire_index in enumerate(cls.orders):
            wire_from_decl[wire_index] = decl_index
        self.reorder: Callable[[Sequence[Any]], tuple[Any, ...]] = operator.itemgetter(*wire_from_decl)
        self.struct = cls.unpacker
        self.crc_extra = bytes([cls.crc_extra])
        self.msg_id = cls.id
        self.name = cls.msgname


class Encoder:
    """Packs messages as (system_id, component_id); `mav` builds them (`mav.heartbeat_encode(...)`)."""

    def __init__(self, system_id: int, component_id: int, signer: Signer | None = None) -> None:
        if not 1 <= system_id <= 255 or not 0 <= component_id <= 255:
            raise ValueError(f"MAVLink ids out of range: system {system_id}, component {component_id}")
        self.mav = mavlink2.MAVLink(None, system_id, component_id)
        self.system_id = system_id
        self.component_id = component_id
        self.signer = signer
        self._incompat = 0 if signer is None else mavlink2.MAVLINK_IFLAG_SIGNED
        self.packed = 0

    def pack(self, msg: Message) -> bytes:
        """MAVLink 2 wire bytes for `msg`, advancing the sequence number."""
        mav = self.mav
        buf = msg.pack(mav)
        mav.seq = (mav.seq + 1) & 0xFF
        self.packed += 1
        return bytes(buf) if self.signer is None else self.signer.sign_frame(buf)

    def pack_fields(self, layout: Layout, values: Sequence[Any]) -> bytes:
        """MAVLink 2 wire bytes from field values in declaration order (same bytes as `pack`)."""
        payload = layout.struct.pack(*layout.reorder(values)).rstrip(b"\x00") or b"\x00"
        mav = self.mav
        seq = mav.seq
        mav.seq = (seq + 1) & 0xFF
        self.packed += 1
        msg_id = layout.msg_id
        header = HEADER_V2.pack(
            0xFD,
            len(payload),
            self._incompat,
            0,
            seq,
            self.system_id,
            self.component_id,
            msg_id & 0xFFFF,
            msg_id >> 16,
        )
        body = header[1:] + payload
        frame = header[:1] + body + _CRC.pack(checksum(body + layout.crc_extra))
        return frame if self.signer is None else self.signer.append_signature(frame)


def statustext(mav: mavlink2.MAVLink, severity: int, text: str) -> Message:
    """STATUSTEXT, truncated to the 50 bytes the message holds (ASCII; other characters replaced)."""
    return mav.statustext_encode(severity, text.encode("ascii", "replace")[:50])
