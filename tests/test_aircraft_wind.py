"""Wind set before a catapult launch still blows after it (JSBSim's run_ic and trim clear it)."""

from __future__ import annotations

from vehicle.aircraft import Aircraft
from vehicle.model import InitialState


def test_wind_survives_the_catapult_launch() -> None:
    aircraft = Aircraft(InitialState(heading_deg=90.0))
    aircraft.set_wind_ned(5.0, 0.0, 0.0)  # air moving north, across an eastbound climb-out
    assert aircraft.arm(True).accepted and aircraft.takeoff(50.0).accepted
    aircraft.step(10.0)
    s = aircraft.state()
    # holding the eastbound course in a northward wind means crabbing right of 90 degrees
    assert 95.0 < s.heading_deg < 105.0, s.heading_deg
    assert abs(s.vn_mps) < 1.5
    # part of the airspeed goes into cancelling the wind: less of it shows as eastward ground speed
    assert s.airspeed_mps > s.ve_mps + 0.2
