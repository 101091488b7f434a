"""Slot keeping against an autopilot that does not fly exactly the airspeed asked for.

In moderate turbulence the command follows the gusts, and the autopilot flew it 0.3-1.4 m/s
fast on average; the slot loop (gain 0.08 /s) then settled up to 14 m ahead of its slot
(docs/turbulence.md). `TrackingBias` measures that offset and the command is lowered
by it; the slot line's authority is +- 6 m/s, wider than the 4-5 m/s gusts along the track.
"""

from __future__ import annotations

import numpy as np
import pytest

from companion.arrival import TrackingBias
from companion.flight import FlightTuning, RouteFlight
from companion.planning.types import Kinematics, Route

KIN = Kinematics(30.0, 300.0, 90.0)


def _flight(tuning: FlightTuning) -> RouteFlight:
    """A straight route east from (0, 0) to the slot at (1500, 0), due at 50 s."""
    route = Route(np.array([[0.0, 0.0], [1500.0, 0.0]]), 1500.0)
    return RouteFlight(route, 50.0, np.array([1500.0, 0.0]), 90.0, KIN, tuning)


def _fly(tuning: FlightTuning, fast_mps: float, until_s: float) -> tuple[RouteFlight, float]:
    """Fly the route and hold the slot with an autopilot that flies `fast_mps` over each
    command (at once; still air); the along-track error at the end (+: aircraft behind)."""
    flight = _flight(tuning)
    x, command, dt = 0.0, KIN.speed_mps, 0.5
    for k in range(int(until_s / dt)):
        t = k * dt
        airspeed = command + fast_mps
        command = flight.update(np.array([x, 0.0]), t, airspeed, airspeed)
        x += (command + fast_mps) * dt
    assert flight.arrived_at_s is not None
    return flight, float(flight.slot_at(until_s)[0] - x)


def test_the_bias_is_the_mean_of_airspeed_less_command_and_transients_are_left_out() -> None:
    bias = TrackingBias(time_const_s=20.0)
    for k in range(400):  # 200 s of a 0.8 m/s offset with +-1 m/s of gust noise
        bias = bias.update(30.8 + (1.0 if k % 2 else -1.0), 30.0, 0.5)
    assert bias.bias_mps == pytest.approx(0.8, abs=0.05)
    assert bias.update(22.0, 30.0, 0.5) == bias  # 8 m/s slow: the climb-out, not a bias
    assert TrackingBias().update(30.0, 30.0, 0.5).bias_mps == 0.0  # still air: none


def test_an_autopilot_flying_1_mps_fast_holds_its_slot() -> None:
    _, error = _fly(FlightTuning(), 1.0, 200.0)
    assert abs(error) < 0.5
    # without the correction it settles gain-limited, 1 / 0.15 = 6.7 m ahead
    _, uncorrected = _fly(FlightTuning(bias_time_const_s=0.0), 1.0, 200.0)
    assert uncorrected == pytest.approx(-1.0 / 0.15, abs=0.5)


def test_a_5_mps_tail_gust_on_the_slot_line_is_within_the_authority() -> None:
    flight = _flight(FlightTuning(bias_time_const_s=0.0))
    flight.arrived_at_s = 50.0
    on_slot = flight.slot_at(60.0)
    # ground speed 35 with airspeed 30: the air moves 5 m/s along the track
    assert flight.update(on_slot, 60.0, 30.0, 35.0) == pytest.approx(25.0)
