"""HOLD_ON_LAYER_COMMAND: the companion flies RTL or LOITER on its aircraft's own layer and circle
(the swarm's `rtl` and `hold`); from a console it is a takeover like any mode change."""

from __future__ import annotations

import pytest

from tests.test_vehicle_authority import Flight, M, texts
from tests.test_vehicle_failsafe import _distance_from_home_m
from vehicle.control import HOLD_ON_LAYER_COMMAND, Control
from vehicle.model import Mode


def test_rtl_on_the_layer_circles_home_at_the_layers_altitude() -> None:
    flight = Flight(vehicle_id=15)  # layer 4 above RTL_ALTITUDE, one ring out
    flight.fly(20.0)
    result, _ = flight.companion.command(HOLD_ON_LAYER_COMMAND, float(Mode.RTL))
    assert result == M.MAV_RESULT_ACCEPTED and flight.aircraft.state().mode == Mode.RTL
    assert flight.control == Control.SWARM  # the companion's own order: no takeover
    flight.fly(240.0)
    alts = [alt for t, alt, *_ in flight.log if t > 255.0]
    assert max(abs(a - 220.0) for a in alts) < 3.0, (min(alts), max(alts))
    assert _distance_from_home_m(flight) == pytest.approx(300.0, abs=10.0)


def test_loiter_on_the_layer_circles_where_it_is() -> None:
    flight = Flight(vehicle_id=2)  # layer 1: RTL_ALTITUDE + 30 m
    flight.fly(30.0)
    assert flight.companion.command(HOLD_ON_LAYER_COMMAND, float(Mode.LOITER))[0] == M.MAV_RESULT_ACCEPTED
    assert flight.aircraft.state().mode == Mode.LOITER
    flight.fly(200.0)
    assert flight.aircraft.state().alt_rel_m == pytest.approx(130.0, abs=3.0)
    assert _distance_from_home_m(flight) > 600.0  # where it was, not at home


def test_other_modes_are_refused_and_a_console_using_it_takes_over() -> None:
    flight = Flight()
    flight.fly(3.0)
    result, got = flight.companion.command(HOLD_ON_LAYER_COMMAND, float(Mode.AUTO))
    assert result == M.MAV_RESULT_DENIED and texts(got) == [
        "hold on layer: param1 must be 11 RTL or 12 LOITER"
    ]
    assert flight.console.command(HOLD_ON_LAYER_COMMAND, float(Mode.LOITER))[0] == M.MAV_RESULT_ACCEPTED
    assert flight.control == Control.CONSOLE
    assert flight.companion.command(HOLD_ON_LAYER_COMMAND, float(Mode.RTL))[0] == M.MAV_RESULT_DENIED
