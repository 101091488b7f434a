"""The JSBSim-free KinematicAircraft behind a real MavlinkEndpoint, driven by bytes with explicit now_s.

Catapult launch + mission (every waypoint reached in order), an airborne GUIDED start holding
heading and altitude (also in wind), turns at the commanded radius and at the bank limit, speed
changes, ground contact, the same events as the JSBSim Aircraft, and determinism.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from tests.mavlink_support import Client, of_type
from vehicle.aircraft import Aircraft
from vehicle.autopilot.lateral import GRAVITY_MPS2
from vehicle.autopilot.track import fit_circle
from vehicle.kinematic import STEP_HZ, KinematicAircraft
from vehicle.mavlink import MavlinkEndpoint
from vehicle.mavlink.commands import ARM_FORCE_MAGIC
from vehicle.model import CommandResult, InitialState, MissionItem, Mode, StatusText, VehicleState

M = mavlink2
VID = 5
HOME = (47.0, 8.0, 500.0)
REL = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


class Flight:
    """One KinematicAircraft, its endpoint and a pymavlink client on the simulated clock `t`."""

    def __init__(self, initial: InitialState) -> None:
        self.aircraft = KinematicAircraft(initial)
        self.endpoint = MavlinkEndpoint(self.aircraft, VID)
        self.client = Client(self.endpoint)
        self.t = 0.0
        self.samples: list[VehicleState] = []
        self.reached: list[tuple[int, VehicleState]] = []  # (seq, state when MISSION_ITEM_REACHED came)

    def send(self, msg: M.MAVLink_message) -> list:
        return self.client.exchange(msg, self.t)

    def command(self, cmd: int, *params: float) -> int:
        p = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
        got = self.send(self.client.mav.command_long_encode(VID, 1, cmd, 0, *p))
        return of_type(got, "COMMAND_ACK")[0].result

    def set_mode(self, mode: Mode) -> int:
        return self.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, int(mode))

    def upload(self, specs: list[tuple[int, float, float, float]]) -> None:
        """Items (command, lat, lon, alt above home) after a home item, through the mission protocol."""
        items = [(M.MAV_CMD_NAV_WAYPOINT, *HOME[:2], 0.0), *specs]
        got = self.send(self.client.mav.mission_count_encode(VID, 1, len(items), 0))
        for _ in items:
            seq = of_type(got, "MISSION_REQUEST_INT")[0].seq
            cmd, lat, lon, alt = items[seq]
            got = self.send(
                self.client.mav.mission_item_int_encode(
                    VID, 1, seq, REL, cmd, 0, 1, 0, 0, 0, 0, round(lat * 1e7), round(lon * 1e7), alt
                )
            )
        assert of_type(got, "MISSION_ACK")[0].type == M.MAV_MISSION_ACCEPTED

    def fly(self, seconds: float, dt: float = 0.1, until_seq: int | None = None) -> list:
        """Step aircraft and endpoint; keep every distinct state and where each item was reached."""
        got: list = []
        end = self.t + seconds
        while self.t < end - 1e-9:
            self.t = round(self.t + dt, 6)
            self.aircraft.step(self.t)
            s = self.aircraft.state()
            if not self.samples or s is not self.samples[-1]:
                self.samples.append(s)
            new = self.client.exchange(None, self.t)
            got += new
            self.reached += [(m.seq, s) for m in of_type(new, "MISSION_ITEM_REACHED")]
            if until_seq is not None and any(seq == until_seq for seq, _ in self.reached):
                break
        return got


def texts(got: list) -> list[str]:
    return [m.text for m in of_type(got, "STATUSTEXT")]


def local(f: Flight, lat: float, lon: float) -> tuple[float, float]:
    return f.aircraft.frame.to_local(lat, lon)


def test_catapult_launch_and_mission_reaches_every_waypoint_in_order() -> None:
    f = Flight(InitialState(*HOME, heading_deg=0.0))
    got = f.fly(1.1)
    assert of_type(got, "EXTENDED_SYS_STATE")[-1].landed_state == M.MAV_LANDED_STATE_ON_GROUND
    s = f.aircraft.state()
    assert not s.in_air and not s.armed and s.alt_rel_m == 0.0 and (s.lat_deg, s.lon_deg) == HOME[:2]
    lat, lon, _ = HOME
    wps = [(lat + 0.02, lon), (lat + 0.02, lon + 0.03), (lat, lon + 0.03), (lat - 0.005, lon + 0.01)]
    f.upload(
        [(M.MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 80.0), *((M.MAV_CMD_NAV_WAYPOINT, a, b, 150.0) for a, b in wps)]
    )
    assert f.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert f.set_mode(Mode.AUTO) == M.MAV_RESULT_ACCEPTED
    got = f.fly(600.0, until_seq=5)
    reached = [m.seq for m in of_type(got, "MISSION_ITEM_REACHED")]
    assert reached == [1, 2, 3, 4, 5]
    said = texts(f.client.received)[-6:]
    assert said[:4] == ["Armed", "Takeoff to 80 m", "Catapult launch", "Mode AUTO"]
    assert said[4].startswith("Takeoff complete at") and said[5] == "Mission complete, loitering"
    hb = of_type(got, "HEARTBEAT")[-1]
    assert hb.custom_mode == Mode.AUTO and hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert of_type(got, "EXTENDED_SYS_STATE")[-1].landed_state == M.MAV_LANDED_STATE_IN_AIR
    assert of_type(got, "GLOBAL_POSITION_INT")[-1].relative_alt == pytest.approx(150_000, abs=3_000)
    climb = [s for s in f.samples if s.in_air and s.time_s < 20.0]
    assert climb[0].alt_rel_m < 10.0 and all(b.alt_rel_m > a.alt_rel_m for a, b in itertools.pairwise(climb))
    # each waypoint is reached where the autopilot says: on its corner arc, the last one on arrival
    assert [seq for seq, _ in f.reached] == reached
    for (a, b), (_, at), limit_m in zip(wps, f.reached[1:], (200.0, 200.0, 200.0, 60.0), strict=True):
        x, y = local(f, a, b)
        assert math.hypot(at.x_east_m - x, at.y_north_m - y) < limit_m
    assert 0.9 < f.aircraft.state().battery_remaining < 1.0


def _course_deg(s: VehicleState) -> float:
    return math.degrees(math.atan2(s.ve_mps, s.vn_mps)) % 360.0


@pytest.mark.parametrize("wind_ned", [(0.0, 0.0, 0.0), (3.0, -4.0, 0.0)])
def test_airborne_start_in_guided_holds_heading_and_altitude(wind_ned: tuple[float, float, float]) -> None:
    f = Flight(InitialState(*HOME, heading_deg=60.0, airborne_alt_rel_m=250.0, speed_mps=28.0))
    f.aircraft.set_wind_ned(*wind_ned)
    got = f.fly(120.0)
    hb = of_type(got, "HEARTBEAT")[-1]
    assert hb.custom_mode == Mode.GUIDED and hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    ux, uy = math.sin(math.radians(60.0)), math.cos(math.radians(60.0))
    for s in f.samples:
        assert s.in_air and abs(s.alt_rel_m - 250.0) < 1.0 and abs(s.airspeed_mps - 28.0) < 0.3
        # on the course line of the start (the wind, set after it, blows it off by a few metres first)
        assert abs(s.x_east_m * uy - s.y_north_m * ux) < (10.0 if s.time_s < 40.0 else 1.0)
    last = f.samples[-1]
    assert _course_deg(last) == pytest.approx(60.0, abs=0.3)
    crab_deg = math.degrees(math.asin((wind_ned[1] * uy - wind_ned[0] * ux) / 28.0))  # wind across the track
    assert last.heading_deg == pytest.approx(60.0 - crab_deg, abs=0.5)
    ground_mps = math.hypot(last.ve_mps, last.vn_mps)
    assert last.x_east_m * ux + last.y_north_m * uy == pytest.approx(ground_mps * 120.0, rel=0.02)
    assert (last.lat_deg, last.lon_deg) == pytest.approx(
        f.aircraft.frame.to_geodetic(last.x_east_m, last.y_north_m)
    )
    pos = of_type(got, "GLOBAL_POSITION_INT")[-1]
    assert pos.lat == pytest.approx(last.lat_deg * 1e7, abs=2)
    assert pos.alt == pytest.approx(750_000, abs=1_000)
    assert abs(of_type(got, "ATTITUDE")[-1].roll) < 0.01
    assert of_type(got, "NAV_CONTROLLER_OUTPUT")[-1].nav_bearing == pytest.approx(60, abs=1)
    assert 0.0 < last.throttle < 1.0 and last.battery_current_a > 0.0 and last.battery_remaining < 1.0


def _radii_m(samples: list[VehicleState]) -> list[float]:
    """Turn radius between consecutive states: ground distance / change of course."""
    out = []
    for a, b in itertools.pairwise(samples):
        turn = math.radians((_course_deg(b) - _course_deg(a) + 180.0) % 360.0 - 180.0)
        if abs(turn) > 1e-3:
            out.append(math.hypot(b.x_east_m - a.x_east_m, b.y_north_m - a.y_north_m) / abs(turn))
    return out


def test_a_corner_is_flown_at_the_turn_radius() -> None:
    f = Flight(InitialState(*HOME, heading_deg=90.0, airborne_alt_rel_m=300.0))
    wps = [f.aircraft.frame.to_geodetic(x, y) for x, y in ((3000.0, 0.0), (3000.0, -3000.0))]
    f.upload([(M.MAV_CMD_NAV_WAYPOINT, a, b, 300.0) for a, b in wps])
    assert f.set_mode(Mode.AUTO) == M.MAV_RESULT_ACCEPTED
    f.fly(300.0, until_seq=2)
    assert [seq for seq, _ in f.reached] == [1, 2]
    # the arc of radius 300 m from (2700, 0) to (3000, -300), centre (2700, -300): its middle part
    arc = [s for s in f.samples if s.x_east_m > 2760.0 and s.y_north_m > -240.0 and s.time_s < 150.0]
    assert len(arc) > 10
    cx, cy, radius = fit_circle([s.x_east_m for s in arc], [s.y_north_m for s in arc])
    assert radius == pytest.approx(300.0, abs=10.0) and math.hypot(cx - 2700.0, cy + 300.0) < 15.0
    assert max(abs(math.degrees(s.roll_rad)) for s in f.samples) <= 30.0 + 1e-9


def test_a_radius_below_the_bank_limit_is_flown_at_the_bank_limit() -> None:
    f = Flight(InitialState(*HOME, heading_deg=90.0, airborne_alt_rel_m=300.0))
    got = f.send(f.client.mav.param_set_encode(VID, 1, b"TURN_RADIUS", 80.0, M.MAV_PARAM_TYPE_REAL32))
    assert of_type(got, "PARAM_VALUE")[0].param_value == 80.0
    wps = [f.aircraft.frame.to_geodetic(x, y) for x, y in ((1500.0, 0.0), (1500.0, 2000.0))]
    f.upload([(M.MAV_CMD_NAV_WAYPOINT, a, b, 300.0) for a, b in wps])
    assert f.set_mode(Mode.AUTO) == M.MAV_RESULT_ACCEPTED
    f.fly(200.0, until_seq=2)
    limit_m = 30.0**2 / (GRAVITY_MPS2 * math.tan(math.radians(30.0)))  # 159 m
    radii = _radii_m(f.samples)
    assert min(radii) > 0.95 * limit_m and min(radii) < 1.1 * limit_m  # as tight as the bank allows
    assert max(abs(s.roll_rad) for s in f.samples) == pytest.approx(math.radians(30.0), abs=1e-6)


def test_set_airspeed_changes_the_speed_and_holds_the_altitude() -> None:
    f = Flight(InitialState(*HOME, heading_deg=0.0, airborne_alt_rel_m=300.0))
    assert f.command(M.MAV_CMD_DO_CHANGE_SPEED, 0, 50.0, -1) == M.MAV_RESULT_FAILED  # above AIRSPEED_MAX
    for speed in (24.0, 34.0):
        start = len(f.samples)
        assert f.command(M.MAV_CMD_DO_CHANGE_SPEED, 0, speed, -1) == M.MAV_RESULT_ACCEPTED
        hud = of_type(f.fly(40.0), "VFR_HUD")[-1]
        assert hud.airspeed == pytest.approx(speed, abs=0.3) and hud.alt == pytest.approx(800.0, abs=1.0)
        assert all(abs(s.alt_rel_m - 300.0) < 4.0 for s in f.samples[start:])
    assert f.aircraft.nav_status().airspeed_error_mps == pytest.approx(0.0, abs=0.3)


def test_ground_contact_ends_the_flight() -> None:
    f = Flight(InitialState(*HOME, heading_deg=0.0, airborne_alt_rel_m=60.0))
    assert f.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0) == M.MAV_RESULT_FAILED  # in the air: needs force
    assert f.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, ARM_FORCE_MAGIC) == M.MAV_RESULT_ACCEPTED
    got = f.fly(120.0)
    s = f.aircraft.state()
    assert not s.in_air and not s.armed and s.alt_rel_m == 0.0 and s.y_north_m > 300.0  # glided north
    assert "Ground contact: flight ended" in texts(f.client.received)
    assert of_type(got, "EXTENDED_SYS_STATE")[-1].landed_state == M.MAV_LANDED_STATE_ON_GROUND
    assert f.aircraft.goto(*HOME[:2], 100.0).reason == "not flying: take off first"


Script = dict[int, Callable[[], CommandResult]]  # 0.1 s tick -> a command given before that step


def _mission_then_rtl(ac: Aircraft | KinematicAircraft) -> Script:
    """AUTO from the catapult through NAV_TAKEOFF and two waypoints, RTL at 150 s."""
    lat, lon, alt = HOME
    items = [MissionItem(0, 16, 0, lat_deg=lat, lon_deg=lon, alt_m=alt), MissionItem(1, 22, 3, alt_m=100.0)]
    for seq, (a, b) in enumerate([(lat + 0.015, lon), (lat + 0.015, lon + 0.02)], start=2):
        items.append(MissionItem(seq, 16, 3, lat_deg=a, lon_deg=b, alt_m=150.0))
    return {
        0: lambda: ac.set_mission(items),
        1: lambda: ac.arm(True),
        2: lambda: ac.set_mode(Mode.AUTO),
        1500: lambda: ac.set_mode(Mode.RTL),
    }


def _modes(ac: Aircraft | KinematicAircraft) -> Script:
    """TAKEOFF selected on the catapult, then arming launches; goto, CRUISE, LOITER, FBWA later."""
    return {
        0: lambda: ac.set_mode(Mode.TAKEOFF),
        1: lambda: ac.arm(True),
        600: lambda: ac.goto(*ac.frame.to_geodetic(1500.0, 500.0), 140.0),
        1000: lambda: ac.set_mode(Mode.CRUISE),
        1200: lambda: ac.set_mode(Mode.LOITER),
        1500: lambda: ac.set_airspeed(25.0),
        1800: lambda: ac.set_mode(Mode.FBWA),
    }


@pytest.mark.parametrize("script", [_mission_then_rtl, _modes])
def test_the_same_events_as_the_jsbsim_aircraft(
    script: Callable[[Aircraft | KinematicAircraft], Script],
) -> None:
    """Every StatusText and MissionItemReached of Aircraft, in order, within 2 s of its time."""
    runs = []
    for cls in (KinematicAircraft, Aircraft):
        ac = cls(InitialState(*HOME, heading_deg=20.0))
        commands = script(ac)
        events: list[tuple[str, float]] = []
        for i in range(2001):  # 200 s at 10 Hz
            if i in commands:
                assert commands[i]().accepted
            ac.step(i * 0.1)
            for e in ac.drain_events():
                events.append((e.text if isinstance(e, StatusText) else f"reached {e.seq}", ac.sim_time_s))
        runs.append(events)
    kin, real = runs
    assert [text for text, _ in kin] == [text for text, _ in real]
    assert [t for _, t in kin] == pytest.approx([t for _, t in real], abs=2.0)
    assert len(kin) >= 6


def _trajectory(heading_deg: float = 30.0, steps: tuple[float, ...] = (0.05, 0.2)) -> list[tuple]:
    ac = KinematicAircraft(InitialState(*HOME, heading_deg=heading_deg))
    ac.set_wind_ned(1.0, 4.0, 0.0)
    lat, lon, alt = HOME
    wps = [(lat + 0.01, lon + 0.01), (lat, lon + 0.02)]
    items = [MissionItem(0, 16, 0, lat_deg=lat, lon_deg=lon, alt_m=alt)]
    items += [MissionItem(k, 16, 3, lat_deg=a, lon_deg=b, alt_m=120.0) for k, (a, b) in enumerate(wps, 1)]
    ac.set_mission(items)
    ac.arm(True)
    ac.set_mode(Mode.AUTO)
    ac.takeoff(120.0)
    out, t = [], 0.0
    for i in range(1500):
        t += steps[i % len(steps)]
        ac.step(t)
        if i == 700:
            ac.set_airspeed(27.0)
        s = ac.state()
        out.append((s.time_s, s.lat_deg, s.lon_deg, s.alt_msl_m, s.vn_mps, s.ve_mps, s.roll_rad, s.throttle))
    return out


def test_the_same_inputs_give_the_same_trajectory() -> None:
    first = _trajectory()
    assert first[-1][3] > HOME[2] + 100.0  # it really flew
    assert first == _trajectory()  # bit for bit
    other = _trajectory(heading_deg=30.01)  # negative control: the comparison can fail
    assert max(abs(a[1] - b[1]) + abs(a[2] - b[2]) for a, b in zip(first, other, strict=True)) > 1e-7


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(0.01, 3.0), min_size=1, max_size=40))
def test_the_trajectory_does_not_depend_on_how_the_clock_is_cut(increments: list[float]) -> None:
    """step(now_s) advances whole steps of 1/STEP_HZ: any sequence of now_s ends in the same state."""
    a = KinematicAircraft(InitialState(*HOME, heading_deg=10.0, airborne_alt_rel_m=200.0))
    b = KinematicAircraft(InitialState(*HOME, heading_deg=10.0, airborne_alt_rel_m=200.0))
    for ac in (a, b):
        ac.goto(*ac.frame.to_geodetic(800.0, 600.0), 220.0)
    t = 0.0
    for dt in increments:
        t += dt
        a.step(t)
    b.step(t)
    assert a.sim_time_s == b.sim_time_s == pytest.approx(math.floor(t * STEP_HZ + 1e-9) / STEP_HZ)
    assert a.state() == b.state()
