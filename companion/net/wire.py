"""The swarm-bus frame: a fixed header, a msgpack body and an HMAC-SHA256 tag.

Layout of protocol version 4 (big-endian, 27-byte header, 32-byte tag):

    offset size  field
    0      1     version      VERSION (4); any other value is rejected unread
    1      1     kind         message type (messages.MESSAGE_TYPES)
    2      1     sender       1..250 aircraft companion (MAX_AIRCRAFT_ID), 255 ground station
    3      4     round        communication round, 0xFFFFFFFF for none (fault injection reads it)
    7      8     epoch        sender's boot epoch (ms of its clock at start), see replay.py
    15     4     counter      per-sender, per-epoch message counter, starts at 1
    19     8     sent_s       sender's clock when sealed (float64 seconds)
    27     n     body         msgpack array of the message's fields, in declaration order
    27+n   32    tag          HMAC-SHA256(key, header || body)

The tag covers every byte before it, so any altered byte anywhere fails verification.
This module is pure: bytes in, typed values or `WireError(reason)` out; no state, no clock.
"""

from __future__ import annotations

import dataclasses
import hmac
import math
import struct
from dataclasses import dataclass

import msgpack

from companion.net.messages import (
    NO_ROUND,
    Beacon,
    Message,
    MessageError,
    from_fields,
    message_round,
    to_fields,
)

VERSION = 4
HEADER = struct.Struct(">BBBIQId")
HEADER_BYTES = HEADER.size
TAG_BYTES = 32
MIN_FRAME_BYTES = HEADER_BYTES + 1 + TAG_BYTES
# One UDP datagram (IP fragments it on a 1500-byte MTU and the kernel reassembles it): a Plan
# of 250 aircraft (their round-0 poses, slots and sides) is about 16 kB.
MAX_FRAME_BYTES = 32768


class WireError(ValueError):
    """A frame that cannot be accepted; `reason` is a stable counter key (see REJECT_REASONS)."""

    def __init__(self, reason: str, detail: str = "") -> None:
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason


REJECT_REASONS = (
    "truncated",  # shorter than header + body + tag
    "oversized",  # longer than MAX_FRAME_BYTES
    "bad_version",  # unknown protocol version
    "bad_signature",  # HMAC mismatch: wrong key, forged or altered
    "malformed",  # signed but body does not decode into its message type
    "bad_sender",  # sender id 0, or aircraft_id differs from the sender
    "outside_window",  # sent_s too far from the receiver's now
    "old_epoch",  # an epoch older than one already seen from this sender
    "replayed",  # this (epoch, counter) was already accepted
    "stale_counter",  # counter too far behind the newest one to be checked
    "duplicate_id",  # UDP: our own id with another epoch (a second process with our id)
)


@dataclass(frozen=True, slots=True)
class Header:
    """The unauthenticated header fields, readable before verification (for fault decisions)."""

    version: int
    kind: int
    sender_id: int
    round: int | None
    epoch: int
    counter: int
    sent_s: float


@dataclass(frozen=True, slots=True)
class Envelope:
    """A verified, decoded message with who sent it, when, and its place in the sender's stream."""

    sender_id: int
    epoch: int
    counter: int
    sent_s: float
    message: Message


def encode(message: Message, *, key: bytes, sender_id: int, epoch: int, counter: int, sent_s: float) -> bytes:
    """Seal one message into a signed frame; ValueError if it cannot be sent as asked."""
    if not 1 <= sender_id <= 255:
        raise ValueError(f"sender_id {sender_id} outside 1..255")
    if not (0 <= epoch < 2**64 and 1 <= counter < 2**32 and math.isfinite(sent_s)):
        raise ValueError("epoch, counter or sent_s out of range")
    rnd = message_round(message)
    header = HEADER.pack(
        VERSION, message.KIND, sender_id, NO_ROUND if rnd is None else rnd, epoch, counter, sent_s
    )
    try:
        body = msgpack.packb(to_fields(message), use_bin_type=True)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ValueError(f"{type(message).__name__} body is not JSON-like: {exc}") from exc
    frame = header + body
    if len(frame) + TAG_BYTES > MAX_FRAME_BYTES:
        raise ValueError(f"{type(message).__name__} needs {len(frame) + TAG_BYTES} bytes > {MAX_FRAME_BYTES}")
    return frame + sign(key, frame)


def sign(key: bytes, data: bytes) -> bytes:
    """HMAC-SHA256 of `data` under the swarm key."""
    return hmac.digest(key, data, "sha256")  # the one-shot OpenSSL path, faster than hmac.new


def authentic(frame: bytes, key: bytes) -> bool:
    """Whether the frame's tag verifies under `key` (nothing else checked): what a transport
    asks before it spends a timer or a warning on a frame."""
    if len(frame) < MIN_FRAME_BYTES or len(frame) > MAX_FRAME_BYTES:
        return False
    return hmac.compare_digest(frame[-TAG_BYTES:], sign(key, frame[:-TAG_BYTES]))


def peek(frame: bytes) -> Header:
    """Read the header without verifying anything; WireError on size or version problems."""
    if len(frame) > MAX_FRAME_BYTES:
        raise WireError("oversized", f"{len(frame)} bytes")
    if len(frame) < 1:
        raise WireError("truncated", "empty frame")
    if frame[0] != VERSION:
        raise WireError("bad_version", f"version {frame[0]}")
    if len(frame) < MIN_FRAME_BYTES:
        raise WireError("truncated", f"{len(frame)} bytes")
    version, kind, sender, rnd, epoch, counter, sent_s = HEADER.unpack_from(frame)
    return Header(version, kind, sender, None if rnd == NO_ROUND else rnd, epoch, counter, sent_s)


_BEACON_X = [f.name for f in dataclasses.fields(Beacon)].index("x_m")


def peek_position(frame: bytes) -> tuple[float, float] | None:
    """The (x_m, y_m) a beacon frame carries, unverified, else None.

    Only for a channel model deciding range from where a beacon was sent: a forged frame is
    rejected later anyway, so trusting its position for the drop decision costs nothing.
    """
    try:
        if peek(frame).kind != Beacon.KIND:
            return None
        values = msgpack.unpackb(frame[HEADER_BYTES:-TAG_BYTES], raw=False)
        x_m, y_m = float(values[_BEACON_X]), float(values[_BEACON_X + 1])
    except Exception:  # garbage of any shape: no position
        return None
    return (x_m, y_m) if math.isfinite(x_m) and math.isfinite(y_m) else None


def decode(frame: bytes, key: bytes) -> Envelope:
    """Verify the tag and decode the body; WireError(reason) for anything not acceptable.

    Replay and time-window checks need per-sender state and a clock: see replay.ReplayGuard.
    """
    header = peek(frame)
    if not authentic(frame, key):
        raise WireError("bad_signature")
    signed = frame[:-TAG_BYTES]
    if header.sender_id == 0:
        raise WireError("bad_sender", "sender id 0")
    try:
        values = msgpack.unpackb(signed[HEADER_BYTES:], raw=False, strict_map_key=True)
        message = from_fields(header.kind, values)
    except MessageError as exc:
        raise WireError("malformed", str(exc)) from exc
    except Exception as exc:  # msgpack raises several types (ExtraData, StackError, ValueError)
        raise WireError("malformed", f"body: {type(exc).__name__}") from exc
    if message_round(message) != header.round or not math.isfinite(header.sent_s):
        raise WireError("malformed", "header round or time does not match the body")
    claimed = getattr(message, "aircraft_id", header.sender_id)
    if claimed != header.sender_id:
        raise WireError("bad_sender", f"aircraft {claimed} sent by {header.sender_id}")
    return Envelope(header.sender_id, header.epoch, header.counter, header.sent_s, message)
