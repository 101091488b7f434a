"""Mission protocol state machine against the kinematic STAND-IN aircraft (pure core, no sockets)."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from tests.mavlink_support import Client, KinematicAircraft, of_type
from vehicle.mavlink import MavlinkEndpoint
from vehicle.mavlink.mission import MAX_RETRIES, RETRY_S
from vehicle.model import Mode

M = mavlink2
WAYPOINTS = [(47.0, 8.0), (47.0, 8.02), (47.01, 8.02)]  # seq 0 is the home placeholder


@pytest.fixture
def setup() -> tuple[KinematicAircraft, MavlinkEndpoint, Client]:
    aircraft = KinematicAircraft()
    endpoint = MavlinkEndpoint(aircraft, 3)
    return aircraft, endpoint, Client(endpoint)


def _item(
    client: Client, seq: int, lat: float, lon: float, cmd: int = M.MAV_CMD_NAV_WAYPOINT, mtype: int = 0
):
    return client.mav.mission_item_int_encode(
        3,
        1,
        seq,
        M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        cmd,
        0,
        1,
        0,
        0,
        0,
        0,
        int(lat * 1e7),
        int(lon * 1e7),
        300.0,
        0,
    )


def _upload(client: Client, points=WAYPOINTS, now: float = 0.0) -> list:
    got = client.exchange(client.mav.mission_count_encode(3, 1, len(points), 0), now)
    for _ in range(len(points)):
        request = of_type(got, "MISSION_REQUEST_INT")
        assert len(request) == 1, got
        seq = request[0].seq
        got = client.exchange(_item(client, seq, *points[seq]), now)
    return got


def test_upload_download_roundtrip(setup) -> None:
    aircraft, _, client = setup
    got = _upload(client)
    ack = of_type(got, "MISSION_ACK")
    assert len(ack) == 1 and ack[0].type == M.MAV_MISSION_ACCEPTED and ack[0].target_system == 255
    flat = [c for i in aircraft.mission() for c in (i.lat_deg, i.lon_deg)]
    assert flat == pytest.approx([c for p in WAYPOINTS for c in p])
    assert aircraft.mission()[1].frame == M.MAV_FRAME_GLOBAL_RELATIVE_ALT
    got = client.exchange(client.mav.mission_request_list_encode(3, 1, 0), 1)
    assert of_type(got, "MISSION_COUNT")[0].count == 3
    items = []
    for seq in range(3):
        got = client.exchange(client.mav.mission_request_int_encode(3, 1, seq, 0), 1)
        items += of_type(got, "MISSION_ITEM_INT")
    assert [i.seq for i in items] == [0, 1, 2]
    assert items[0].frame == M.MAV_FRAME_GLOBAL and items[0].z == pytest.approx(400.0)  # home, MSL
    assert items[2].x == int(47.01e7) and items[2].y == int(8.02e7)
    got = client.exchange(client.mav.mission_request_encode(3, 1, 1, 0), 1)  # the old float form
    assert of_type(got, "MISSION_ITEM")[0].y == pytest.approx(8.02)
    client.exchange(client.mav.mission_ack_encode(3, 1, 0, 0), 1)
    got = client.exchange(client.mav.mission_request_int_encode(3, 1, 1, 0), 1)
    assert of_type(got, "MISSION_ACK")[0].type == M.MAV_MISSION_ERROR  # download is over


def test_float_items_accepted(setup) -> None:
    aircraft, _, client = setup
    client.exchange(client.mav.mission_count_encode(3, 1, 2, 0), 0)
    for seq, (lat, lon) in enumerate(WAYPOINTS[:2]):
        got = client.exchange(
            client.mav.mission_item_encode(
                3,
                1,
                seq,
                M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                M.MAV_CMD_NAV_WAYPOINT,
                0,
                1,
                0,
                0,
                0,
                0,
                lat,
                lon,
                100,
            ),
            0,
        )
    assert of_type(got, "MISSION_ACK")[0].type == M.MAV_MISSION_ACCEPTED
    assert aircraft.mission()[1].lon_deg == pytest.approx(8.02)


def test_retries_then_cancel(setup) -> None:
    aircraft, _endpoint, client = setup
    got = client.exchange(client.mav.mission_count_encode(3, 1, 3, 0), 0)
    requests = of_type(got, "MISSION_REQUEST_INT")
    t = 0.0
    while not of_type(got, "MISSION_ACK") and t < 20:
        t += 0.25  # exact in binary, so the retry instants are exact
        got = client.exchange(None, t)
        requests += of_type(got, "MISSION_REQUEST_INT")
    assert len(requests) == 1 + MAX_RETRIES and all(r.seq == 0 for r in requests)
    assert of_type(got, "MISSION_ACK")[0].type == M.MAV_MISSION_OPERATION_CANCELLED
    assert t == pytest.approx(RETRY_S * (MAX_RETRIES + 1), abs=1e-9)
    assert aircraft.mission() == []  # old mission untouched


def test_retry_resumes_after_lost_item(setup) -> None:
    aircraft, _, client = setup
    client.exchange(client.mav.mission_count_encode(3, 1, 3, 0), 0)
    client.exchange(_item(client, 0, *WAYPOINTS[0]), 0)  # answer seq 0; seq 1 "lost"
    got = client.exchange(None, 0.5)
    assert not of_type(got, "MISSION_REQUEST_INT")
    got = client.exchange(None, 1.1)
    assert [r.seq for r in of_type(got, "MISSION_REQUEST_INT")] == [1]
    got = client.exchange(_item(client, 0, *WAYPOINTS[0]), 1.2)  # a late duplicate is ignored
    assert not of_type(got, "MISSION_ACK")
    got = client.exchange(_item(client, 2, *WAYPOINTS[2]), 1.2)  # out of order: re-requested
    assert [r.seq for r in of_type(got, "MISSION_REQUEST_INT")] == [1]
    client.exchange(_item(client, 1, *WAYPOINTS[1]), 1.3)
    got = client.exchange(_item(client, 2, *WAYPOINTS[2]), 1.3)
    assert of_type(got, "MISSION_ACK")[0].type == M.MAV_MISSION_ACCEPTED
    assert len(aircraft.mission()) == 3


@pytest.mark.parametrize(
    ("seq1", "error"),
    [
        (lambda c: _item(c, 1, 95.0, 8.0), M.MAV_MISSION_INVALID_PARAM5_X),
        (lambda c: _item(c, 1, 47.0, 200.0), M.MAV_MISSION_INVALID_PARAM6_Y),
        (lambda c: _item(c, 1, 47.0, 8.0, cmd=M.MAV_CMD_DO_DIGICAM_CONTROL), M.MAV_MISSION_UNSUPPORTED),
        (
            lambda c: c.mav.mission_item_int_encode(
                3, 1, 1, M.MAV_FRAME_LOCAL_NED, 16, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0
            ),
            M.MAV_MISSION_UNSUPPORTED_FRAME,
        ),
    ],
)
def test_bad_items_nacked(setup, seq1, error) -> None:
    aircraft, _, client = setup
    client.exchange(client.mav.mission_count_encode(3, 1, 3, 0), 0)
    client.exchange(_item(client, 0, *WAYPOINTS[0]), 0)
    got = client.exchange(seq1(client), 0)
    assert of_type(got, "MISSION_ACK")[0].type == error
    assert aircraft.mission() == []


def test_rally_type_echoed_and_refused(setup) -> None:
    """Rally points are not stored (the fence is: tests/test_geofence_vehicle.py)."""
    _, _, client = setup
    got = client.exchange(client.mav.mission_count_encode(3, 1, 2, M.MAV_MISSION_TYPE_RALLY), 0)
    ack = of_type(got, "MISSION_ACK")[0]
    assert (ack.type, ack.mission_type) == (M.MAV_MISSION_UNSUPPORTED, M.MAV_MISSION_TYPE_RALLY)
    got = client.exchange(client.mav.mission_request_list_encode(3, 1, M.MAV_MISSION_TYPE_RALLY), 0)
    count = of_type(got, "MISSION_COUNT")[0]
    assert (count.count, count.mission_type) == (0, M.MAV_MISSION_TYPE_RALLY)


def test_second_uploader_denied(setup) -> None:
    _aircraft, endpoint, client = setup
    other = Client(endpoint, link_id="other", system_id=200)
    client.exchange(client.mav.mission_count_encode(3, 1, 3, 0), 0)
    got = other.exchange(other.mav.mission_count_encode(3, 1, 2, 0), 0)
    assert of_type(got, "MISSION_ACK")[0].type == M.MAV_MISSION_DENIED


def test_clear_set_current_and_items_reached(setup) -> None:
    aircraft, _, client = setup
    _upload(client)
    got = client.exchange(client.mav.mission_set_current_encode(3, 1, 2), 0)
    assert of_type(got, "MISSION_CURRENT")[0].seq == 2
    got = client.exchange(client.mav.mission_set_current_encode(3, 1, 9), 0)
    assert of_type(got, "STATUSTEXT") and aircraft.mission_current == 2
    client.exchange(client.mav.mission_set_current_encode(3, 1, 1), 0)
    start = client.mav.command_long_encode(3, 1, M.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0)
    got = client.exchange(start, 0)
    assert (
        of_type(got, "COMMAND_ACK")[0].result == M.MAV_RESULT_ACCEPTED and aircraft.state().mode == Mode.AUTO
    )
    reached: list[int] = []
    t = 0.0
    while len(reached) < 1 and t < 200:
        t += 0.1
        aircraft.step(t)
        reached += [m.seq for m in of_type(client.exchange(None, t), "MISSION_ITEM_REACHED")]
    assert reached == [1]
    current = of_type(client.exchange(None, t + 1.0), "MISSION_CURRENT")[0]
    assert (current.seq, current.total, current.mission_state) == (2, 2, M.MISSION_STATE_ACTIVE)
    got = client.exchange(client.mav.mission_clear_all_encode(3, 1, 0), t + 1)
    assert of_type(got, "MISSION_ACK")[0].type == M.MAV_MISSION_ACCEPTED and aircraft.mission() == []
    got = client.exchange(client.mav.mission_request_list_encode(3, 1, 0), t + 1)
    assert of_type(got, "MISSION_COUNT")[0].count == 1  # home only
