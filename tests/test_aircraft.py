"""The whole aircraft (real JSBSim + autopilot) flying modes and missions on a simulated clock."""

from __future__ import annotations

import math

import pytest

from vehicle.aircraft import Aircraft
from vehicle.autopilot.track import Segment, fit_circle, ideal_route, nearest, waypoint_mission
from vehicle.model import InitialState, MissionItem, MissionItemReached, Mode, StatusText
from vehicle.properties import Prop


def airborne(**kw) -> Aircraft:
    return Aircraft(InitialState(airborne_alt_rel_m=kw.pop("alt", 300.0), heading_deg=90.0, **kw))


def fly(ac: Aircraft, seconds: float, dt: float = 0.1, until=None) -> list:
    """Step the clock; collect (t, state) and events; stop early when `until(events)` says so."""
    samples, events = [], []
    t = ac.sim_time_s
    end = t + seconds
    while t < end - 1e-9:
        t += dt
        ac.step(t)
        samples.append(ac.state())
        events.extend(ac.drain_events())
        if until is not None and until(events):
            break
    return [samples, events]


def reached(events) -> list[int]:
    return [e.seq for e in events if isinstance(e, MissionItemReached)]


def test_airborne_start_is_trimmed_level_flight_in_guided() -> None:
    ac = airborne()
    s = ac.state()
    assert s.in_air and s.armed and s.mode == Mode.GUIDED
    assert s.alt_rel_m == pytest.approx(300.0, abs=0.01) and s.airspeed_mps == pytest.approx(30.0, abs=0.05)
    samples, _ = fly(ac, 60.0)
    assert all(abs(x.alt_rel_m - 300.0) < 1.0 for x in samples)
    assert all(abs(x.y_north_m) < 1.0 for x in samples)  # holds the heading (east)
    assert samples[-1].x_east_m == pytest.approx(1800.0, rel=0.01)
    assert ac.sim_time_s == pytest.approx(60.0, abs=1e-6)


def test_square_mission_flies_tangent_arcs_and_reports_each_waypoint() -> None:
    ac = airborne()
    pts = [(1500.0, 0.0), (1500.0, 1500.0), (0.0, 1500.0)]
    assert ac.set_mission(waypoint_mission(ac.frame.to_geodetic, 47.0, 8.0, pts, 300.0)).accepted
    assert ac.set_mode(Mode.AUTO).accepted
    route = ideal_route([(0.0, 0.0), *pts], 300.0)
    samples, events = fly(ac, 300.0, until=lambda ev: 3 in reached(ev))
    assert reached(events) == [1, 2, 3]
    xtrack_line, xtrack_arc = [], []
    for s in samples:
        idx, dist = nearest(route, s.x_east_m, s.y_north_m)
        (xtrack_line if isinstance(route[idx], Segment) else xtrack_arc).append(dist)
    assert math.sqrt(sum(d * d for d in xtrack_line) / len(xtrack_line)) < 2.0
    assert max(xtrack_arc) < 6.0
    assert max(abs(s.alt_rel_m - 300.0) for s in samples) < 3.0
    assert max(abs(s.airspeed_mps - 30.0) for s in samples[100:]) < 1.0
    # banks for a 300 m arc at 30 m/s: atan(900 / 300 / g) = 17 deg
    banks = [abs(math.degrees(s.roll_rad)) for s in samples]
    assert 15.0 < max(banks) < 24.0


def test_mission_end_circles_through_the_last_waypoint() -> None:
    ac = airborne()
    ac.set_mission(waypoint_mission(ac.frame.to_geodetic, 47.0, 8.0, [(1000.0, 0.0)], 300.0))
    ac.set_mode(Mode.AUTO)
    samples, events = fly(ac, 200.0)
    assert reached(events) == [1]
    assert any(isinstance(e, StatusText) and "complete" in e.text for e in events)
    tail = samples[-600:]
    cx, cy, r = fit_circle([s.x_east_m for s in tail], [s.y_north_m for s in tail])
    assert r == pytest.approx(ac.params.get("LOITER_RADIUS"), abs=3.0)
    assert abs(math.hypot(cx - 1000.0, cy) - r) < ac.params.get("WP_RADIUS") + 5.0
    assert all(abs(s.alt_rel_m - 300.0) < 1.0 for s in tail)


def test_guided_goto_flies_there_then_circles_it_at_the_new_altitude_and_speed() -> None:
    ac = airborne()
    lat, lon = ac.frame.to_geodetic(0.0, 2000.0)
    assert ac.goto(lat, lon, 350.0).accepted
    assert ac.set_airspeed(25.0).accepted
    fly(ac, 1.0)
    ns = ac.nav_status()
    assert ns.wp_dist_m == pytest.approx(math.hypot(30.0, 2000.0), abs=5.0)
    assert ns.target_bearing_deg == pytest.approx(359.1, abs=0.5)
    assert 45.0 < ns.alt_error_m < 50.0 and ns.airspeed_error_mps < -3.0
    assert ns.nav_roll_deg < -10.0  # turning left, toward the point north
    samples, _ = fly(ac, 240.0)
    tail = samples[-400:]
    radius = ac.params.get("LOITER_RADIUS")
    assert all(abs(math.hypot(s.x_east_m, s.y_north_m - 2000.0) - radius) < 10.0 for s in tail)
    assert all(abs(s.alt_rel_m - 350.0) < 3.0 for s in tail)
    assert all(abs(s.airspeed_mps - 25.0) < 1.0 for s in tail)


def test_loiter_circles_from_where_entered_without_swinging_out() -> None:
    """LOITER: a clockwise LOITER_RADIUS circle through the entry point, tangent to the track."""
    ac = airborne()
    fly(ac, 5.0)
    x0, y0 = ac.state().x_east_m, ac.state().y_north_m
    assert ac.set_mode(Mode.LOITER).accepted
    samples, _ = fly(ac, 180.0)
    r = [
        math.hypot(s.x_east_m - x0, s.y_north_m - (y0 - 200.0)) for s in samples
    ]  # flying east: centre south
    assert max(abs(x - 200.0) for x in r) < 5.0


def test_rtl_returns_home_and_loiters_at_rtl_altitude() -> None:
    ac = airborne()
    fly(ac, 60.0)  # 1.8 km east
    assert ac.set_mode(Mode.RTL).accepted
    samples, _ = fly(ac, 300.0)
    tail = samples[-300:]
    assert all(abs(math.hypot(s.x_east_m, s.y_north_m) - 200.0) < 10.0 for s in tail)
    assert all(abs(s.alt_rel_m - ac.params.get("RTL_ALTITUDE")) < 3.0 for s in tail)


def test_wind_is_flown_on_ground_track() -> None:
    """5 m/s from the north across an eastbound leg: the ground track still stays on the line."""
    ac = airborne()
    ac.set_wind_ned(-5.0, 0.0, 0.0)
    ac.set_mission(waypoint_mission(ac.frame.to_geodetic, 47.0, 8.0, [(4000.0, 0.0)], 300.0))
    ac.set_mode(Mode.AUTO)
    samples, _ = fly(ac, 120.0)
    assert max(abs(s.y_north_m) for s in samples[300:]) < 2.0
    assert abs(math.degrees(math.atan2(samples[-1].ve_mps, samples[-1].vn_mps)) - 90.0) < 0.5
    assert abs(samples[-1].heading_deg - 90.0) > 5.0  # crabbing into the wind


def test_do_change_speed_and_loiter_turns_in_a_mission() -> None:
    ac = airborne()
    items = waypoint_mission(ac.frame.to_geodetic, 47.0, 8.0, [(800.0, 0.0)], 300.0)
    items.append(MissionItem(2, 178, param1=0, param2=26.0))
    lat, lon = ac.frame.to_geodetic(1500.0, 0.0)
    items.append(MissionItem(3, 18, 3, param1=1.0, param3=250.0, lat_deg=lat, lon_deg=lon, alt_m=320.0))
    lat, lon = ac.frame.to_geodetic(1500.0, 2000.0)
    items.append(MissionItem(4, 16, 3, lat_deg=lat, lon_deg=lon, alt_m=320.0))
    assert ac.set_mission(items).accepted and ac.set_mode(Mode.AUTO).accepted
    times: dict[int, float] = {}
    t = 0.0
    while 4 not in times and t < 600.0:
        t += 0.1
        ac.step(t)
        for e in ac.drain_events():
            if isinstance(e, MissionItemReached):
                times[e.seq] = t
    assert sorted(times) == [1, 3, 4]
    assert ac.state().airspeed_mps == pytest.approx(26.0, abs=1.0)
    # one full 250 m circle at 26 m/s takes 2*pi*250/26 = 60 s, plus the ~700 m run-in
    assert 60.0 < times[3] - times[1] < 60.0 + 90.0


def test_a_route_starting_where_the_aircraft_was_is_flown_onward_not_back() -> None:
    """Companion routes start at the planning position, passed by the time they arrive."""
    ac = airborne()
    fly(ac, 5.0)  # now 150 m east of the origin, flying east
    pts = [(0.0, 0.0), (2000.0, 0.0), (2000.0, 1500.0)]
    ac.set_mission(waypoint_mission(ac.frame.to_geodetic, 47.0, 8.0, pts, 300.0))
    ac.set_mode(Mode.AUTO)
    samples, events = fly(ac, 200.0, until=lambda ev: 2 in reached(ev))
    assert reached(events)[:2] == [1, 2]
    assert min(s.ve_mps for s in samples) > 5.0  # never turned back west
    assert max(abs(s.y_north_m) for s in samples if s.x_east_m < 1600.0) < 2.0


def test_fbwa_cruise_and_manual() -> None:
    ac = airborne()
    lat, lon = ac.frame.to_geodetic(0.0, 3000.0)
    ac.goto(lat, lon, 300.0)
    fly(ac, 8.0)  # now turning left toward the north
    assert abs(math.degrees(ac.state().roll_rad)) > 10.0
    assert ac.set_mode(Mode.FBWA).accepted
    samples, _ = fly(ac, 30.0)
    assert all(abs(math.degrees(s.roll_rad)) < 3.0 for s in samples[50:])  # wings level
    assert abs(samples[-1].alt_rel_m - samples[0].alt_rel_m) < 15.0  # trimmed pitch and throttle
    assert ac.set_mode(Mode.CRUISE).accepted
    course = math.atan2(ac.state().ve_mps, ac.state().vn_mps)
    samples, _ = fly(ac, 60.0)
    assert all(abs(math.atan2(s.ve_mps, s.vn_mps) - course) < math.radians(2.0) for s in samples)
    assert max(s.alt_rel_m for s in samples) - min(s.alt_rel_m for s in samples) < 3.0
    assert ac.set_mode(Mode.MANUAL).accepted
    samples, _ = fly(ac, 10.0)
    assert ac.state().mode == Mode.MANUAL and ac.state().in_air
    assert ac.fdm.nodes.get(Prop.AP_ATTITUDE_HOLD) == 0.0


def test_waypoint_acceptance_radius_from_param2() -> None:
    """A final waypoint is reached within its param2 radius (else WP_RADIUS), or abeam."""
    where = {}
    for radius in (0.0, 200.0):
        ac = airborne()
        items = waypoint_mission(ac.frame.to_geodetic, 47.0, 8.0, [(1500.0, 0.0)], 300.0)
        items[1].param2 = radius
        ac.set_mission(items)
        ac.set_mode(Mode.AUTO)
        samples, _ = fly(ac, 80.0, until=lambda ev: 1 in reached(ev))
        where[radius] = samples[-1].x_east_m
    assert 1500.0 - 30.0 < where[0.0] < 1500.0 - 30.0 + 7.0  # detected at 10 Hz, sampled after the step
    assert 1500.0 - 200.0 < where[200.0] < 1500.0 - 200.0 + 7.0


def test_leading_do_change_speed_applies_and_auto_after_completion_restarts() -> None:
    ac = airborne()
    items = waypoint_mission(ac.frame.to_geodetic, 47.0, 8.0, [(600.0, 0.0), (1200.0, 0.0)], 300.0)
    items.insert(1, MissionItem(1, 178, param2=26.0))
    for seq, item in enumerate(items):
        item.seq = seq
    assert ac.set_mission(items).accepted and ac.mission_current == 2
    assert ac.set_mode(Mode.AUTO).accepted
    _, events = fly(ac, 80.0)
    assert reached(events) == [2, 3]
    assert ac.state().airspeed_mps == pytest.approx(26.0, abs=0.5)
    ac.set_airspeed(30.0)
    assert ac.set_mode(Mode.AUTO).accepted  # after "Mission complete": from the start again
    assert ac.mission_current == 2
    fly(ac, 20.0)
    assert ac.state().airspeed_mps == pytest.approx(26.0, abs=0.5)


def test_speed_changes_keep_the_altitude() -> None:
    """TECS trades through throttle: 30 -> 22 -> 34 m/s with the altitude held within 2.5 m."""
    ac = airborne()
    for speed in (22.0, 34.0):
        assert ac.set_airspeed(speed).accepted
        samples, _ = fly(ac, 30.0)
        assert max(abs(s.alt_rel_m - 300.0) for s in samples) < 2.5
        assert all(abs(s.airspeed_mps - speed) < 0.5 for s in samples[250:])
