"""MAVLink 2 signing, sans I/O (vehicle.mavlink.signing), checked against pymavlink's own signing
and MAVProxy's key derivation as the independent implementations; noisy input never raises."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import examples
from hypothesis import given, settings
from hypothesis import strategies as st
from MAVProxy.modules.mavproxy_signing import SigningModule
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from vehicle.mavlink.codec import Encoder, Layout
from vehicle.mavlink.signing import (
    FUTURE_WINDOW,
    MAVLINK_EPOCH_UNIX_S,
    NEW_STREAM_WINDOW,
    SIGNATURE_LEN,
    TIMESTAMP_MAX,
    LinkSigning,
    Signer,
    SigningClock,
    SigningKeyError,
    SigningMode,
    Verdict,
    Verifier,
    key_from_passphrase,
    read_key_file,
    strip_signature,
    ticks,
)

M = mavlink2
UNIX_S = 1_767_225_600.0  # 2026-01-01
KEY = key_from_passphrase("correct-horse-battery")
OTHER_KEY = key_from_passphrase("wrong-horse")


def _pymavlink(key: bytes | None, *, sign: bool, system_id: int = 255, link_id: int = 0) -> M.MAVLink:
    """pymavlink's MAVLink object with its own signing state (what mavfile.setup_signing sets)."""
    mav = M.MAVLink(None, system_id, 190)
    mav.robust_parsing = True
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = sign
        mav.signing.link_id = link_id
        mav.signing.timestamp = ticks(UNIX_S)
    return mav


def _their_frame(mav: M.MAVLink, custom_mode: int = 12) -> bytes:
    msg = mav.command_long_encode(3, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, custom_mode, 0, 0, 0, 0, 0)
    return bytes(msg.pack(mav))


def _verifier(mode: SigningMode = SigningMode.REQUIRED, unix_s: float = UNIX_S) -> Verifier:
    return Verifier(KEY, SigningClock(unix_s), mode)


def test_key_is_what_mavproxy_derives_from_the_passphrase(tmp_path: Path) -> None:
    passphrase = "Swarm-2026_pass"
    mavproxy_key = SigningModule.passphrase_to_key(None, passphrase)  # does not use self
    assert key_from_passphrase(passphrase) == mavproxy_key
    key_file = tmp_path / "key"
    key_file.write_text(f"  {passphrase}  \n\n")
    assert read_key_file(key_file) == mavproxy_key


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        (None, "does not exist"),
        ("", "is empty"),
        ("  \n \n", "is empty"),
        ("two words", "without spaces"),
        ("a\nb", "one passphrase"),
        ("pässword".encode(), "not ASCII"),
    ],
)
def test_unusable_key_files_are_one_line_errors(
    tmp_path: Path, content: str | bytes | None, needle: str
) -> None:
    path = tmp_path / "key"
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        path.write_text(content)
    with pytest.raises(SigningKeyError) as caught:
        read_key_file(path)
    assert needle in str(caught.value) and str(path) in str(caught.value)
    assert "\n" not in str(caught.value)


def test_our_frames_verify_in_pymavlink_and_a_tampered_byte_is_rejected() -> None:
    signing = LinkSigning(KEY, SigningMode.REQUIRED, UNIX_S, link_id=7)
    encoder = Encoder(3, 1, signing.signer)
    attitude = Layout(M.MAVLink_attitude_message)
    frames = [
        encoder.pack(encoder.mav.heartbeat_encode(1, 3, 0, 0, 0)),
        encoder.pack_fields(attitude, [1000, 0.1, -0.2, 1.5, 0.0, 0.01, 0.0]),
        encoder.pack(encoder.mav.statustext_encode(6, b"signed text")),
    ]
    theirs = _pymavlink(KEY, sign=False)
    for frame in frames:
        assert frame[2] & M.MAVLINK_IFLAG_SIGNED and frame[-SIGNATURE_LEN] == 7
        msg = theirs.decode(bytearray(frame))
        assert msg._signed and msg.get_srcSystem() == 3
    for index in (4, 12, len(frames[1]) - 9, len(frames[1]) - 1):  # header, payload, timestamp, signature
        tampered = bytearray(encoder.pack_fields(attitude, [2000, 0.1, -0.2, 1.5, 0.0, 0.01, 0.0]))
        tampered[index] ^= 0x10
        assert theirs.parse_char(bytes(tampered)).get_type() == "BAD_DATA"
    wrong = _pymavlink(OTHER_KEY, sign=False)
    assert (
        wrong.parse_char(encoder.pack(encoder.mav.heartbeat_encode(1, 3, 0, 0, 0))).get_type() == "BAD_DATA"
    )


def test_signed_pack_fields_is_pack_plus_the_same_signature() -> None:
    """Both encoder paths give the same bytes for the same message, sequence and timestamp."""
    fields = [1000, 0.1, -0.2, 1.5, 0.0, 0.01, 0.0]
    a = Encoder(3, 1, Signer(KEY, SigningClock(UNIX_S)))
    b = Encoder(3, 1, Signer(KEY, SigningClock(UNIX_S)))
    assert a.pack_fields(Layout(M.MAVLink_attitude_message), fields) == b.pack(b.mav.attitude_encode(*fields))


def test_pymavlink_signed_frames_pass_our_verifier_once() -> None:
    verifier = _verifier()
    theirs = _pymavlink(KEY, sign=True)
    first, second = _their_frame(theirs), _their_frame(theirs)
    assert verifier.check(first) is Verdict.SIGNED
    assert verifier.check(first) is Verdict.REPLAYED  # the same frame again
    assert verifier.check(second) is Verdict.SIGNED
    assert verifier.check(first) is Verdict.REPLAYED  # an older one after a newer
    assert verifier.check(_their_frame(_pymavlink(OTHER_KEY, sign=True))) is Verdict.BAD_SIGNATURE
    assert verifier.check(_their_frame(M.MAVLink(None, 255, 190))) is Verdict.UNSIGNED


def test_a_forged_frame_does_not_move_its_stream() -> None:
    """A wrong-key frame with a far-future timestamp must not lock the real sender out."""
    verifier = _verifier()
    attacker = _pymavlink(OTHER_KEY, sign=True)
    attacker.signing.timestamp = ticks(UNIX_S + 86_400)
    assert verifier.check(_their_frame(attacker)) is Verdict.BAD_SIGNATURE
    assert verifier.check(_their_frame(_pymavlink(KEY, sign=True))) is Verdict.SIGNED


def _signed_at(timestamp: int, link_id: int = 0, system_id: int = 255) -> bytes:
    """A pymavlink-signed frame carrying exactly `timestamp` (it signs with the value, then adds 1)."""
    mav = _pymavlink(KEY, sign=True, system_id=system_id, link_id=link_id)
    mav.signing.timestamp = timestamp
    return _their_frame(mav)


def _timestamp(frame: bytes) -> int:
    return int.from_bytes(frame[-12:-6], "little")


def test_new_stream_window_edges() -> None:
    now = ticks(UNIX_S)
    verifier = _verifier()
    at_edge = _signed_at(now - NEW_STREAM_WINDOW, system_id=201)
    assert _timestamp(at_edge) == now - NEW_STREAM_WINDOW
    assert verifier.check(at_edge) is Verdict.SIGNED  # exactly one minute behind: accepted
    too_old = _signed_at(now - NEW_STREAM_WINDOW - 1, system_id=202)
    assert verifier.check(too_old) is Verdict.STALE
    ahead = _signed_at(now + FUTURE_WINDOW, system_id=203)
    assert verifier.check(ahead) is Verdict.SIGNED  # up to a minute ahead is fine, and raises our clock
    assert verifier.clock.timestamp == _timestamp(ahead)


def test_a_frame_stamped_far_ahead_cannot_push_our_clock_to_its_end() -> None:
    """One correctly signed frame stamped near 2^48 (or just over a minute ahead of our time
    source) is refused and changes nothing: our own signatures stay fresh for our peers."""
    now = ticks(UNIX_S)
    verifier = _verifier()
    for k, stamp in enumerate((TIMESTAMP_MAX - 10, now + FUTURE_WINDOW + 1)):
        before = verifier.clock.timestamp
        assert verifier.check(_signed_at(stamp, system_id=210 + k)) is Verdict.FUTURE
        assert verifier.clock.timestamp == before
    assert verifier.stats.future == 0  # check() alone counts nothing; admit() does
    assert not verifier.admit(_signed_at(TIMESTAMP_MAX - 5, system_id=212), 0)
    assert verifier.stats.future == 1 and verifier.clock.timestamp < now + FUTURE_WINDOW
    assert verifier.check(_signed_at(now + 5, system_id=213)) is Verdict.SIGNED  # the real peers go on


def test_streams_are_per_system_component_and_link_id() -> None:
    verifier = _verifier()
    t = ticks(UNIX_S)
    assert verifier.check(_signed_at(t + 100, link_id=0)) is Verdict.SIGNED
    assert verifier.check(_signed_at(t + 50, link_id=1)) is Verdict.SIGNED  # another link id: own stream
    assert verifier.check(_signed_at(t + 50, link_id=0)) is Verdict.REPLAYED
    assert verifier.check(_signed_at(t + 50, link_id=255)) is Verdict.SIGNED
    assert verifier.check(_signed_at(t + 101, link_id=0)) is Verdict.SIGNED  # one tick newer


def test_our_clock_advances_with_time_and_never_goes_back() -> None:
    clock = SigningClock(UNIX_S)
    start = clock.timestamp
    assert start == ticks(UNIX_S) == int((UNIX_S - MAVLINK_EPOCH_UNIX_S) * 100_000)
    taken = [clock.take() for _ in range(5)]
    assert taken == sorted(set(taken)) and taken[0] > start
    clock.advance(UNIX_S - 3600.0)  # the wall clock stepped back: ours does not
    assert clock.timestamp == taken[-1]
    clock.advance(UNIX_S + 2.0)
    assert clock.timestamp == ticks(UNIX_S + 2.0)
    clock.observe(clock.timestamp - 10)
    assert clock.timestamp == ticks(UNIX_S + 2.0)
    assert ticks(0.0) == 0 and ticks(1e12) == (1 << 48) - 1


def test_modes_and_the_exempt_radio_messages() -> None:
    unsigned = M.MAVLink(None, 51, 68)
    radio = bytes(unsigned.radio_status_encode(200, 190, 100, 20, 10, 0, 0).pack(unsigned))
    command = _their_frame(unsigned)
    required = _verifier(SigningMode.REQUIRED)
    assert required.admit(radio, M.MAVLINK_MSG_ID_RADIO_STATUS)
    assert not required.admit(command, M.MAVLINK_MSG_ID_COMMAND_LONG)
    assert (required.stats.unsigned_accepted, required.stats.unsigned_rejected) == (1, 1)
    relaxed = _verifier(SigningMode.ACCEPT_UNSIGNED)
    assert relaxed.admit(command, M.MAVLINK_MSG_ID_COMMAND_LONG)
    assert not relaxed.admit(_their_frame(_pymavlink(OTHER_KEY, sign=True)), M.MAVLINK_MSG_ID_COMMAND_LONG)
    assert relaxed.stats.bad_signature == 1 and relaxed.stats.rejected == 1


def test_strip_signature_gives_the_unsigned_frame() -> None:
    theirs = _pymavlink(KEY, sign=True)
    signed = _their_frame(theirs)
    plain = strip_signature(signed)
    assert len(plain) == len(signed) - SIGNATURE_LEN and not plain[2] & M.MAVLINK_IFLAG_SIGNED
    assert M.MAVLink(None, 1, 1).decode(bytearray(plain)).param2 == 12
    assert strip_signature(plain) == plain and strip_signature(b"\xfd\x01") == b"\xfd\x01"


_SIGNED = _signed_at(ticks(UNIX_S) + 1)


def _noisy_frames() -> st.SearchStrategy[bytes]:
    """Signed-looking garbage: real signed frames cut short, bit-flipped, with the flag forced
    onto random bytes, other link ids and timestamps spliced in."""
    real = st.just(_SIGNED)
    cut = st.integers(0, len(_SIGNED)).map(lambda n: _SIGNED[:n])
    flipped = st.tuples(st.integers(0, len(_SIGNED) - 1), st.integers(0, 7)).map(
        lambda iv: _SIGNED[: iv[0]] + bytes([_SIGNED[iv[0]] ^ (1 << iv[1])]) + _SIGNED[iv[0] + 1 :]
    )
    forced = st.binary(min_size=0, max_size=300).map(lambda b: b"\xfd" + b[:1] + b"\x01" + b[1:])
    spliced = st.tuples(st.integers(0, 255), st.integers(0, (1 << 48) - 1)).map(
        lambda lt: _SIGNED[:-13] + bytes([lt[0]]) + lt[1].to_bytes(6, "little") + _SIGNED[-6:]
    )
    return st.one_of(real, cut, flipped, forced, spliced, st.binary(max_size=300))


@settings(max_examples=examples(500), deadline=None)
@given(frames=st.lists(_noisy_frames(), min_size=1, max_size=20), mode=st.sampled_from(list(SigningMode)))
def test_noisy_input_never_raises_and_only_real_frames_verify(frames: list[bytes], mode: SigningMode) -> None:
    checker, gate = _verifier(mode), _verifier(mode)
    before = checker.clock.timestamp
    verdicts = [checker.check(frame) for frame in frames]
    for frame, verdict in zip(frames, verdicts, strict=True):
        assert verdict is not Verdict.SIGNED or frame == _SIGNED
        admitted = gate.admit(frame, M.MAVLINK_MSG_ID_COMMAND_LONG)
        assert not admitted or verdict is Verdict.UNSIGNED or frame == _SIGNED
        assert not (admitted and verdict is Verdict.UNSIGNED and mode is SigningMode.REQUIRED)
        strip_signature(frame)
    assert verdicts.count(Verdict.SIGNED) <= 1  # the one real frame, once; other copies are replays
    assert gate.stats.signed <= 1
    assert checker.clock.timestamp in (before, _timestamp(_SIGNED))


def _edge_stamp(now: int) -> st.SearchStrategy[int]:
    """Timestamps at the edges of the windows, of the 48-bit field, and anywhere in it."""
    edges = [0, 1, now - NEW_STREAM_WINDOW - 1, now - NEW_STREAM_WINDOW, now - 1, now, now + 1]
    edges += [now + FUTURE_WINDOW, now + FUTURE_WINDOW + 1, TIMESTAMP_MAX - 1, TIMESTAMP_MAX]
    return st.one_of(st.sampled_from(edges), st.integers(0, TIMESTAMP_MAX))


@settings(max_examples=examples(200), deadline=None)
@given(
    attacks=st.lists(
        st.tuples(st.integers(0, 20), st.booleans(), st.integers(0, 2)),  # (stamp choice, keyed, link id)
        min_size=1,
        max_size=8,
    ),
    stamps=st.lists(_edge_stamp(ticks(UNIX_S)), min_size=21, max_size=21),
)
def test_edge_timestamps_never_lock_out_a_genuine_peer(
    attacks: list[tuple[int, bool, int]], stamps: list[int]
) -> None:
    """A genuine console (system 255, link 0, its clock on real time) stays admitted whatever
    comes between its frames: frames without the key stamped anywhere on its own stream, and
    correctly signed frames from another system whose clock is anywhere (edges included).
    Our own clock never runs more than the future window ahead, so our signatures stay fresh
    for a peer on real time. (A holder of the key writing on the console's own stream can
    hold it off for up to the window: that is the protocol, not a lock-out.)"""
    verifier = _verifier()
    for step, (choice, keyed, link_id) in enumerate(attacks):
        now_s = UNIX_S + step
        verifier.clock.advance(now_s)
        if keyed:
            mav = _pymavlink(KEY, sign=True, system_id=77, link_id=link_id)
        else:
            mav = _pymavlink(OTHER_KEY, sign=True, system_id=255, link_id=0)
        mav.signing.timestamp = stamps[choice]
        verifier.admit(_their_frame(mav), M.MAVLINK_MSG_ID_COMMAND_LONG)
        genuine = _signed_at(ticks(now_s) + 1)
        assert verifier.admit(genuine, M.MAVLINK_MSG_ID_COMMAND_LONG), (step, stamps[choice], keyed)
        assert verifier.clock.timestamp <= ticks(now_s) + FUTURE_WINDOW
