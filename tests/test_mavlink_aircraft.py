"""Commands and missions through the endpoint on the real JSBSim Aircraft (simulated clock).

From the catapult: arm, NAV_TAKEOFF, DO_REPOSITION (switching to GUIDED), SET_POSITION_TARGET_GLOBAL_INT,
DO_CHANGE_SPEED, RTL, refused disarm in the air; and a mission using every supported item kind
uploaded and read back.
"""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from tests.mavlink_support import Client, of_type
from vehicle.aircraft import Aircraft
from vehicle.mavlink import MavlinkEndpoint
from vehicle.model import InitialState, Mode

M = mavlink2
VID = 4
HOME = (47.0, 8.0, 500.0)


class _Flight:
    def __init__(self) -> None:
        self.aircraft = Aircraft(InitialState(*HOME, heading_deg=0.0))
        self.endpoint = MavlinkEndpoint(self.aircraft, VID)
        self.client = Client(self.endpoint)
        self.t = 0.0

    def command(self, cmd: int, *params: float) -> tuple[int, list]:
        p = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
        got = self.client.exchange(self.client.mav.command_long_encode(VID, 1, cmd, 0, *p), self.t)
        return of_type(got, "COMMAND_ACK")[0].result, got

    def send(self, msg: M.MAVLink_message) -> list:
        return self.client.exchange(msg, self.t)

    def fly(self, seconds: float) -> list:
        got = []
        end = self.t + seconds
        while self.t < end:
            self.t = round(self.t + 0.1, 3)
            self.aircraft.step(self.t)
            got += self.client.exchange(None, self.t)
        return got


def _distance_m(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    north = math.radians(lat2 - lat1) * 6_371_000.0
    east = math.radians(lon2 - lon1) * 6_371_000.0 * math.cos(math.radians(lat1))
    return math.hypot(north, east)


def test_catapult_takeoff_guided_commands_and_rtl() -> None:
    f = _Flight()
    landed = of_type(f.fly(1.1), "EXTENDED_SYS_STATE")[-1]
    assert landed.landed_state == M.MAV_LANDED_STATE_ON_GROUND
    result, got = f.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 120.0)
    assert result == M.MAV_RESULT_FAILED and of_type(got, "STATUSTEXT")[0].text == "arm first"
    assert f.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == M.MAV_RESULT_ACCEPTED
    assert f.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 120.0)[0] == M.MAV_RESULT_ACCEPTED
    got = f.fly(60.0)
    assert f.aircraft.state().alt_rel_m > 90.0
    assert of_type(got, "EXTENDED_SYS_STATE")[-1].landed_state == M.MAV_LANDED_STATE_IN_AIR
    hb = of_type(got, "HEARTBEAT")[-1]
    assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED

    target = (HOME[0] + 0.01, HOME[1] + 0.05)  # ~3.8 km east
    x, y = round(target[0] * 1e7), round(target[1] * 1e7)
    reposition = f.client.mav.command_int_encode(
        VID,
        1,
        M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        M.MAV_CMD_DO_REPOSITION,
        0,
        0,
        -1,
        M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE,
        0,
        0,
        x,
        y,
        150.0,
    )
    assert of_type(f.send(reposition), "COMMAND_ACK")[0].result == M.MAV_RESULT_ACCEPTED
    assert f.aircraft.state().mode == Mode.GUIDED
    s = f.aircraft.state()
    before = _distance_m(s.lat_deg, s.lon_deg, *target)
    got = f.fly(30.0)
    s = f.aircraft.state()
    after = _distance_m(s.lat_deg, s.lon_deg, *target)
    assert after < before - 300.0  # turned and closing on the target
    nav = of_type(got, "NAV_CONTROLLER_OUTPUT")[-1]
    assert nav.wp_dist == pytest.approx(after, abs=120.0)

    second = (HOME[0] - 0.01, HOME[1] - 0.01)
    position_target = f.client.mav.set_position_target_global_int_encode(
        0,
        VID,
        1,
        M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        0b110111111000,
        round(second[0] * 1e7),
        round(second[1] * 1e7),
        150.0,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
    )
    f.send(position_target)
    got = f.fly(2.0)
    s = f.aircraft.state()
    assert of_type(got, "NAV_CONTROLLER_OUTPUT")[-1].wp_dist == pytest.approx(
        _distance_m(s.lat_deg, s.lon_deg, *second), abs=150.0
    )

    assert f.command(M.MAV_CMD_DO_CHANGE_SPEED, 0, 24.0, -1)[0] == M.MAV_RESULT_ACCEPTED
    hud = of_type(f.fly(40.0), "VFR_HUD")[-1]
    assert hud.airspeed == pytest.approx(24.0, abs=2.0)

    result, got = f.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    assert result == M.MAV_RESULT_FAILED and f.aircraft.state().armed  # no disarming in the air
    assert f.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH)[0] == M.MAV_RESULT_ACCEPTED
    hb = of_type(f.fly(1.1), "HEARTBEAT")[-1]
    assert hb.custom_mode == Mode.RTL


def test_mission_with_every_item_kind_roundtrips() -> None:
    f = _Flight()
    lat, lon, _ = HOME
    rel = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    specs = [  # (command, frame, params, lat, lon, alt)
        (M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL, (0, 0, 0, 0), lat, lon, HOME[2]),
        (M.MAV_CMD_NAV_TAKEOFF, rel, (0, 0, 0, 0), 0.0, 0.0, 100.0),
        (M.MAV_CMD_NAV_WAYPOINT, rel, (0, 0, 0, 0), lat + 0.01, lon, 150.0),
        (M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_FRAME_MISSION, (0, 26.0, -1, 0), 0.0, 0.0, 0.0),
        (M.MAV_CMD_NAV_LOITER_TIME, rel, (30.0, 0, 200.0, 0), lat + 0.01, lon + 0.01, 150.0),
        (M.MAV_CMD_NAV_LOITER_TURNS, rel, (2.0, 0, 200.0, 0), lat, lon + 0.01, 150.0),
        (M.MAV_CMD_DO_JUMP, M.MAV_FRAME_MISSION, (2.0, 1.0, 0, 0), 0.0, 0.0, 0.0),
        (M.MAV_CMD_NAV_LOITER_UNLIM, rel, (0, 0, 150.0, 0), lat, lon, 150.0),
        (M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_FRAME_MISSION, (0, 0, 0, 0), 0.0, 0.0, 0.0),
    ]
    got = f.send(f.client.mav.mission_count_encode(VID, 1, len(specs), 0))
    for _ in specs:
        seq = of_type(got, "MISSION_REQUEST_INT")[0].seq
        cmd, frame, params, p_lat, p_lon, alt = specs[seq]
        scale = 1e7 if frame != M.MAV_FRAME_MISSION else 1
        got = f.send(
            f.client.mav.mission_item_int_encode(
                VID, 1, seq, frame, cmd, 0, 1, *params, round(p_lat * scale), round(p_lon * scale), alt
            )
        )
    assert of_type(got, "MISSION_ACK")[0].type == M.MAV_MISSION_ACCEPTED
    count = of_type(f.send(f.client.mav.mission_request_list_encode(VID, 1, 0)), "MISSION_COUNT")[0]
    assert count.count == len(specs)
    for seq in range(1, len(specs)):
        item = of_type(f.send(f.client.mav.mission_request_int_encode(VID, 1, seq, 0)), "MISSION_ITEM_INT")[0]
        cmd, frame, params, p_lat, p_lon, alt = specs[seq]
        assert (item.command, item.param1, item.param2, item.param3, item.z) == (cmd, *params[:3], alt)
        if frame != M.MAV_FRAME_MISSION:
            assert (item.x, item.y) == (round(p_lat * 1e7), round(p_lon * 1e7))
    f.send(f.client.mav.mission_ack_encode(VID, 1, 0, 0))
    current = of_type(f.fly(1.1), "MISSION_CURRENT")[-1]
    assert current.total == len(specs) - 1 and current.mission_state == M.MISSION_STATE_NOT_STARTED
