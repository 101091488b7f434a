"""Wire format: every message round-trips exactly, and every bad frame is rejected by reason."""

from __future__ import annotations

import math
import struct

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.net.messages import (
    COMMAND_KINDS,
    PROGRESS_STATUSES,
    Ack,
    Beacon,
    Command,
    Message,
    MessageError,
    Plan,
    Progress,
)
from companion.net.node import BusNode
from companion.net.wire import (
    HEADER,
    HEADER_BYTES,
    MAX_FRAME_BYTES,
    MIN_FRAME_BYTES,
    TAG_BYTES,
    VERSION,
    WireError,
    decode,
    encode,
    peek_position,
    sign,
)
from companion.planning.types import Pose
from companion.rounds import Estimate, poses_body
from vehicle.ports import MAX_AIRCRAFT_ID

KEY = b"0123456789abcdef-test-key"
ids = st.integers(1, MAX_AIRCRAFT_ID)
uints = st.integers(0, 2**32 - 2)
floats = st.floats(allow_nan=False, allow_infinity=False)
text = st.text(max_size=40)
json_leaf = st.none() | st.booleans() | st.integers(-(2**63), 2**63 - 1) | floats | text
json_like = st.recursive(
    json_leaf,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(text, inner, max_size=4),
    max_leaves=12,
)
bodies = st.dictionaries(text, json_like, max_size=4)

beacons = st.builds(Beacon, ids, floats, floats, floats, floats, floats, floats, floats, uints, uints)
commands = st.builds(Command, uints, st.sampled_from(sorted(COMMAND_KINDS)), bodies)
plans = st.builds(Plan, ids, uints, uints, uints, bodies)
acks = st.builds(Ack, ids, uints, uints, st.booleans(), text)
progresses = st.builds(
    Progress,
    ids,
    uints,
    st.sampled_from(sorted(PROGRESS_STATUSES)),
    uints,
    st.dictionaries(text, floats, max_size=5),
)
messages = beacons | commands | plans | acks | progresses


def sender_of(message: Message) -> int:
    return getattr(message, "aircraft_id", 255)


def seal(message: Message, *, key: bytes = KEY, counter: int = 1, sent_s: float = 100.0) -> bytes:
    return encode(message, key=key, sender_id=sender_of(message), epoch=7, counter=counter, sent_s=sent_s)


def signed_frame(
    body: bytes, *, kind: int = 1, sender: int = 3, rnd: int = 0, version: int = VERSION
) -> bytes:
    """A correctly signed frame around an arbitrary body (what a buggy or hostile keyholder sends)."""
    frame = HEADER.pack(version, kind, sender, rnd, 7, 1, 100.0) + body
    return frame + sign(KEY, frame)


BEACON = Beacon(3, 99.5, 1000.0, 2000.0, 300.0, 30.0, 0.0, 90.0, 4, 0)


def reason_of(frame: bytes, key: bytes = KEY) -> str:
    with pytest.raises(WireError) as info:
        decode(frame, key)
    return info.value.reason


@settings(max_examples=300, deadline=None)
@given(messages, st.integers(1, 2**32 - 1), floats)
def test_every_message_round_trips_exactly(message: Message, counter: int, sent_s: float) -> None:
    env = decode(seal(message, counter=counter, sent_s=sent_s), KEY)
    assert env.message == message
    assert type(env.message) is type(message)
    assert (env.sender_id, env.epoch, env.counter, env.sent_s) == (sender_of(message), 7, counter, sent_s)


def test_beacon_frame_is_compact() -> None:
    frame = seal(BEACON)
    assert frame[0] == VERSION
    assert len(frame) < 140, len(frame)


def test_wrong_key_is_a_forgery() -> None:
    assert reason_of(seal(BEACON), key=b"another-key-of-16-bytes") == "bad_signature"
    assert reason_of(seal(BEACON, key=b"attacker-key-0123456")) == "bad_signature"


@settings(max_examples=300, deadline=None)
@given(messages, st.data())
def test_any_altered_byte_is_rejected(message: Message, data: st.DataObject) -> None:
    frame = bytearray(seal(message))
    i = data.draw(st.integers(0, len(frame) - 1), label="index")
    frame[i] ^= data.draw(st.integers(1, 255), label="xor")
    assert reason_of(bytes(frame)) == ("bad_version" if i == 0 else "bad_signature")


@settings(max_examples=200, deadline=None)
@given(messages, st.data())
def test_any_truncation_is_rejected(message: Message, data: st.DataObject) -> None:
    frame = seal(message)
    cut = data.draw(st.integers(0, len(frame) - 1), label="length")
    expected = "truncated" if cut < MIN_FRAME_BYTES else "bad_signature"
    assert reason_of(frame[:cut]) == expected


def test_oversized_frames_are_rejected_unread_and_never_built() -> None:
    assert reason_of(bytes([VERSION]) + bytes(MAX_FRAME_BYTES)) == "oversized"
    with pytest.raises(ValueError, match="bytes >"):
        seal(Command(1, "avoid", {"blob": "x" * MAX_FRAME_BYTES}))


def test_a_plan_of_the_largest_swarm_fits_one_frame() -> None:
    """MAX_AIRCRAFT_ID aircraft: the round-0 poses, members, slots and sides a Plan carries, at
    full float precision, in one frame with room to spare."""
    ids = range(1, MAX_AIRCRAFT_ID + 1)
    poses = {
        i: Pose(-12345.678901 + 97.3 * i, 23456.789012 - 51.7 * i, 89.987654 + 0.01 * i, 12.5) for i in ids
    }
    estimate = Estimate(
        np.array([1234.5678, -9876.5432]),
        90.0,
        812.3456,
        5432.1098,
        {i: i - 1 for i in ids},
        True,
        {i: i % 5 - 2 for i in ids},
        {i: (-1.0) ** i for i in ids},
    )
    body = {"t0": 1234.5, "members": list(ids), "poses": poses_body(poses), "est": estimate.to_body()}
    frame = seal(Plan(7, 42, 3, 0, body))
    assert len(frame) < MAX_FRAME_BYTES / 1.5
    assert decode(frame, KEY).message == Plan(7, 42, 3, 0, body)


def test_unknown_version_is_rejected_even_when_signed() -> None:
    body = msgpack.packb([3, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0])
    assert reason_of(signed_frame(body, version=VERSION + 1)) == "bad_version"
    assert reason_of(signed_frame(body, version=0)) == "bad_version"


@pytest.mark.parametrize(
    "body",
    [
        msgpack.packb({"aircraft_id": 3}),  # a map, not the field array
        msgpack.packb([3, 1.0]),  # too few fields
        msgpack.packb([3, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0, [], 9]),  # too many
        msgpack.packb([3, "t", 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0, []]),  # wrong type
        msgpack.packb([3, math.nan, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0, []]),  # NaN state
        msgpack.packb([3, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, True, 0, []]),  # bool is not an int
        msgpack.packb([3, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1, 0, []]),  # negative id
        msgpack.packb([3, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 5, []]),  # round differs from header
        msgpack.packb([3, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0, []]) + b"\x00",  # trailing bytes
        msgpack.packb([3, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0, [[300, 1.0]]]),  # heard: no such id
        msgpack.packb([3, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0, [[2, -1.0]]]),  # heard: negative age
        b"\xc1",  # never-used msgpack byte
        b"\x91" * 5000,  # deep nesting
    ],
)
def test_signed_but_malformed_bodies_are_rejected(body: bytes) -> None:
    assert reason_of(signed_frame(body)) == "malformed"


def test_unknown_kind_and_bad_command_fields_are_malformed() -> None:
    assert reason_of(signed_frame(msgpack.packb([1]), kind=99)) == "malformed"
    assert reason_of(signed_frame(msgpack.packb([1, "takeoff", {}]), kind=2, sender=255)) == "malformed"
    assert reason_of(signed_frame(msgpack.packb([1, "drop", {1: 2}]), kind=2, sender=255)) == "malformed"


def test_no_one_speaks_for_another_aircraft() -> None:
    body = msgpack.packb([4, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0, [], 0])
    assert reason_of(signed_frame(body, sender=3)) == "bad_sender"
    assert reason_of(signed_frame(msgpack.packb([1, "drop", {}]), kind=2, sender=0)) == "bad_sender"


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=600) | st.binary(max_size=200).map(lambda b: bytes([VERSION]) + b))
def test_garbage_never_crashes_a_node_and_is_counted(garbage: bytes) -> None:
    node = BusNode(9, KEY, boot_s=0.0)
    assert node.open(garbage, now_s=100.0) is None
    assert node.stats.rejected == 1 and node.stats.delivered == 0


def test_header_layout_is_the_documented_one() -> None:
    frame = seal(BEACON, counter=5, sent_s=12.5)
    assert HEADER_BYTES == 27 and TAG_BYTES == 32
    assert struct.unpack_from(">BBBIQId", frame) == (VERSION, Beacon.KIND, 3, 0, 7, 5, 12.5)
    assert msgpack.unpackb(frame[HEADER_BYTES:-TAG_BYTES])[0] == 3


@pytest.mark.parametrize(
    "build",
    [
        lambda: Beacon(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0),  # id 0
        lambda: Beacon(255, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0),  # the gcs is no aircraft
        lambda: Beacon(1, math.inf, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0),
        lambda: Beacon(1, "0", 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0),
        lambda: Beacon(1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.5, 0),  # plan id must be integral
        lambda: Beacon(1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, False),
        lambda: Command(1, "takeoff", {}),
        lambda: Progress(1, 1, "finished"),
        lambda: Progress(1, 1, "done", 0, {"err_m": math.nan}),
        lambda: Ack(1, 1, 0, True, "x" * 1000),
    ],
)
def test_invalid_messages_cannot_be_built(build: object) -> None:
    with pytest.raises(MessageError):
        build()  # type: ignore[operator]


def test_numpy_numbers_become_python_numbers() -> None:
    beacon = Beacon(np.int64(2), np.float64(1.5), 1, 2, 3.0, 4.0, 5.0, np.float32(90.0), np.uint8(1), 0)
    assert (type(beacon.aircraft_id), type(beacon.x_m), type(beacon.heading_deg)) == (int, float, float)
    assert decode(seal(beacon), KEY).message == beacon
    assert Progress(1, 1, "done", 2, {"err_m": np.float64(0.5), "n": 3}).metrics == {"err_m": 0.5, "n": 3.0}


def test_a_body_that_msgpack_cannot_carry_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="not JSON-like"):
        seal(Command(1, "drop", {"aircraft": {3, 7}}))


def test_encode_refuses_bad_envelope_values() -> None:
    for kwargs in ({"sender_id": 0}, {"counter": 0}, {"sent_s": math.nan}, {"epoch": -1}):
        args = {"key": KEY, "sender_id": 3, "epoch": 7, "counter": 1, "sent_s": 1.0, **kwargs}
        with pytest.raises(ValueError):
            encode(BEACON, **args)  # type: ignore[arg-type]


def test_peek_position_reads_a_beacons_position_and_nothing_else() -> None:
    assert peek_position(seal(BEACON)) == (1000.0, 2000.0)
    assert peek_position(seal(Ack(3, 1))) is None
    assert peek_position(b"\x01garbage") is None
    assert peek_position(signed_frame(msgpack.packb([3, 1.0, "x", 0.0]))) is None
