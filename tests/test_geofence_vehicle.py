"""The vehicle's geofence: MAV_MISSION_TYPE_FENCE upload and download, FENCE_* parameters, breaches.

pymavlink-encoded frames on the pure endpoint with explicit `now_s` (the real autopilot on the
point-mass airframe, `tests.test_vehicle_authority.Flight`), the companion's `VehicleLink`
uploading a scenario fence, and a lockstep run inside a fence where nothing breaches.
"""

from __future__ import annotations

from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from companion.geofence import fence_items, fence_params
from companion.net.commands import Geofence
from companion.vehicle_link import TransferStatus, VehicleLink
from station.scenario import parse_scenario
from swarm.lockstep import LockstepRun, RunOptions
from tests.test_vehicle_authority import Flight, of_type, texts
from vehicle.control import Control
from vehicle.geo import LocalFrame
from vehicle.model import Mode

M = mavlink2
SQUARE = [(-3000.0, -3000.0), (3000.0, -3000.0), (3000.0, 3000.0), (-3000.0, 3000.0)]
POLYGON = M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION


def _fence_item(flight: Flight, seq: int, xy: tuple[float, float], command: int = POLYGON, param1: float = 4):
    lat, lon = LocalFrame(*flight.home).to_geodetic(*xy)
    mav = flight.console.mav
    return mav.mission_item_int_encode(
        flight.vehicle_id,
        1,
        seq,
        M.MAV_FRAME_GLOBAL_INT,
        command,
        0,
        1,
        param1,
        0,
        0,
        0,
        round(lat * 1e7),
        round(lon * 1e7),
        0.0,
        M.MAV_MISSION_TYPE_FENCE,
    )


def upload_fence(flight: Flight, points: list[tuple[float, float]], param1: float | None = None) -> list[Any]:
    """Upload a polygon fence from the console; what the last exchange returned."""
    count = len(points) if param1 is None else param1
    mav = flight.console.mav
    got = flight.console.send(
        mav.mission_count_encode(flight.vehicle_id, 1, len(points), M.MAV_MISSION_TYPE_FENCE)
    )
    while not of_type(got, "MISSION_ACK"):
        (request,) = of_type(got, "MISSION_REQUEST_INT")
        assert request.mission_type == M.MAV_MISSION_TYPE_FENCE
        got = flight.console.send(_fence_item(flight, request.seq, points[request.seq], param1=count))
    return got


def param_set(flight: Flight, name: str, value: float) -> None:
    mav = flight.console.mav
    got = flight.console.send(
        mav.param_set_encode(flight.vehicle_id, 1, name.encode(), value, M.MAV_PARAM_TYPE_REAL32)
    )
    assert [m.param_value for m in of_type(got, "PARAM_VALUE") if m.param_id == name] == [value]


def test_fence_upload_download_roundtrip_and_clear() -> None:
    flight = Flight()
    got = upload_fence(flight, SQUARE)
    (ack,) = of_type(got, "MISSION_ACK")
    assert (ack.type, ack.mission_type) == (M.MAV_MISSION_ACCEPTED, M.MAV_MISSION_TYPE_FENCE)
    assert flight.aircraft.mission() == []  # the mission is untouched, and no takeover
    assert flight.control == Control.SWARM
    mav, vid = flight.console.mav, flight.vehicle_id
    got = flight.console.send(mav.mission_request_list_encode(vid, 1, M.MAV_MISSION_TYPE_FENCE))
    (count,) = of_type(got, "MISSION_COUNT")
    assert (count.count, count.mission_type) == (4, M.MAV_MISSION_TYPE_FENCE)
    frame = LocalFrame(*flight.home)
    for seq, xy in enumerate(SQUARE):
        got = flight.console.send(mav.mission_request_int_encode(vid, 1, seq, M.MAV_MISSION_TYPE_FENCE))
        (item,) = of_type(got, "MISSION_ITEM_INT")
        assert (item.seq, item.command, item.param1, item.mission_type) == (seq, POLYGON, 4, 1)
        x, y = frame.to_local(item.x * 1e-7, item.y * 1e-7)
        assert x == pytest.approx(xy[0], abs=0.05) and y == pytest.approx(xy[1], abs=0.05)
    got = flight.console.send(mav.mission_clear_all_encode(vid, 1, M.MAV_MISSION_TYPE_FENCE))
    assert of_type(got, "MISSION_ACK")[0].type == M.MAV_MISSION_ACCEPTED
    got = flight.console.send(mav.mission_request_list_encode(vid, 1, M.MAV_MISSION_TYPE_FENCE))
    assert of_type(got, "MISSION_COUNT")[0].count == 0


def test_a_polygon_whose_vertex_count_is_wrong_is_refused_and_the_fence_kept() -> None:
    flight = Flight()
    upload_fence(flight, SQUARE)
    got = upload_fence(flight, SQUARE[:3], param1=4)
    assert of_type(got, "MISSION_ACK")[0].type == M.MAV_MISSION_ERROR
    assert any("polygon of 4 vertices" in t for t in texts(got))
    assert len(flight.endpoint.fence.items) == 4
    mav = flight.console.mav
    got = flight.console.send(
        mav.mission_count_encode(flight.vehicle_id, 1, 1, M.MAV_MISSION_TYPE_FENCE)
    )  # an exclusion zone is not enforced here: refused item by item
    item = _fence_item(flight, 0, (0, 0), M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, 500)
    got = flight.console.send(item)
    assert of_type(got, "MISSION_ACK")[0].type == M.MAV_MISSION_UNSUPPORTED


def _goto(flight: Flight, xy: tuple[float, float], alt_m: float = 300.0) -> None:
    lat, lon = LocalFrame(*flight.home).to_geodetic(*xy)
    mav = flight.console.mav
    got = flight.console.send(
        mav.command_int_encode(
            flight.vehicle_id,
            1,
            M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            M.MAV_CMD_DO_REPOSITION,
            0,
            0,
            -1,
            0,
            0,
            0,
            round(lat * 1e7),
            round(lon * 1e7),
            alt_m,
        )
    )
    assert of_type(got, "COMMAND_ACK")[0].result == M.MAV_RESULT_ACCEPTED


def breach_flight(action: float) -> tuple[Flight, list[Any]]:
    """FENCE_ENABLE with a 6 km square; a console sends the aircraft 5 km east (out of it)."""
    flight = Flight()
    upload_fence(flight, SQUARE)
    param_set(flight, "FENCE_ACTION", action)
    param_set(flight, "FENCE_ENABLE", 1.0)
    flight.fly(10.0)
    _goto(flight, (5000.0, 0.0))
    got = flight.fly(200.0)
    return flight, got["console"]


def test_a_console_goto_out_of_the_fence_breaches_critical_and_flies_rtl() -> None:
    flight, got = breach_flight(1.0)
    breaches = [m for m in of_type(got, "STATUSTEXT") if m.text.startswith("fence breach")]
    assert [(m.text, m.severity) for m in breaches] == [
        ("fence breach: outside the polygon; RTL", M.MAV_SEVERITY_CRITICAL)
    ]
    assert flight.aircraft.state().mode == Mode.RTL and flight.control == Control.FAILSAFE
    s = flight.aircraft.state()
    assert max(abs(s.x_east_m), abs(s.y_north_m)) < 3000.0  # back inside, on its way home


def test_report_only_says_it_and_flies_on() -> None:
    flight, got = breach_flight(0.0)
    assert [t for t in texts(got) if t.startswith("fence breach")] == ["fence breach: outside the polygon"]
    assert flight.aircraft.state().mode == Mode.GUIDED


def test_ceiling_breach_and_a_disabled_fence() -> None:
    flight = Flight()
    param_set(flight, "FENCE_ALT_MAX", 250.0)
    got = flight.fly(5.0)
    assert not [t for t in texts(got["console"]) if t.startswith("fence")]  # FENCE_ENABLE 0
    param_set(flight, "FENCE_ENABLE", 1.0)
    got = flight.fly(1.0)
    assert "fence breach: above the 250 m ceiling; RTL" in texts(got["console"])


def test_companion_link_sets_the_fence_params_and_uploads_the_fence() -> None:
    flight = Flight()
    fence = Geofence.model_validate(
        {
            "circle": {"center": [0, 0], "radius_m": 4000},
            "min_alt_m": 50,
            "max_alt_m": 800,
            "action": "report",
        }
    )
    link = VehicleLink(flight.vehicle_id)
    link.upload_fence(fence_items(fence, LocalFrame(*flight.home).to_geodetic), fence_params(fence), flight.t)
    for _ in range(20):
        flight.endpoint.receive("companion", link.poll(flight.t), flight.t)
        for link_id, data in flight.endpoint.poll(flight.t):
            if link_id == "companion":
                link.receive(data, flight.t)
        flight.t += 0.05
    assert link.fence_status is TransferStatus.ACCEPTED and link.fence_error == ""
    (item,) = flight.endpoint.fence.items
    assert (item.command, item.param1) == (M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, 4000.0)
    p = flight.aircraft.params
    assert [p.get(n) for n in ("FENCE_ENABLE", "FENCE_ACTION", "FENCE_ALT_MIN", "FENCE_ALT_MAX")] == [
        1,
        0,
        50,
        800,
    ]


def test_lockstep_swarm_inside_its_fence_never_breaches() -> None:
    scenario = {
        "name": "geofence-inside",
        "aircraft": {"count": 4, "initial": {"positions": [[0, 0], [0, 150], [0, 300], [0, 450]]}},
        "timeline": [{"command": "switch", "formation": {"shape": "v", "spacing_m": 100}}],
        "geofence": {
            "polygon": [[-2000, -3000], [12000, -3000], [12000, 4000], [-2000, 4000]],
            "max_alt_m": 600,
        },
    }
    run = LockstepRun(
        parse_scenario(scenario), RunOptions(airframe="kinematic", hold_s=5.0, max_time_s=300.0)
    )
    breaches: list[str] = []

    def watch(r: LockstepRun) -> None:
        breaches.extend(f"{n.id}: {n.endpoint.fence_breach}" for n in r.nodes if n.endpoint.fence_breach)

    for t in range(5, 300, 5):
        run.schedule(float(t), watch)
    run.run()
    (switch,) = run.director.commands.values()
    assert switch.state.value == "done", switch.reason
    assert all(len(n.endpoint.fence.items) == 4 for n in run.nodes)  # every vehicle holds it
    assert all(n.aircraft.params.get("FENCE_ENABLE") == 1.0 for n in run.nodes)
    assert breaches == [] and all(n.endpoint.authority.control == Control.SWARM for n in run.nodes)
