"""MAVLink byte framing: turn an arbitrary byte stream into decoded messages, surviving garbage.

pymavlink's own parser consumes a whole frame's worth of bytes when a frame fails its CRC, so one
corrupted length byte can swallow the good frames after it. This framer does what the MAVLink C
library does instead: find a start marker, wait for the whole frame, check it, and on any failure
skip just that one start byte and search again, so the stream resynchronises on the next real frame.
Messages whose id is unknown cannot have their CRC checked and are treated the same way.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

_STX_V1 = 0xFE
_STX_V2 = 0xFD
_HEADER_V1 = 6
_HEADER_V2 = 10
_CRC_LEN = 2
_SIGNATURE_LEN = 13
_MAX_BUFFER = 4096  # a frame is at most 280 bytes; more unparsed bytes than this is junk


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
            stx = buf[pos]
            if stx != _STX_V2 and stx != _STX_V1:
                nxt_v2 = buf.find(_STX_V2, pos)
                nxt_v1 = buf.find(_STX_V1, pos)
                candidates = [p for p in (nxt_v1, nxt_v2) if p >= 0]
                if not candidates:
                    self.frames_bad += 1
                    pos = end
                    break
                self.frames_bad += 1
                pos = min(candidates)
                continue
            if end - pos < 3:
                break
            payload_len = buf[pos + 1]
            if stx == _STX_V2:
                signed = buf[pos + 2] & mavlink2.MAVLINK_IFLAG_SIGNED
                frame_len = _HEADER_V2 + payload_len + _CRC_LEN + (_SIGNATURE_LEN if signed else 0)
            else:
                frame_len = _HEADER_V1 + payload_len + _CRC_LEN
            if end - pos < frame_len:
                break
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

    def _decode(self, frame: bytearray) -> mavlink2.MAVLink_message | None:
        """Decode one candidate frame; None when it is not a valid, known, CRC-checked message."""
        if frame[0] == _STX_V2 and frame[2] & ~mavlink2.MAVLINK_IFLAG_SIGNED:
            return None  # incompatibility flags we do not understand: drop per spec
        try:
            msg = self._mav.decode(frame)
        except Exception:  # pymavlink raises MAVError, struct.error or worse on junk
            return None
        if isinstance(msg, mavlink2.MAVLink_unknown | mavlink2.MAVLink_bad_data):
            return None
        return msg
