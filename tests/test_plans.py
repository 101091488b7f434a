"""What the swarm planned, as the ground station learns it: each member's Progress carries its
route and slot (bus version 4), `station.plans.plan_of` collects them per command.

In a lockstep flight (kinematic airframes) the routes reported for a V switch start where the
aircraft were, end in the V (the slots fit the commanded shape within a metre), and are flown
in the time the members planned; hold reports no route. The message checks every point."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from companion.net.messages import MAX_ROUTE_POINTS, MessageError, Progress
from companion.net.wire import decode, encode
from companion.planning.formations import FormationSpec
from station.figures import formation_errors
from station.plans import MemberRoute, plan_of
from station.scenario import parse_scenario
from swarm.lockstep import LockstepRun, RunOptions

SCENARIO: dict[str, Any] = {
    "name": "plans",
    "aircraft": {"count": 4, "initial": {"positions": [[0, 0], [0, 150], [0, 300], [0, 450]]}},
    "timeline": [{"command": "switch", "formation": {"shape": "v", "spacing_m": 100}}, {"command": "hold"}],
}


def test_routes_reported_in_flight_start_at_the_aircraft_and_end_in_the_formation() -> None:
    run = LockstepRun(
        parse_scenario(SCENARIO), RunOptions(airframe="kinematic", hold_s=5.0, max_time_s=900.0)
    )
    run.run()
    switch, hold = [t for t in run.director.commands.values() if t.timeline is not None]
    assert (switch.state, hold.state) == ("done", "done")
    plan = plan_of(switch)
    assert plan.members == (1, 2, 3, 4) and [r.aircraft_id for r in plan.routes] == [1, 2, 3, 4]
    slots = np.array([r.slot for r in plan.routes])
    last = np.array([np.subtract(r.waypoints[-1], r.waypoints[-2]) for r in plan.routes])
    heading_deg = math.degrees(math.atan2(last[0][0], last[0][1])) % 360.0
    assert np.allclose(np.degrees(np.arctan2(last[:, 0], last[:, 1])) % 360.0, heading_deg, atol=0.5)
    errors = formation_errors(slots, FormationSpec(shape="v", spacing_m=100.0), heading_deg)
    assert errors.max() < 1.0, errors
    for route in plan.routes:
        assert route.planned_arrival_s is not None and route.planned_arrival_s <= plan.planned_arrival_s
        assert np.allclose(route.waypoints[-1], route.slot)
        assert 2 <= len(route.waypoints) <= MAX_ROUTE_POINTS
    starts = np.array([r.waypoints[0] for r in plan.routes])
    assert np.all(np.abs(starts[:, 0] - starts[0, 0]) < 300.0)  # flown from the line they held
    assert plan_of(hold).routes == ()  # circling on layers: no route to show


def test_the_flown_path_follows_the_waypoints_with_arcs() -> None:
    route = MemberRoute(1, ((0.0, 0.0), (0.0, 1000.0), (1000.0, 1000.0)), (1000.0, 1000.0), 60.0)
    path = np.array(route.path(turn_radius_m=300.0, step_m=25.0))
    steps = np.hypot(*np.diff(path, axis=0).T)
    assert steps.max() <= 25.0 + 1e-6 and np.allclose(path[0], (0, 0)) and np.allclose(path[-1], (1000, 1000))
    corner = np.hypot(path[:, 0] - 0.0, path[:, 1] - 1000.0).min()
    assert corner == pytest.approx(300.0 * (math.sqrt(2) - 1), abs=2.0)  # cut by the 300 m arc
    assert MemberRoute(2, ((5.0, 5.0),), None, None).path(300.0) == [(5.0, 5.0)]


def test_a_progress_carries_its_route_across_the_wire_and_refuses_bad_points() -> None:
    sent = Progress(3, 7, "executing", route=[(0.0, 0.0), (10.5, -3.0)], slot=(10.5, -3.0))
    key = b"k" * 32
    got = decode(encode(sent, key=key, sender_id=3, epoch=1, counter=1, sent_s=0.0), key).message
    assert got == sent and got.route == [(0.0, 0.0), (10.5, -3.0)] and got.slot == (10.5, -3.0)
    for bad in (
        {"route": [(0.0, math.nan)]},
        {"route": [(0.0, 3e5)]},
        {"route": [(0.0, 0.0)] * (MAX_ROUTE_POINTS + 1)},
        {"route": [(1.0,)]},
        {"slot": (math.inf, 0.0)},
        {"slot": [1.0, 2.0, 3.0]},
    ):
        with pytest.raises(MessageError):
            Progress(3, 7, "executing", **bad)
