"""Protocol core against the kinematic STAND-IN aircraft: telemetry, rates, commands, params.

These are unit tests of the pure endpoint (bytes in, bytes out, clock passed in); the real JSBSim
aircraft and real clients are exercised in tests/test_vehicle_live*.py.
"""

from __future__ import annotations

import math
import struct

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from tests.mavlink_support import Client, KinematicAircraft, of_type
from vehicle.mavlink import MavlinkEndpoint
from vehicle.model import Mode

M = mavlink2
FTP_HEADER = struct.Struct("<HBBBBBxI")  # FILE_TRANSFER_PROTOCOL payload header, packed independently


@pytest.fixture
def setup() -> tuple[KinematicAircraft, MavlinkEndpoint, Client]:
    aircraft = KinematicAircraft()
    endpoint = MavlinkEndpoint(aircraft, 7, epoch_unix_s=1_700_000_000.0)
    return aircraft, endpoint, Client(endpoint)


def _run(client: Client, aircraft: KinematicAircraft, t0: float, t1: float, dt: float = 0.02) -> list:
    got = []
    steps = round((t1 - t0) / dt)
    for i in range(1, steps + 1):
        now = t0 + i * dt
        aircraft.step(now)
        got += client.exchange(None, now)
    return got


def _command(client: Client, cmd: int, *params: float) -> M.MAVLink_command_long_message:
    p = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
    return client.mav.command_long_encode(7, 1, cmd, 0, *p)


def _ack(messages: list, cmd: int) -> int:
    acks = [m for m in of_type(messages, "COMMAND_ACK") if m.command == cmd]
    assert len(acks) == 1, messages
    return acks[0].result


def test_default_telemetry_rates(setup) -> None:
    aircraft, _, client = setup
    got = _run(client, aircraft, 0.0, 10.0)
    counts = {name: len(of_type(got, name)) for name in ("HEARTBEAT", "ATTITUDE", "GLOBAL_POSITION_INT")}
    assert 9 <= counts["HEARTBEAT"] <= 11
    assert 48 <= counts["ATTITUDE"] <= 51
    assert 48 <= counts["GLOBAL_POSITION_INT"] <= 51
    for name in (
        "SYS_STATUS",
        "GPS_RAW_INT",
        "VFR_HUD",
        "HOME_POSITION",
        "EXTENDED_SYS_STATE",
        "NAV_CONTROLLER_OUTPUT",
        "MISSION_CURRENT",
        "BATTERY_STATUS",
        "SYSTEM_TIME",
    ):
        assert of_type(got, name), name
    hb = of_type(got, "HEARTBEAT")[-1]
    assert (hb.type, hb.autopilot, hb.get_srcSystem(), hb.get_srcComponent()) == (
        M.MAV_TYPE_FIXED_WING,
        M.MAV_AUTOPILOT_ARDUPILOTMEGA,
        7,
        1,
    )
    nav = of_type(got, "NAV_CONTROLLER_OUTPUT")[-1]
    assert nav.xtrack_error == pytest.approx(1.5)
    pos = of_type(got, "GLOBAL_POSITION_INT")[-1]
    assert pos.relative_alt == 300_000 and pos.hdg == 9000
    assert pos.lon > 8.0 * 1e7  # flew east
    st = of_type(got, "SYSTEM_TIME")[-1]
    assert st.time_unix_usec == pytest.approx((1_700_000_000.0 + st.time_boot_ms / 1000) * 1e6, abs=2e3)


def test_broadcast_encoded_once_for_all_links(setup) -> None:
    aircraft, endpoint, _client = setup
    other = Client(endpoint, link_id="companion")
    aircraft.step(0.01)
    out = endpoint.poll(0.01)
    by_link: dict[object, list[bytes]] = {}
    for link, data in out:
        by_link.setdefault(link, []).append(data)
    assert by_link["gcs"] == by_link["companion"]
    assert all(a is b for a, b in zip(by_link["gcs"], by_link["companion"], strict=True))
    assert other.pump(out)


def test_set_message_interval_is_per_link(setup) -> None:
    _aircraft, endpoint, client = setup
    other = Client(endpoint, link_id="other")
    got = client.exchange(
        _command(client, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 500_000), 0
    )
    assert _ack(got, M.MAV_CMD_SET_MESSAGE_INTERVAL) == M.MAV_RESULT_ACCEPTED
    client.exchange(_command(client, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_VFR_HUD, -1), 0)
    other_got = []
    got = []
    for i in range(1, 501):
        out = endpoint.poll(i * 0.02)
        got += client.pump(out)
        other_got += other.pump(out)
    assert 19 <= len(of_type(got, "ATTITUDE")) <= 21  # 2 Hz over 10 s
    assert not of_type(got, "VFR_HUD")
    assert len(of_type(other_got, "ATTITUDE")) >= 48  # other link keeps the default 5 Hz
    got = client.exchange(_command(client, M.MAV_CMD_SET_MESSAGE_INTERVAL, 99999, 1000), 11)
    assert _ack(got, M.MAV_CMD_SET_MESSAGE_INTERVAL) == M.MAV_RESULT_DENIED
    got = client.exchange(_command(client, M.MAV_CMD_GET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE), 11)
    assert of_type(got, "MESSAGE_INTERVAL")[0].interval_us == 500_000


def test_strict_mode_raises_what_a_handler_raises(setup, monkeypatch) -> None:
    aircraft, _endpoint, client = setup
    monkeypatch.setenv("SWARM_STRICT", "1")

    def broken(mode: object) -> None:
        raise RuntimeError("a bug")

    monkeypatch.setattr(aircraft, "set_mode", broken)
    with pytest.raises(RuntimeError, match="a bug"):
        client.exchange(client.mav.set_mode_encode(7, 1, 15), 0)


@pytest.mark.parametrize("interval_us", [math.inf, -math.inf, math.nan, 2.0**31, 3.4e38, -2.0])
def test_an_interval_beyond_what_can_be_reported_is_refused_and_get_still_answers(setup, interval_us) -> None:
    _aircraft, endpoint, client = setup
    msg_id = M.MAVLINK_MSG_ID_ATTITUDE
    got = client.exchange(_command(client, M.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, interval_us), 0)
    assert _ack(got, M.MAV_CMD_SET_MESSAGE_INTERVAL) == M.MAV_RESULT_DENIED
    got = client.exchange(_command(client, M.MAV_CMD_GET_MESSAGE_INTERVAL, msg_id), 0.1)
    assert _ack(got, M.MAV_CMD_GET_MESSAGE_INTERVAL) == M.MAV_RESULT_ACCEPTED
    assert of_type(got, "MESSAGE_INTERVAL")[0].interval_us == 200_000  # the default 5 Hz kept
    assert endpoint.stats.handler_errors == 0


def test_request_data_stream(setup) -> None:
    aircraft, _endpoint, client = setup
    client.exchange(client.mav.request_data_stream_encode(7, 1, M.MAV_DATA_STREAM_ALL, 0, 0), 0)
    client.exchange(client.mav.request_data_stream_encode(7, 1, M.MAV_DATA_STREAM_POSITION, 20, 1), 0)
    got = _run(client, aircraft, 0.0, 5.0, dt=0.01)
    assert 95 <= len(of_type(got, "GLOBAL_POSITION_INT")) <= 101
    assert not of_type(got, "ATTITUDE") and not of_type(got, "SYS_STATUS")
    assert of_type(got, "HEARTBEAT")  # heartbeat is not a data stream


def test_autopilot_version_both_ways(setup) -> None:
    _, _, client = setup
    for cmd, p1 in (
        (M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION),
        (M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1),
    ):
        got = client.exchange(_command(client, cmd, p1), 0.5)
        assert _ack(got, cmd) == M.MAV_RESULT_ACCEPTED
        version = of_type(got, "AUTOPILOT_VERSION")
        assert len(version) == 1 and version[0].capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        names = [m.get_type() for m in got]
        assert names.index("COMMAND_ACK") < names.index("AUTOPILOT_VERSION")


def test_timesync_answered(setup) -> None:
    _, _, client = setup
    got = client.exchange(client.mav.timesync_encode(0, 123456789), 2.5)
    sync = of_type(got, "TIMESYNC")
    assert len(sync) == 1 and sync[0].ts1 == 123456789 and sync[0].tc1 == 2_500_000_000
    assert not of_type(client.exchange(client.mav.timesync_encode(5, 1), 3.0), "TIMESYNC")


def test_modes_arm_and_refusals(setup) -> None:
    aircraft, _, client = setup
    got = client.exchange(client.mav.set_mode_encode(7, 1, int(Mode.GUIDED)), 0)
    assert _ack(got, M.MAVLINK_MSG_ID_SET_MODE) == M.MAV_RESULT_ACCEPTED
    assert aircraft.state().mode == Mode.GUIDED
    got = client.exchange(_command(client, M.MAV_CMD_DO_SET_MODE, 1, int(Mode.RTL)), 0)
    assert _ack(got, M.MAV_CMD_DO_SET_MODE) == M.MAV_RESULT_ACCEPTED and aircraft.state().mode == Mode.RTL
    got = client.exchange(_command(client, M.MAV_CMD_DO_SET_MODE, 1, 42), 0)  # no ArduPlane mode 42
    assert _ack(got, M.MAV_CMD_DO_SET_MODE) == M.MAV_RESULT_DENIED
    got = client.exchange(_command(client, M.MAV_CMD_DO_SET_MODE, 1, Mode.AUTO), 0)  # no mission
    assert _ack(got, M.MAV_CMD_DO_SET_MODE) == M.MAV_RESULT_FAILED
    assert of_type(got, "STATUSTEXT")[0].text == "no mission"
    got = client.exchange(_command(client, M.MAV_CMD_COMPONENT_ARM_DISARM, 1), 0)
    assert _ack(got, M.MAV_CMD_COMPONENT_ARM_DISARM) == M.MAV_RESULT_ACCEPTED and aircraft.state().armed
    got = client.exchange(_command(client, M.MAV_CMD_COMPONENT_ARM_DISARM, 7), 0)
    assert _ack(got, M.MAV_CMD_COMPONENT_ARM_DISARM) == M.MAV_RESULT_DENIED
    got = client.exchange(_command(client, 31337), 0)
    assert _ack(got, 31337) == M.MAV_RESULT_UNSUPPORTED
    got = client.exchange(_command(client, M.MAV_CMD_NAV_RETURN_TO_LAUNCH), 0)
    assert _ack(got, M.MAV_CMD_NAV_RETURN_TO_LAUNCH) == M.MAV_RESULT_ACCEPTED
    hb = of_type(_run(client, aircraft, 0, 1.1), "HEARTBEAT")[-1]
    assert hb.custom_mode == Mode.RTL and hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED


def test_commands_for_other_systems_ignored(setup) -> None:
    aircraft, _, client = setup
    msg = client.mav.command_long_encode(8, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    assert not of_type(client.exchange(msg, 0), "COMMAND_ACK")
    assert not aircraft.state().armed


def test_own_frames_echoed_back_are_ignored(setup) -> None:
    aircraft, endpoint, _ = setup
    echo = Client(endpoint, link_id="loop", system_id=7)
    echo.mav.srcComponent = 1  # exactly our identity: a routing loop, not a peer
    echo.send(echo.mav.command_long_encode(7, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0), 0)
    assert not of_type(echo.pump(endpoint.poll(0)), "COMMAND_ACK") and not aircraft.state().armed
    companion = Client(endpoint, link_id="companion", system_id=7)
    companion.mav.srcComponent = 191  # same system, companion component: a real peer
    arm = companion.mav.command_long_encode(7, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    assert _ack(companion.exchange(arm, 0), M.MAV_CMD_COMPONENT_ARM_DISARM) == M.MAV_RESULT_ACCEPTED


def test_reposition_and_position_target(setup) -> None:
    aircraft, _, client = setup
    reposition = client.mav.command_int_encode(
        7,
        1,
        M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        M.MAV_CMD_DO_REPOSITION,
        0,
        0,
        -1,
        0,
        0,
        0,
        int(47.01e7),
        int(8.01e7),
        250.0,
    )
    assert _ack(client.exchange(reposition, 0), M.MAV_CMD_DO_REPOSITION) == M.MAV_RESULT_FAILED  # not GUIDED
    reposition.param2 = M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
    assert _ack(client.exchange(reposition, 0), M.MAV_CMD_DO_REPOSITION) == M.MAV_RESULT_ACCEPTED
    assert aircraft.state().mode == Mode.GUIDED and aircraft._target == pytest.approx((47.01, 8.01))
    bad = client.mav.command_int_encode(
        7,
        1,
        M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        M.MAV_CMD_DO_REPOSITION,
        0,
        0,
        -1,
        0,
        0,
        0,
        int(95e7),
        int(8e7),
        250.0,
    )
    assert _ack(client.exchange(bad, 0), M.MAV_CMD_DO_REPOSITION) == M.MAV_RESULT_DENIED
    target = client.mav.set_position_target_global_int_encode(
        0,
        7,
        1,
        M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        0b110111111000,
        int(47.02e7),
        int(8.02e7),
        200.0,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
    )
    client.exchange(target, 0)
    assert aircraft._target == pytest.approx((47.02, 8.02))
    speed = _command(client, M.MAV_CMD_DO_CHANGE_SPEED, 0, 25.0, -1)
    assert _ack(client.exchange(speed, 0), M.MAV_CMD_DO_CHANGE_SPEED) == M.MAV_RESULT_ACCEPTED
    assert aircraft.airspeed_mps == 25.0
    speed = _command(client, M.MAV_CMD_DO_CHANGE_SPEED, 0, 99.0, -1)
    assert _ack(client.exchange(speed, 0), M.MAV_CMD_DO_CHANGE_SPEED) == M.MAV_RESULT_FAILED
    nan_speed = _command(client, M.MAV_CMD_DO_CHANGE_SPEED, 0, -5.0, -1)
    assert _ack(client.exchange(nan_speed, 0), M.MAV_CMD_DO_CHANGE_SPEED) == M.MAV_RESULT_DENIED


def test_params_list_read_set(setup) -> None:
    aircraft, _, client = setup
    client.send(client.mav.param_request_list_encode(7, 1), 0)
    got = []
    for i in range(3):
        got += client.pump(client.endpoint.poll(0.001 * i))
    values = {m.param_id: m for m in of_type(got, "PARAM_VALUE")}
    assert set(values) == {"AIRSPEED_CRUISE", "TURN_RADIUS_M", "WP_RADIUS_M", "GUID_PERIOD_MS"}
    assert values["GUID_PERIOD_MS"].param_type == M.MAV_PARAM_TYPE_INT32
    assert all(m.param_count == 4 for m in values.values())
    got = client.exchange(
        client.mav.param_set_encode(7, 1, b"TURN_RADIUS_M", 450.0, M.MAV_PARAM_TYPE_REAL32), 1
    )
    assert of_type(got, "PARAM_VALUE")[0].param_value == 450.0 and aircraft.params.get("TURN_RADIUS_M") == 450
    got = client.exchange(
        client.mav.param_set_encode(7, 1, b"TURN_RADIUS_M", 1e6, M.MAV_PARAM_TYPE_REAL32), 1
    )
    assert of_type(got, "PARAM_VALUE")[0].param_value == 450.0  # refused: unchanged value echoed
    assert of_type(got, "STATUSTEXT")
    got = client.exchange(client.mav.param_set_encode(7, 1, b"NOPE", 1.0, M.MAV_PARAM_TYPE_REAL32), 1)
    assert not of_type(got, "PARAM_VALUE") and of_type(got, "STATUSTEXT")
    got = client.exchange(client.mav.param_request_read_encode(7, 1, b"", 2), 1)
    assert of_type(got, "PARAM_VALUE")[0].param_id == "WP_RADIUS_M"
    got = client.exchange(client.mav.param_request_read_encode(7, 1, b"AIRSPEED_CRUISE", -1), 1)
    assert of_type(got, "PARAM_VALUE")[0].param_value == 30.0
    nan = client.mav.param_set_encode(7, 1, b"WP_RADIUS_M", math.nan, M.MAV_PARAM_TYPE_REAL32)
    assert of_type(client.exchange(nan, 1), "PARAM_VALUE")[0].param_value == 60.0


def test_param_set_answer_reaches_every_link(setup) -> None:
    _, endpoint, client = setup
    other = Client(endpoint, link_id="other")
    client.send(client.mav.param_set_encode(7, 1, b"WP_RADIUS_M", 80.0, M.MAV_PARAM_TYPE_REAL32), 1.0)
    out = endpoint.poll(1.0)
    for peer in (client, other):
        values = of_type(peer.pump(out), "PARAM_VALUE")
        assert [(v.param_id, v.param_value) for v in values] == [("WP_RADIUS_M", 80.0)]


def test_unencodable_state_costs_messages_not_the_vehicle(setup) -> None:
    aircraft, endpoint, client = setup
    aircraft.step(1.0)
    aircraft.state().lat_deg = math.nan  # e.g. a diverged FDM: int() of NaN fails
    got = client.pump(endpoint.poll(1.0))
    names = {m.get_type() for m in got}
    assert "ATTITUDE" in names and "HEARTBEAT" in names
    assert "GLOBAL_POSITION_INT" not in names and endpoint._telemetry.build_errors >= 2


def test_closed_link_gets_nothing(setup) -> None:
    aircraft, endpoint, _client = setup
    endpoint.close_link("gcs")
    aircraft.step(1.0)
    assert not endpoint.poll(1.0)
    assert endpoint.links == ()


def test_fast_telemetry_encoding_is_byte_identical_to_pymavlink(setup) -> None:
    aircraft, endpoint, _ = setup
    aircraft.step(3.3)
    telemetry = endpoint._telemetry
    telemetry.refresh()
    decoder = M.MAVLink(None, 255, 190)
    for msg_id in telemetry.message_ids():
        data = telemetry.build(msg_id)
        msg = decoder.parse_buffer(data)[0]
        assert msg.get_msgId() == msg_id
        repacker = M.MAVLink(None, 7, 1)
        repacker.seq = msg.get_seq()
        assert bytes(msg.pack(repacker)) == data, msg.get_type()


def test_endpoint_serves_ftp_on_the_asking_link_only(setup) -> None:
    """Wired into the endpoint: addressed requests are answered on their own link, bursts come
    out of poll, requests for another system or component are left alone (no reply at all)."""
    _, endpoint, asking = setup
    other = Client(endpoint, link_id="other")
    ack, nak = M.MAV_FTP_OPCODE_ACK, M.MAV_FTP_OPCODE_NAK
    path = b"@PARAM/param.pck"

    def request(
        seq: int, opcode: int, data: bytes = b"", target: tuple[int, int] = (7, 1)
    ) -> M.MAVLink_message:
        payload = (FTP_HEADER.pack(seq, 0, opcode, len(data), 0, 0, 0) + data).ljust(251, b"\x00")
        return asking.mav.file_transfer_protocol_encode(0, *target, list(payload))

    def replies(client: Client, out: list) -> list[tuple[int, ...]]:
        got = of_type(client.pump(out), "FILE_TRANSFER_PROTOCOL")
        return [FTP_HEADER.unpack_from(bytes(m.payload)) for m in got]

    asking.send(request(1, M.MAV_FTP_OPCODE_OPENFILERO, path), 1.0)
    out = list(endpoint.poll(1.0))
    assert [r[:3] for r in replies(asking, out)] == [(2, 0, ack)] and not replies(other, out)
    asking.send(request(2, M.MAV_FTP_OPCODE_BURSTREADFILE), 1.0)
    out = list(endpoint.poll(1.0))
    (packet,) = replies(asking, out)
    assert packet[:3] == (3, 0, ack) and packet[5] == 1 and not replies(other, out)  # whole file, complete
    for target in ((8, 1), (7, 191)):
        asking.send(request(3, M.MAV_FTP_OPCODE_OPENFILERO, path, target), 2.0)
        assert not replies(asking, list(endpoint.poll(2.0)))
    asking.send(request(4, M.MAV_FTP_OPCODE_CREATEFILE, path), 3.0)
    assert [r[2] for r in replies(asking, list(endpoint.poll(3.0)))] == [nak]  # refused at once
    assert endpoint.stats.handler_errors == 0


def test_a_handler_that_raises_is_counted_and_named_and_the_aircraft_still_serves(setup, monkeypatch) -> None:
    aircraft, endpoint, client = setup

    def broken(mode: Mode) -> None:
        raise RuntimeError("mode table corrupt")

    monkeypatch.delenv("SWARM_STRICT", raising=False)  # flight behaviour: counted, not raised
    monkeypatch.setattr(aircraft, "set_mode", broken)
    client.send(_command(client, M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 5), 1.0)
    assert not of_type(client.exchange(None, 1.0), "COMMAND_ACK")
    assert endpoint.stats.handler_errors == 1
    assert endpoint.stats.last_handler_error == "COMMAND_LONG: RuntimeError('mode table corrupt')"
    client.send(_command(client, M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION), 2.0)
    assert _ack(client.exchange(None, 2.0), M.MAV_CMD_REQUEST_MESSAGE) == M.MAV_RESULT_ACCEPTED
