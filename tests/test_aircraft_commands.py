"""Aircraft commands: catapult launch, takeoff, refusals with reasons, mission bookkeeping."""

from __future__ import annotations

import math

import pytest

from vehicle.aircraft import Aircraft
from vehicle.autopilot.track import waypoint_mission
from vehicle.model import AircraftControl, InitialState, MissionItem, MissionItemReached, Mode


def on_catapult() -> Aircraft:
    return Aircraft(InitialState(lat_deg=47.0, lon_deg=8.0, alt_msl_m=400.0, heading_deg=45.0))


def run(ac: Aircraft, seconds: float) -> list:
    events = []
    t = ac.sim_time_s
    for _ in range(round(seconds / 0.1)):
        t += 0.1
        ac.step(t)
        events.extend(ac.drain_events())
    return events


def test_implements_the_protocol() -> None:
    ac: AircraftControl = on_catapult()
    assert ac.mission() == [] and ac.mission_current == 0


def test_sits_on_the_catapult_until_launched() -> None:
    ac = on_catapult()
    run(ac, 10.0)
    s = ac.state()
    assert not s.in_air and not s.armed and s.alt_rel_m == 0.0 and s.airspeed_mps == 0.0
    assert (s.lat_deg, s.lon_deg) == (47.0, 8.0) and ac.sim_time_s == pytest.approx(10.0)
    assert not ac.takeoff().accepted  # not armed
    assert not ac.goto(47.01, 8.0, 100.0).accepted


def test_arm_and_takeoff_launches_climbs_and_loiters_over_the_catapult() -> None:
    ac = on_catapult()
    run(ac, 2.0)
    assert ac.arm(True).accepted and ac.takeoff(80.0).accepted
    s = ac.state()
    assert s.in_air and s.mode == Mode.TAKEOFF
    assert s.alt_rel_m == pytest.approx(3.0, abs=0.1) and s.airspeed_mps == pytest.approx(22.0, abs=0.1)
    assert s.heading_deg == pytest.approx(45.0, abs=0.1)
    run(ac, 90.0)
    s = ac.state()
    assert s.mode == Mode.LOITER and s.alt_rel_m == pytest.approx(80.0, abs=1.5)
    assert math.hypot(s.x_east_m, s.y_north_m) < 1500.0
    assert not ac.arm(False).accepted  # in the air: needs force
    assert ac.arm(False, force=True).accepted


def test_mode_takeoff_when_armed_and_then_auto_flies_the_mission() -> None:
    ac = on_catapult()
    items = waypoint_mission(ac.frame.to_geodetic, 47.0, 8.0, [(1000.0, 1000.0), (2000.0, 0.0)], 100.0)
    assert ac.set_mission(items).accepted
    assert ac.set_mode(Mode.AUTO).accepted  # on the ground, disarmed: just selects AUTO
    assert not ac.state().in_air
    ac.arm(True)
    assert ac.takeoff().accepted  # TKOFF_ALT, then AUTO because AUTO was selected
    events = run(ac, 200.0)
    assert ac.state().mode == Mode.AUTO
    assert [e.seq for e in events if isinstance(e, MissionItemReached)][:1] == [1]


def test_auto_with_a_nav_takeoff_item_launches_from_the_catapult() -> None:
    ac = on_catapult()
    items = [MissionItem(0, 16, 0, lat_deg=47.0, lon_deg=8.0), MissionItem(1, 22, 3, alt_m=60.0)]
    items += waypoint_mission(ac.frame.to_geodetic, 47.0, 8.0, [(1500.0, 1500.0)], 60.0)[1:]
    items[2].seq = 2
    assert ac.set_mission(items).accepted
    ac.arm(True)
    assert ac.set_mode(Mode.AUTO).accepted
    assert ac.state().in_air
    events = run(ac, 120.0)
    assert [e.seq for e in events if isinstance(e, MissionItemReached)] == [1, 2]


def test_refusals_say_why() -> None:
    ac = Aircraft(InitialState(airborne_alt_rel_m=200.0))
    r = ac.set_mode(Mode.AUTO)
    assert not r.accepted and "mission" in r.reason
    r = ac.set_mission([MissionItem(0, 16), MissionItem(1, 16, frame=3, lat_deg=0.0, lon_deg=0.0)])
    assert not r.accepted and "latitude 0" in r.reason
    assert not ac.set_airspeed(80.0).accepted
    assert not ac.set_airspeed(float("nan")).accepted
    assert not ac.set_mission_current(5).accepted
    assert not ac.goto(47.0, 8.0, 1.0).accepted
    assert not ac.goto(123.0, 8.0, 100.0).accepted
    assert not ac.takeoff(1e9).accepted
    assert ac.state().mode == Mode.GUIDED  # nothing changed


def test_set_mission_current_restarts_from_that_item() -> None:
    ac = Aircraft(InitialState(airborne_alt_rel_m=300.0, heading_deg=90.0))
    pts = [(2000.0, 0.0), (2000.0, 2000.0), (-500.0, 300.0)]
    ac.set_mission(waypoint_mission(ac.frame.to_geodetic, 47.0, 8.0, pts, 300.0))
    ac.set_mode(Mode.AUTO)
    assert ac.mission_current == 1 and len(ac.mission()) == 4
    assert ac.set_mission_current(3).accepted and ac.mission_current == 3
    events = run(ac, 120.0)
    assert [e.seq for e in events if isinstance(e, MissionItemReached)] == [3]


def test_params_are_persisted_when_a_path_is_given(tmp_path) -> None:
    path = tmp_path / "params.json"
    ac = Aircraft(InitialState(), params_path=path)
    assert ac.params.set("TURN_RADIUS", 250.0)
    assert Aircraft(InitialState(), params_path=path).params.get("TURN_RADIUS") == 250.0


def test_bad_initial_state_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="out of range"):
        Aircraft(InitialState(lat_deg=99.0))


def test_gliding_into_the_ground_ends_the_flight_where_it_came_down() -> None:
    ac = Aircraft(InitialState(airborne_alt_rel_m=40.0, heading_deg=0.0))
    assert ac.arm(False, force=True).accepted  # motor off: it glides down
    events = run(ac, 120.0)
    s = ac.state()
    assert not s.in_air and not s.armed
    assert any("Ground contact" in getattr(e, "text", "") for e in events)
    assert s.y_north_m > 200.0  # glided north before coming down, reported there
    t = ac.sim_time_s
    run(ac, 5.0)
    assert ac.sim_time_s == pytest.approx(t + 5.0) and ac.state().y_north_m == s.y_north_m
