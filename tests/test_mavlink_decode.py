"""FrameParser decodes what pymavlink's parser decodes: the same message objects (type, header,
bytes, fields) from the same bytes cut anywhere, with garbage between frames (no start
markers in it: on those the framer resynchronises better than pymavlink, tests/test_mavlink_framing.py),
signed frames, MAVLink 1 frames and text and array fields."""

from __future__ import annotations

from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from vehicle.mavlink.framing import FrameParser
from vehicle.mavlink.signing import key_from_passphrase

M = mavlink2


def messages(mav: Any) -> list[Any]:
    return [
        mav.heartbeat_encode(1, 3, 217, 10, 4),
        mav.global_position_int_encode(123456, 470012345, 80054321, 612345, 300123, -1234, 2950, 15, 8999),
        mav.attitude_encode(123456, -0.123, 0.0456, 1.5707, 0.01, -0.02, 0.0),
        mav.vfr_hud_encode(30.25, 29.5, 90, 55, 612.3, -0.4),
        mav.sys_status_encode(1, 1, 1, 500, 12600, -1, 87, 0, 0, 0, 0, 0, 0),
        mav.mission_current_encode(4),
        mav.command_ack_encode(M.MAV_CMD_DO_SET_MODE, M.MAV_RESULT_ACCEPTED),
        mav.statustext_encode(M.MAV_SEVERITY_INFO, b"Mode AUTO"),
        mav.param_value_encode(b"TRIM_ARSPD_CM", 2200.0, M.MAV_PARAM_TYPE_REAL32, 210, 17),
        mav.mission_request_int_encode(255, 190, 3),
        mav.home_position_encode(470000000, 80000000, 0, 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0),
    ]


def stream(picks: list[int], junk: list[bytes], signed: bool, v1: bool) -> bytes:
    mav = mavlink2.MAVLink(None, 7, 1)
    if signed:
        mav.signing.secret_key = key_from_passphrase("reader-test")
        mav.signing.link_id = 3
        mav.signing.timestamp = 1_000_000
        mav.signing.sign_outgoing = True
    if v1:
        mav.WIRE_PROTOCOL_VERSION = "1.0"
    pool = messages(mav)
    out = b""
    for k, pick in enumerate(picks):
        out += pool[pick % len(pool)].pack(mav, force_mavlink1=v1)
        out += junk[k % len(junk)] if junk else b""
    return out


def summary(found: list[Any]) -> list[tuple[Any, ...]]:
    return [
        (
            m.get_type(),
            m.get_srcSystem(),
            m.get_srcComponent(),
            m.get_seq(),
            bytes(m.get_msgbuf()),
            m.to_dict(),
        )
        for m in found
        if m.get_type() != "BAD_DATA"
    ]


def without_markers(junk: bytes) -> bytes:
    return junk.replace(b"\xfd", b"").replace(b"\xfe", b"")


def pymavlink_parse(data: bytes) -> list[Any]:
    parser = mavlink2.MAVLink(None, 255, 190)
    parser.robust_parsing = True
    return parser.parse_buffer(data) or []


@settings(max_examples=150, deadline=None, derandomize=True)
@given(
    picks=st.lists(st.integers(0, 100), min_size=1, max_size=25),
    junk=st.lists(
        st.binary(max_size=12).map(lambda b: b.replace(b"\xfd", b"").replace(b"\xfe", b"")), max_size=4
    ),
    cuts=st.lists(st.integers(1, 60), max_size=20),
    signed=st.booleans(),
    v1=st.booleans(),
)
def test_the_same_messages_as_pymavlink(
    picks: list[int], junk: list[bytes], cuts: list[int], signed: bool, v1: bool
) -> None:
    data = stream(picks, junk, signed and not v1, v1)
    reader, found, at = FrameParser(255, 190), [], 0
    for cut in [*cuts, len(data)]:
        found += reader.feed(data[at : at + cut])
        at += cut
    found += reader.feed(data[at:])
    assert summary(found) == summary(pymavlink_parse(data))
    if not junk or not any(junk):
        assert len(summary(found)) == len(picks)


def test_a_bad_crc_frame_is_dropped_and_counted() -> None:
    mav = mavlink2.MAVLink(None, 7, 1)
    good = mav.heartbeat_encode(1, 3, 217, 10, 4).pack(mav)
    broken = bytearray(mav.vfr_hud_encode(1.0, 2.0, 3, 4, 5.0, 6.0).pack(mav))
    broken[12] ^= 0xFF  # a payload byte: the CRC no longer matches
    parser = FrameParser(255, 190)
    found = parser.feed(b"\x00junk" + good + bytes(broken) + good)
    assert [m.get_type() for m in found] == ["HEARTBEAT", "HEARTBEAT"]
    assert parser.frames_bad >= 2


def test_fields_of_a_plain_message_come_out_as_pymavlink_gives_them() -> None:
    mav = mavlink2.MAVLink(None, 9, 1)
    frame = mav.global_position_int_encode(5, -470000001, 80000002, 3, 4, -5, 6, -7, 65535).pack(mav)
    (message,) = FrameParser(255, 190).feed(frame)
    assert (message.lat, message.lon, message.vx, message.vz, message.hdg) == (
        -470000001,
        80000002,
        -5,
        -7,
        65535,
    )
    assert message.get_msgId() == M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT and message.get_srcSystem() == 9
