"""MAVLink 2 message signing, sans I/O: the key, our timestamp, signing frames, checking frames.

A signed frame has incompatibility flag 0x01 set (before its CRC is computed) and 13 more bytes:
the sender's link id, a 48-bit timestamp in 10 µs units since 2015-01-01 UTC, and the first 6
bytes of SHA-256(key + frame up to and including the timestamp). The key is the SHA-256 of a
passphrase, as MAVProxy (`signing key PASSPHRASE`) and QGroundControl derive it, so a console
given the same passphrase talks to us.

Nothing here reads a clock: the owner of a `SigningClock` advances it with the Unix time (the
wall clock live, epoch + simulated time in lockstep). A `Verifier` checks the signature before it
touches any per-stream state, so a forged frame can neither be accepted nor move a stream's
timestamp (which would lock the real sender out).
"""

from __future__ import annotations

import enum
import hashlib
import hmac
import struct
from dataclasses import dataclass, field
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from vehicle.mavlink.codec import checksum

MAVLINK_EPOCH_UNIX_S = 1_420_070_400  # 2015-01-01T00:00:00Z
TICKS_PER_S = 100_000  # timestamp unit: 10 µs
NEW_STREAM_WINDOW = 60 * TICKS_PER_S  # a stream first heard may be at most one minute behind us
FUTURE_WINDOW = 60 * TICKS_PER_S  # and no frame more than a minute ahead of our own time source
SIGNATURE_LEN = 13
IFLAG_SIGNED = mavlink2.MAVLINK_IFLAG_SIGNED
TIMESTAMP_MAX = (1 << 48) - 1
# Unsigned messages a signing autopilot still accepts: ArduPilot's list (telemetry radios
# inject these and cannot sign).
UNSIGNED_EXEMPT = frozenset({mavlink2.MAVLINK_MSG_ID_RADIO_STATUS, mavlink2.MAVLINK_MSG_ID_RADIO})
_V2_HEADER = 10
_SIG_PREFIX = struct.Struct("<BIH")  # link id, timestamp low 32 bits, high 16 bits


class SigningKeyError(ValueError):
    """The signing key file is unusable; the message is one line naming the file."""


class SigningMode(enum.Enum):
    REQUIRED = "required"  # unsigned frames are dropped (except UNSIGNED_EXEMPT)
    ACCEPT_UNSIGNED = "accept-unsigned"  # unsigned frames are served; signed ones must verify


def key_from_passphrase(passphrase: str) -> bytes:
    """The 32-byte secret for a passphrase: SHA-256 of its ASCII bytes (MAVProxy, QGC)."""
    return hashlib.sha256(passphrase.encode("ascii")).digest()


def read_passphrase(path: Path) -> str:
    """The passphrase in a key file: its one line, stripped. ASCII without spaces, because that
    is what `signing key PASSPHRASE` in MAVProxy can be given."""
    try:
        text = path.read_text(encoding="ascii")
    except FileNotFoundError:
        raise SigningKeyError(f"signing key file {path} does not exist") from None
    except UnicodeDecodeError:
        raise SigningKeyError(f"signing key file {path} is not ASCII text") from None
    except OSError as exc:
        raise SigningKeyError(f"cannot read signing key file {path}: {exc.strerror or exc}") from None
    lines = text.strip().splitlines()
    if not lines:
        raise SigningKeyError(f"signing key file {path} is empty")
    passphrase = lines[0].strip()
    if len(lines) > 1 or any(c.isspace() or not c.isprintable() for c in passphrase):
        raise SigningKeyError(f"signing key file {path}: expected one passphrase without spaces")
    return passphrase


def read_key_file(path: Path) -> bytes:
    """The secret key for the passphrase in `path`; SigningKeyError (one line) if unusable."""
    return key_from_passphrase(read_passphrase(path))


def ticks(unix_s: float) -> int:
    """A Unix time as a signing timestamp (10 µs units since 2015), clamped to 48 bits."""
    return min(max(int((unix_s - MAVLINK_EPOCH_UNIX_S) * TICKS_PER_S), 0), TIMESTAMP_MAX)


class SigningClock:
    """Our timestamp: never behind the latest time given, one tick more for every frame signed,
    raised to any newer timestamp a correctly signed frame carries (spec), never lowered.
    `source` is the latest time given itself: a frame stamped more than `FUTURE_WINDOW` ahead
    of it is refused, so one frame stamped near 2^48 cannot push our timestamp to its end."""

    __slots__ = ("source", "timestamp")

    def __init__(self, unix_s: float) -> None:
        self.source = self.timestamp = ticks(unix_s)

    def advance(self, unix_s: float) -> None:
        now = ticks(unix_s)
        self.source = max(self.source, now)
        if now > self.timestamp:
            self.timestamp = now

    def observe(self, timestamp: int) -> None:
        if timestamp > self.timestamp:
            self.timestamp = timestamp

    def take(self) -> int:
        self.timestamp = min(self.timestamp + 1, TIMESTAMP_MAX)
        return self.timestamp


class Signer:
    """Signs our outgoing frames with one key, link id and clock."""

    __slots__ = ("_keyed", "clock", "link_id")

    def __init__(self, key: bytes, clock: SigningClock, link_id: int = 0) -> None:
        if len(key) != 32 or not 0 <= link_id <= 255:
            raise ValueError("a signing key is 32 bytes and a link id 0..255")
        self._keyed = hashlib.sha256(key)
        self.clock = clock
        self.link_id = link_id

    def append_signature(self, frame: bytes) -> bytes:
        """`frame` (flag 0x01 already set, CRC computed over it) with its 13 signature bytes."""
        ts = self.clock.take()
        signed = frame + _SIG_PREFIX.pack(self.link_id, ts & 0xFFFFFFFF, ts >> 32)
        h = self._keyed.copy()
        h.update(signed)
        return signed + h.digest()[:6]

    def sign_frame(self, frame: bytes | bytearray) -> bytes:
        """Any unsigned MAVLink 2 frame of a known message, signed (flag set, CRC redone)."""
        if frame[0] != 0xFD or frame[2] & IFLAG_SIGNED:
            return bytes(frame)  # MAVLink 1 cannot be signed; an already signed frame stays as it is
        msg_id = frame[7] | frame[8] << 8 | frame[9] << 16
        flagged = bytearray(frame[:-2])
        flagged[2] |= IFLAG_SIGNED
        crc = checksum(bytes(flagged[1:]) + bytes([mavlink2.mavlink_map[msg_id].crc_extra]))
        return self.append_signature(bytes(flagged) + crc.to_bytes(2, "little"))


def strip_signature(frame: bytes | bytearray) -> bytes:
    """The same message unsigned (flag cleared, signature removed, CRC redone): what goes into a
    tlog, so logs never hold signatures to attack the key with (spec, Logging)."""
    if len(frame) < _V2_HEADER + 2 + SIGNATURE_LEN or frame[0] != 0xFD or not frame[2] & IFLAG_SIGNED:
        return bytes(frame)
    msg_id = frame[7] | frame[8] << 8 | frame[9] << 16
    cls = mavlink2.mavlink_map.get(msg_id)
    if cls is None:
        return bytes(frame)
    body = bytearray(frame[: -(SIGNATURE_LEN + 2)])
    body[2] &= ~IFLAG_SIGNED
    crc = checksum(bytes(body[1:]) + bytes([cls.crc_extra]))
    return bytes(body) + crc.to_bytes(2, "little")


class Verdict(enum.Enum):
    SIGNED = "signed"  # a good signature on a fresh timestamp
    UNSIGNED = "unsigned"  # no signature (MAVLink 1, or flag 0x01 clear)
    BAD_SIGNATURE = "bad_signature"  # wrong key, tampered, truncated or garbage
    REPLAYED = "replayed"  # not newer than the last frame of its stream
    STALE = "stale"  # a new stream more than a minute behind our timestamp
    FUTURE = "future"  # stamped more than a minute ahead of our own time source


@dataclass(slots=True)
class SigningStats:
    """What the verifier let in and kept out, by reason."""

    signed: int = 0
    unsigned_accepted: int = 0
    unsigned_rejected: int = 0
    bad_signature: int = 0
    replayed: int = 0
    stale: int = 0
    future: int = 0

    @property
    def rejected(self) -> int:
        return self.unsigned_rejected + self.bad_signature + self.replayed + self.stale + self.future

    def summary(self) -> str:
        return (
            f"signed={self.signed} unsigned={self.unsigned_accepted} rejected: "
            f"unsigned={self.unsigned_rejected} bad={self.bad_signature} replayed={self.replayed} "
            f"stale={self.stale} future={self.future}"
        )


@dataclass(slots=True)
class Verifier:
    """Checks incoming frames against one key; streams are (system, component, link id) and
    shared by every link of ours, so a frame heard on one link cannot be replayed on another."""

    key: bytes
    clock: SigningClock
    mode: SigningMode = SigningMode.REQUIRED
    stats: SigningStats = field(default_factory=SigningStats)
    _streams: dict[tuple[int, int, int], int] = field(default_factory=dict)

    def check(self, frame: bytes | bytearray) -> Verdict:
        """The verdict on one whole frame (as framing cut it); updates streams and our clock
        only for a good signature. Never raises, whatever the bytes."""
        if len(frame) < _V2_HEADER or frame[0] != 0xFD or not frame[2] & IFLAG_SIGNED:
            return Verdict.UNSIGNED
        if len(frame) < _V2_HEADER + 2 + SIGNATURE_LEN:
            return Verdict.BAD_SIGNATURE
        h = hashlib.sha256(self.key)
        h.update(frame[:-6])
        if not hmac.compare_digest(h.digest()[:6], bytes(frame[-6:])):  # no timing to learn from
            return Verdict.BAD_SIGNATURE
        link_id, low, high = _SIG_PREFIX.unpack_from(frame, len(frame) - SIGNATURE_LEN)
        timestamp = low | high << 32
        stream = (frame[5], frame[6], link_id)
        last = self._streams.get(stream)
        if last is not None and timestamp <= last:
            return Verdict.REPLAYED
        if last is None and timestamp + NEW_STREAM_WINDOW < self.clock.timestamp:
            return Verdict.STALE
        if timestamp > self.clock.source + FUTURE_WINDOW:
            return Verdict.FUTURE
        self._streams[stream] = timestamp
        self.clock.observe(timestamp)
        return Verdict.SIGNED

    def admit(self, frame: bytes | bytearray, msg_id: int) -> bool:
        """Whether to serve a decoded frame of message `msg_id`, counting the decision."""
        verdict = self.check(frame)
        stats = self.stats
        if verdict is Verdict.SIGNED:
            stats.signed += 1
            return True
        if verdict is Verdict.UNSIGNED:
            if self.mode is SigningMode.ACCEPT_UNSIGNED or msg_id in UNSIGNED_EXEMPT:
                stats.unsigned_accepted += 1
                return True
            stats.unsigned_rejected += 1
        elif verdict is Verdict.BAD_SIGNATURE:
            stats.bad_signature += 1
        elif verdict is Verdict.REPLAYED:
            stats.replayed += 1
        elif verdict is Verdict.FUTURE:
            stats.future += 1
        else:
            stats.stale += 1
        return False


class LinkSigning:
    """One component's signing: a signer and a verifier on one clock. The owner advances the
    clock with the Unix time (`advance`) before it feeds or polls the component."""

    __slots__ = ("clock", "signer", "verifier")

    def __init__(self, key: bytes, mode: SigningMode, unix_s: float, link_id: int = 0) -> None:
        self.clock = SigningClock(unix_s)
        self.signer = Signer(key, self.clock, link_id)
        self.verifier = Verifier(key, self.clock, mode)

    @property
    def stats(self) -> SigningStats:
        return self.verifier.stats

    def advance(self, unix_s: float) -> None:
        self.clock.advance(unix_s)
