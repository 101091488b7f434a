"""Bad input never stops the aircraft flying: the real JSBSim Aircraft flies a mission through the
endpoint (lockstep style: simulated clock, in-memory link, real wire bytes) while random bytes,
mutated and truncated copies of real frames, unknown messages and out-of-range commands arrive;
and, with signing required, signed-looking garbage, truncated signatures, wrong-key and unsigned
commands and replays of the operator's own signed frames.
"""

from __future__ import annotations

import math
import random

from hypothesis import example, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from tests.mavlink_support import Client, KinematicAircraft, of_type
from vehicle.aircraft import Aircraft
from vehicle.mavlink import MavlinkEndpoint
from vehicle.mavlink.codec import checksum
from vehicle.mavlink.signing import LinkSigning, SigningMode, key_from_passphrase, ticks
from vehicle.model import InitialState, Mode

M = mavlink2
VID = 9
HOME = (47.0, 8.0, 400.0)
WAYPOINTS = [(47.0, 8.008), (47.005, 8.008), (47.005, 8.0)]


def _upload(client: Client, now: float) -> None:
    points = [HOME[:2], *WAYPOINTS]
    got = client.exchange(client.mav.mission_count_encode(VID, 1, len(points), 0), now)
    for _ in points:
        seq = of_type(got, "MISSION_REQUEST_INT")[0].seq
        lat, lon = points[seq]
        item = client.mav.mission_item_int_encode(
            VID,
            1,
            seq,
            M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            M.MAV_CMD_NAV_WAYPOINT,
            0,
            1,
            0,
            0,
            0,
            0,
            round(lat * 1e7),
            round(lon * 1e7),
            300.0,
        )
        got = client.exchange(item, now)
    assert of_type(got, "MISSION_ACK")[0].type == M.MAV_MISSION_ACCEPTED


def _hostile_inputs(client: Client, rng: random.Random) -> list[bytes]:
    """A bag of bad inputs: each is rejected or refused, none may disturb the mission."""
    mav = client.mav

    def frame(msg: M.MAVLink_message) -> bytes:
        return bytes(msg.pack(mav))

    real = [
        frame(mav.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)),
        frame(mav.param_request_read_encode(VID, 1, b"WP_RADIUS", -1)),
        frame(mav.command_long_encode(VID, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, Mode.RTL, 0, 0, 0, 0, 0)),
        frame(mav.mission_clear_all_encode(VID, 1, 0)),
    ]
    bad_commands = [
        frame(mav.command_long_encode(VID, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 99, 0, 0, 0, 0, 0)),
        frame(mav.command_long_encode(VID, 1, M.MAV_CMD_DO_CHANGE_SPEED, 0, 0, math.nan, 0, 0, 0, 0, 0)),
        frame(mav.command_long_encode(VID, 1, M.MAV_CMD_DO_CHANGE_SPEED, 0, 0, 500.0, 0, 0, 0, 0, 0)),
        frame(mav.command_long_encode(VID, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 5, 0, 0, 0, 0, 0, 0)),
        frame(mav.command_long_encode(VID, 1, M.MAV_CMD_DO_SET_MISSION_CURRENT, 0, -3, 0, 0, 0, 0, 0, 0)),
        frame(mav.command_long_encode(VID, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, math.inf, 0, 0, 0, 0, 0, 0)),
        frame(mav.command_long_encode(VID, 1, 55555, 0, 0, 0, 0, 0, 0, 0, 0)),
        frame(
            mav.command_int_encode(VID, 1, 99, M.MAV_CMD_DO_REPOSITION, 0, 0, -1, 1, 0, 0, 10**9, 10**9, 1e9)
        ),
        frame(mav.param_set_encode(VID, 1, b"WP_RADIUS", math.nan, M.MAV_PARAM_TYPE_REAL32)),
        frame(mav.param_set_encode(VID, 1, b"ROLL_LIMIT_DEG", 90.0, M.MAV_PARAM_TYPE_REAL32)),
        frame(mav.set_mode_encode(VID, 0, 15)),  # no custom-mode flag
        frame(mav.mission_count_encode(VID, 1, 70000 % 65536, 0)),
        frame(mav.mission_item_int_encode(VID, 1, 3, 0, 16, 0, 1, 0, 0, 0, 0, 0, 0, 0)),  # no upload open
        frame(mav.mission_request_int_encode(VID, 1, 40, 0)),
        frame(
            mav.set_position_target_global_int_encode(0, VID, 1, 6, 0, 10**9, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
        ),
    ]
    out: list[bytes] = []
    for _ in range(60):
        kind = rng.randrange(5)
        if kind == 0:
            out.append(rng.randbytes(rng.randrange(1, 400)))
        elif kind == 1:  # a real frame with a flipped byte: fails its CRC
            data = bytearray(rng.choice(real))
            index = rng.randrange(1, len(data))
            data[index] ^= 1 << rng.randrange(8)
            out.append(bytes(data))
        elif kind == 2:  # a truncated real frame followed by junk
            data = rng.choice(real)
            out.append(data[: rng.randrange(1, len(data))] + rng.randbytes(20))
        elif kind == 3:  # a valid frame of a message id nobody knows (CRC extra unknown)
            data = bytearray(real[0])
            data[7], data[8], data[9] = 0x39, 0x30, 0x00
            out.append(bytes(data))
        else:
            out.append(rng.choice(bad_commands))
    return out


def test_hostile_bytes_while_flying_a_mission() -> None:
    aircraft = Aircraft(InitialState(*HOME, heading_deg=90.0, airborne_alt_rel_m=300.0))
    endpoint = MavlinkEndpoint(aircraft, VID)
    client = Client(endpoint, "gcs")
    attacker = Client(endpoint, "attacker", system_id=66)
    _upload(client, 0.0)
    start = client.mav.command_long_encode(VID, 1, M.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0)
    assert of_type(client.exchange(start, 0.0), "COMMAND_ACK")[0].result == M.MAV_RESULT_ACCEPTED
    rng = random.Random(20261214)
    inputs = _hostile_inputs(attacker, rng)
    reached: list[int] = []
    min_alt, max_alt = math.inf, -math.inf
    t = 0.0
    while len(reached) < 2 and t < 200.0:
        t = round(t + 0.05, 2)
        aircraft.step(t)
        if inputs and rng.random() < 0.5:
            endpoint.receive("attacker", inputs.pop(), t)
        out = endpoint.poll(t)
        attacker.pump(out)
        reached += [m.seq for m in of_type(client.pump(out), "MISSION_ITEM_REACHED")]
        state = aircraft.state()
        assert state.mode == Mode.AUTO, f"mode changed to {state.mode.name} at t={t}"
        min_alt, max_alt = min(min_alt, state.alt_rel_m), max(max_alt, state.alt_rel_m)
    assert not inputs, "all hostile inputs were delivered"
    assert reached == [1, 2]
    assert min_alt > 270.0 and max_alt < 330.0
    assert len(aircraft.mission()) == 4 and aircraft.params.get("ROLL_LIMIT_DEG") == 30.0
    assert endpoint.stats.frames_bad > 20
    assert endpoint.stats.handler_errors == 0
    refusals = [m.result for m in of_type(attacker.received, "COMMAND_ACK")]
    assert refusals and M.MAV_RESULT_ACCEPTED not in refusals


UNIX_S = 1_767_225_600.0
KEY = key_from_passphrase("fuzz-operator-passphrase")


class _SigningClient(Client):
    """The operator: signs with pymavlink's own signing and keeps every frame it sent."""

    def __init__(self, endpoint: MavlinkEndpoint, link_id: object, key: bytes, system_id: int = 255) -> None:
        super().__init__(endpoint, link_id, system_id)
        self.mav.signing.secret_key, self.mav.signing.sign_outgoing = key, True
        self.mav.signing.timestamp = ticks(UNIX_S)
        self.sent: list[bytes] = []

    def send(self, msg: M.MAVLink_message, now_s: float) -> None:
        data = bytes(msg.pack(self.mav))
        self.mav.seq = (self.mav.seq + 1) % 256
        self.sent.append(data)
        self.endpoint.receive(self.link_id, data, now_s)


def _signed_hostile_inputs(operator: _SigningClient, rng: random.Random) -> list[bytes]:
    """Frames a signing vehicle must drop: each would change the flight if it were obeyed."""
    unsigned = M.MAVLink(None, 66, 190)
    forger = M.MAVLink(None, 255, 190)  # the operator's ids, a guessed key
    forger.signing.secret_key, forger.signing.sign_outgoing = key_from_passphrase("guess"), True
    forger.signing.timestamp = ticks(UNIX_S) + 10**9
    rtl = [M.MAV_CMD_DO_SET_MODE, 0, 1, Mode.RTL, 0, 0, 0, 0, 0]

    def flagged_with_junk(frame: bytes) -> bytes:  # CRC-valid, signed flag, garbage signature
        body = bytearray(frame[:-2])
        body[2] |= 0x01
        crc_extra = M.mavlink_map[frame[7] | frame[8] << 8 | frame[9] << 16].crc_extra
        return (
            bytes(body)
            + checksum(bytes(body[1:]) + bytes([crc_extra])).to_bytes(2, "little")
            + rng.randbytes(13)
        )

    out: list[bytes] = []
    for _ in range(60):
        kind = rng.randrange(6)
        if kind == 0:  # a replay of something the operator really sent (mission upload, start)
            out.append(rng.choice(operator.sent))
        elif kind == 1:
            out.append(bytes(forger.command_long_encode(VID, 1, *rtl).pack(forger)))
        elif kind == 2:
            out.append(bytes(unsigned.command_long_encode(VID, 1, *rtl).pack(unsigned)))
        elif kind == 3:
            out.append(flagged_with_junk(bytes(unsigned.mission_clear_all_encode(VID, 1, 0).pack(unsigned))))
        elif kind == 4:  # a real signed frame with its signature cut short, then junk
            frame = rng.choice(operator.sent)
            out.append(frame[: len(frame) - rng.randrange(1, 13)] + rng.randbytes(rng.randrange(0, 30)))
        else:  # a real signed frame with one bit flipped in its signature block
            data = bytearray(rng.choice(operator.sent))
            data[len(data) - rng.randrange(1, 14)] ^= 1 << rng.randrange(8)
            out.append(bytes(data))
    return out


def test_signed_garbage_and_replays_while_flying_a_mission_with_signing_required() -> None:
    aircraft = Aircraft(InitialState(*HOME, heading_deg=90.0, airborne_alt_rel_m=300.0))
    signing = LinkSigning(KEY, SigningMode.REQUIRED, UNIX_S)
    endpoint = MavlinkEndpoint(aircraft, VID, signing=signing)
    operator = _SigningClient(endpoint, "gcs", KEY)
    _upload(operator, 0.0)
    start = operator.mav.command_long_encode(VID, 1, M.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0)
    assert of_type(operator.exchange(start, 0.0), "COMMAND_ACK")[0].result == M.MAV_RESULT_ACCEPTED
    rng = random.Random(20261215)
    inputs = _signed_hostile_inputs(operator, rng)
    attacker = Client(endpoint, "attacker", system_id=66)
    reached: list[int] = []
    t = 0.0
    while len(reached) < 2 and t < 200.0:
        t = round(t + 0.05, 2)
        aircraft.step(t)
        signing.advance(UNIX_S + t)
        if inputs and rng.random() < 0.5:
            endpoint.receive("attacker", inputs.pop(), t)
        out = endpoint.poll(t)
        attacker.pump(out)
        reached += [m.seq for m in of_type(operator.pump(out), "MISSION_ITEM_REACHED")]
        assert aircraft.state().mode == Mode.AUTO, f"mode changed to {aircraft.state().mode.name} at t={t}"
    assert not inputs and reached == [1, 2] and len(aircraft.mission()) == 4
    assert endpoint.stats.handler_errors == 0
    stats = signing.stats
    assert stats.replayed > 0 and stats.bad_signature > 0 and stats.unsigned_rejected > 0, stats
    assert not of_type(attacker.received, "COMMAND_ACK") and not of_type(
        attacker.received, "MISSION_REQUEST_INT"
    )


_HANDLED = [
    M.MAVLink_command_long_message,
    M.MAVLink_command_int_message,
    M.MAVLink_set_mode_message,
    M.MAVLink_set_position_target_global_int_message,
    M.MAVLink_request_data_stream_message,
    M.MAVLink_timesync_message,
    M.MAVLink_mission_count_message,
    M.MAVLink_mission_item_int_message,
    M.MAVLink_mission_item_message,
    M.MAVLink_mission_request_list_message,
    M.MAVLink_mission_request_int_message,
    M.MAVLink_mission_request_message,
    M.MAVLink_mission_ack_message,
    M.MAVLink_mission_clear_all_message,
    M.MAVLink_mission_set_current_message,
    M.MAVLink_param_request_list_message,
    M.MAVLink_param_request_read_message,
    M.MAVLink_param_set_message,
    M.MAVLink_file_transfer_protocol_message,
]
_INT_BITS = {
    "uint8_t": (8, False),
    "int8_t": (8, True),
    "uint16_t": (16, False),
    "int16_t": (16, True),
    "uint32_t": (32, False),
    "int32_t": (32, True),
    "uint64_t": (64, False),
    "int64_t": (64, True),
}


def _field(ftype: str, length: int) -> st.SearchStrategy:
    """Any value the wire can carry for one field (NaN and infinities included)."""
    base_type = ftype.split("[")[0]
    if base_type == "char":
        return st.binary(max_size=length)
    if base_type in ("float", "double"):
        base: st.SearchStrategy = st.floats(width=32 if base_type == "float" else 64)
    else:
        bits, signed = _INT_BITS[base_type]
        low, high = (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1) if signed else (0, 2**bits - 1)
        base = st.one_of(st.integers(low, high), st.sampled_from([low, high, 0, 1, VID]))
    return st.lists(base, min_size=length, max_size=length) if length > 1 else base


_TARGETS = {  # mostly addressed to us, so the handlers behind the address check really run
    "target_system": st.sampled_from([VID, VID, VID, 0, 3]),
    "target_component": st.sampled_from([1, 1, 0, 7]),
}


def _message(cls: type) -> st.SearchStrategy:
    # fieldtypes are in declaration order, array_lengths in wire order: orders maps one to the other.
    fields = [
        _TARGETS[name] if name in _TARGETS else _field(t, cls.array_lengths[cls.orders[i]])
        for i, (name, t) in enumerate(zip(cls.fieldnames, cls.fieldtypes, strict=True))
    ]
    return st.tuples(st.just(cls), st.tuples(*fields))


_BATCHES = st.lists(st.one_of(*[_message(cls) for cls in _HANDLED]), min_size=1, max_size=8)


def test_any_handled_message_with_any_field_values_never_breaks_a_handler() -> None:
    """Every message type we handle, with arbitrary (CRC-valid) field values: no handler raises."""
    aircraft = KinematicAircraft()
    endpoint = MavlinkEndpoint(aircraft, VID)
    encoder = M.MAVLink(None, 255, 190)
    answers = Client(endpoint, "fuzz")
    clock = [0.0]

    @settings(max_examples=400, deadline=None)
    @given(batch=_BATCHES)
    @example(batch=[(M.MAVLink_timesync_message, (0, 123))])  # a request (tc1 0): one draw in ten
    def run(batch: list) -> None:
        for cls, values in batch:
            clock[0] += 0.05
            endpoint.receive("fuzz", bytes(cls(*values).pack(encoder)), clock[0])
            aircraft.step(clock[0])
            answers.pump(endpoint.poll(clock[0]))
        assert endpoint.stats.handler_errors == 0

    run()
    kinds = {m.get_type() for m in answers.received}
    assert {
        "COMMAND_ACK",
        "MISSION_ACK",
        "PARAM_VALUE",
        "TIMESYNC",
        "MISSION_COUNT",
        "FILE_TRANSFER_PROTOCOL",
    } <= kinds
