"""The framer resynchronises on garbage and never raises (hypothesis-driven)."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from vehicle.mavlink.framing import FrameParser


def _frame(seq: int) -> bytes:
    mav = mavlink2.MAVLink(None, 255, 190)
    mav.seq = seq
    msg = mav.heartbeat_encode(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    return bytes(msg.pack(mav))


def test_good_frames_split_anywhere_decode() -> None:
    stream = b"".join(_frame(i) for i in range(5))
    parser = FrameParser(1, 1)
    got = []
    for i in range(0, len(stream), 7):
        got += parser.feed(stream[i : i + 7])
    assert [m.get_seq() for m in got] == [0, 1, 2, 3, 4]
    assert parser.frames_bad == 0


def test_corrupted_length_does_not_swallow_next_frame() -> None:
    bad = bytearray(_frame(0))
    bad[1] = 200  # claims a 200-byte payload: pymavlink's parser would eat what follows
    parser = FrameParser(1, 1)
    got = parser.feed(bytes(bad) + _frame(1) + _frame(2) + b"\x00" * 250)
    assert [m.get_seq() for m in got] == [1, 2]
    assert parser.frames_bad >= 1


def test_unknown_message_id_is_skipped() -> None:
    unknown = bytearray(_frame(0))
    unknown[7] = 0x77  # msgid low byte: no such message, CRC cannot be checked
    parser = FrameParser(1, 1)
    got = parser.feed(bytes(unknown) + _frame(3))
    assert [m.get_seq() for m in got] == [3]


@settings(max_examples=200, deadline=None)
@given(junk=st.binary(max_size=600), cut=st.integers(min_value=0, max_value=40))
def test_garbage_then_good_frame_always_recovers(junk: bytes, cut: int) -> None:
    parser = FrameParser(1, 1)
    parser.feed(junk)
    # A run of non-marker bytes (longer than any frame) flushes whatever partial frame junk left.
    parser.feed(b"\x00" * 300)
    good = _frame(9)
    got = parser.feed(good[:cut]) + parser.feed(good[cut:])
    assert [m.get_seq() for m in got] == [9]


def test_junk_start_marker_then_real_frame_then_silence() -> None:
    parser = FrameParser(1, 1)
    junk = bytes([0xFD, 250, 0, 0, 0, 1, 1, 0, 0, 0])  # claims a 250-byte payload that never comes
    got = parser.feed(junk + _frame(4))
    assert [m.get_seq() for m in got] == [4]


def test_real_frame_split_midway_is_awaited() -> None:
    parser = FrameParser(1, 1)
    good = _frame(5)
    assert parser.feed(good[:9]) == []
    assert [m.get_seq() for m in parser.feed(good[9:])] == [5]
