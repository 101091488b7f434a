"""The companion-loss failsafe: FS_* parameters, the layer it flies, when it trips and when not.

The endpoint and the real autopilot on the point-mass airframe with explicit `now_s` (helpers
in tests/test_vehicle_authority.py), plus one lockstep run whose companion dies for good.
"""

from __future__ import annotations

import itertools
import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from station.scenario import parse_scenario
from swarm.lockstep import LockstepRun, RunOptions
from tests.test_vehicle_authority import Flight, control_values, of_type, texts
from vehicle.control import RELEASE_COMMAND, Control
from vehicle.mavlink.authority import layer_hold
from vehicle.mavlink.param_pack import entries_from_store
from vehicle.model import Mode
from vehicle.params import PARAM_SPECS

M = mavlink2
FS_DEFAULTS = {"FS_COMP_TIMEOUT": 15.0, "FS_COMP_ACTION": 1.0, "FS_LAYER_M": 30.0, "FS_LAYERS": 10.0}


def _param_set(flight: Flight, name: str, value: float) -> float:
    mav = flight.console.mav
    got = flight.console.send(
        mav.param_set_encode(flight.vehicle_id, 1, name.encode(), value, M.MAV_PARAM_TYPE_REAL32)
    )
    return next(m.param_value for m in of_type(got, "PARAM_VALUE") if m.param_id == name)


def _distance_from_home_m(flight: Flight) -> float:
    s = flight.aircraft.state()
    return math.hypot(s.x_east_m, s.y_north_m)


def test_silent_companion_trips_rtl_on_the_layer_and_only_a_release_ends_it() -> None:
    flight = Flight(vehicle_id=15)  # layer (15-1) mod 10 = 4, ring (15-1) div 10 = 1
    flight.fly(20.0)
    flight.companion_beats = False  # last frame at t = 20
    flight.fly(14.8)
    assert flight.control == Control.SWARM  # not before FS_COMP_TIMEOUT
    got = flight.fly(0.4)
    assert flight.control == Control.FAILSAFE and flight.aircraft.state().mode == Mode.RTL
    assert 35.0 <= next(t for t, *_, c in flight.log if c == Control.FAILSAFE) <= 35.1
    warnings = [m for m in of_type(got["console"], "STATUSTEXT") if m.text == "failsafe: companion lost"]
    assert len(warnings) == 1 and warnings[0].severity == M.MAV_SEVERITY_WARNING
    assert int(Control.FAILSAFE) in control_values(got["console"])
    assert "failsafe: companion lost" in texts(got["companion"])
    # RTL at home + RTL_ALTITUDE + 4 layers of 30 m, on LOITER_RADIUS + one ring of 100 m
    flight.fly(240.0)
    alts = [alt for t, alt, *_ in flight.log if t > 235.0]
    assert max(abs(a - 220.0) for a in alts) < 3.0, (min(alts), max(alts))
    assert _distance_from_home_m(flight) == pytest.approx(300.0, abs=10.0)
    # the companion is back: still FAILSAFE, its commands refused
    flight.companion_beats = True
    flight.fly(5.0)
    assert flight.control == Control.FAILSAFE
    result, got_back = flight.companion.do_set_mode(Mode.AUTO)
    assert result == M.MAV_RESULT_DENIED and texts(got_back) == ["companion refused: control is failsafe"]
    assert flight.companion.upload([(3000.0, 0.0)]) == M.MAV_MISSION_DENIED
    result, got_back = flight.console.command(RELEASE_COMMAND, 1.0)
    assert result == M.MAV_RESULT_ACCEPTED and flight.control == Control.SWARM
    assert texts(got_back) == ["control: swarm (released by 255/190)"]
    assert flight.companion.do_set_mode(Mode.LOITER)[0] == M.MAV_RESULT_ACCEPTED
    flight.fly(30.0)
    assert flight.control == Control.SWARM  # it keeps beating: no new failsafe


def test_loiter_action_circles_here_on_the_layer() -> None:
    flight = Flight(vehicle_id=1)  # layer 0: RTL_ALTITUDE itself, LOITER_RADIUS
    assert _param_set(flight, "FS_COMP_ACTION", 2.0) == 2.0
    flight.fly(10.0)
    flight.companion_beats = False
    flight.fly(20.0)
    assert flight.control == Control.FAILSAFE and flight.aircraft.state().mode == Mode.LOITER
    assert _distance_from_home_m(flight) > 600.0  # circling where it was (900 m east), not at home
    flight.fly(200.0)
    assert flight.aircraft.state().alt_rel_m == pytest.approx(100.0, abs=3.0)


def test_a_console_may_take_over_from_the_failsafe() -> None:
    flight = Flight()
    flight.fly(5.0)
    flight.companion_beats = False
    flight.fly(16.0)
    assert flight.control == Control.FAILSAFE
    assert flight.console.do_set_mode(Mode.CRUISE)[0] == M.MAV_RESULT_ACCEPTED
    assert flight.control == Control.CONSOLE
    assert "takeover: CRUISE by 255/190" in texts(flight.console.received)


@pytest.mark.parametrize(
    "case", ["action 0", "never heard", "console flies it", "on the catapult", "companion beats"]
)
def test_no_failsafe(case: str) -> None:
    flight = Flight(airborne_alt_m=None if case == "on the catapult" else 300.0)
    if case == "action 0":
        assert _param_set(flight, "FS_COMP_ACTION", 0.0) == 0.0
    if case == "never heard":  # flown by a console only, as `python -m vehicle` alone
        flight.companion_beats = False
    flight.fly(5.0)
    if case == "console flies it":
        flight.console.do_set_mode(Mode.LOITER)
    if case != "companion beats":
        flight.companion_beats = False
    flight.fly(60.0)
    expected = Control.CONSOLE if case == "console flies it" else Control.SWARM
    assert flight.control == expected
    assert not [t for t in texts(flight.console.received) if t.startswith("failsafe")]


def listed_params(flight: Flight) -> dict[str, M.MAVLink_param_value_message]:
    """Every parameter as PARAM_REQUEST_LIST streams it (checked to be all of them), by name."""
    got = flight.console.send(flight.console.mav.param_request_list_encode(flight.vehicle_id, 1))
    got += flight.fly(1.0)["console"]
    values = {m.param_id: m for m in of_type(got, "PARAM_VALUE")}
    assert len(values) == len(PARAM_SPECS)
    return values


def test_fs_params_are_listed_settable_and_in_the_parameter_file() -> None:
    flight = Flight()
    values = listed_params(flight)
    for name, default in {**FS_DEFAULTS, "FS_RING_M": 100.0}.items():
        assert values[name].param_value == default, name
    assert values["FS_COMP_ACTION"].param_type == M.MAV_PARAM_TYPE_INT32
    assert values["FS_COMP_TIMEOUT"].param_type == M.MAV_PARAM_TYPE_REAL32
    assert _param_set(flight, "FS_COMP_ACTION", 3.0) == 1.0  # out of range: refused
    assert _param_set(flight, "FS_COMP_TIMEOUT", 1.0) == 15.0
    assert _param_set(flight, "FS_COMP_TIMEOUT", 5.0) == 5.0
    names = {entry.name for entry in entries_from_store(flight.aircraft.params)}
    assert set(FS_DEFAULTS) | {"FS_RING_M"} <= names
    flight.fly(3.0)  # the shorter timeout is the one that counts
    flight.companion_beats = False
    flight.fly(4.8)
    assert flight.control == Control.SWARM
    flight.fly(0.5)
    assert flight.control == Control.FAILSAFE


def test_layers_separate_every_pair_of_aircraft() -> None:
    """Two ids share a failsafe altitude only on circles at least FS_RING_M apart in radius."""
    params = {spec.name: spec.default for spec in PARAM_SPECS}
    holds = {i: layer_hold(i, Mode.RTL, params.__getitem__) for i in range(1, 51)}
    assert (holds[1].alt_rel_m, holds[1].radius_m) == (100.0, 200.0)
    assert (holds[10].alt_rel_m, holds[11].alt_rel_m, holds[11].radius_m) == (370.0, 100.0, 300.0)
    for a, b in itertools.combinations(holds.values(), 2):
        vertical = abs(a.alt_rel_m - b.alt_rel_m)
        assert vertical >= 30.0 or abs(a.radius_m - b.radius_m) >= 100.0


def test_lockstep_a_companion_that_dies_leaves_its_aircraft_in_failsafe() -> None:
    scenario = parse_scenario(
        {
            "name": "companion-dies",
            "aircraft": {"count": 3, "initial": {"positions": [[0, 0], [0, 300], [0, 600]]}},
            "timeline": [{"command": "switch", "formation": {"shape": "v", "spacing_m": 100}}],
            "process_faults": [
                {"at_s": 20.0, "aircraft": 2, "fault": "companion_restart", "restart_after_s": 10_000.0}
            ],
        }
    )
    run = LockstepRun(scenario, RunOptions(airframe="kinematic", hold_s=30.0, max_time_s=55.0))
    seen: list[tuple[float, Control, Mode]] = []

    def watch(r: LockstepRun) -> None:
        node = r.nodes[1]
        seen.append((r.now_s, node.endpoint.authority.control, node.aircraft.state().mode))
        if r.now_s < 54.0:
            r.schedule(r.now_s + 1.0, watch)

    run.schedule(1.0, watch)
    run.run()
    assert all(c == Control.SWARM for t, c, _ in seen if t <= 20.0)
    tripped = [t for t, c, m in seen if c == Control.FAILSAFE and m in (Mode.RTL, Mode.LOITER)]
    assert tripped and tripped[0] <= 20.0 + 30.0, seen
    assert all(c == Control.FAILSAFE for t, c, _ in seen if t >= tripped[0])
    others = [run.nodes[i].endpoint.authority.control for i in (0, 2)]
    assert others == [Control.SWARM, Control.SWARM]
