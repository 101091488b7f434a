"""The vehicle's MAVLink 2 encoder: one sender identity, one sequence counter, bytes out.

Every outgoing message is packed here exactly once; the endpoint then hands the same bytes to each
link that should receive them (so a broadcast costs one encoding however many clients listen).
"""

from __future__ import annotations

from typing import TypeAlias

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

Message: TypeAlias = mavlink2.MAVLink_message


class Encoder:
    """Packs messages as (system_id, component_id); `mav` builds them (`mav.heartbeat_encode(...)`)."""

    def __init__(self, system_id: int, component_id: int) -> None:
        if not 1 <= system_id <= 255 or not 0 <= component_id <= 255:
            raise ValueError(f"MAVLink ids out of range: system {system_id}, component {component_id}")
        self.mav = mavlink2.MAVLink(None, system_id, component_id)
        self.system_id = system_id
        self.component_id = component_id
        self.packed = 0

    def pack(self, msg: Message) -> bytes:
        """MAVLink 2 wire bytes for `msg`, advancing the sequence number."""
        mav = self.mav
        buf = msg.pack(mav)
        mav.seq = (mav.seq + 1) & 0xFF
        self.packed += 1
        return bytes(buf)


def statustext(mav: mavlink2.MAVLink, severity: int, text: str) -> Message:
    """STATUSTEXT, truncated to the 50 bytes the message holds (ASCII; other characters replaced)."""
    return mav.statustext_encode(severity, text.encode("ascii", "replace")[:50])
