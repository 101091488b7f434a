"""The companion's pure parts: rounds bookkeeping, arrival controllers, and its MAVLink client
against the real vehicle endpoint (JSBSim aircraft) over in-memory bytes."""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from companion.arrival import RouteProgress, arrival_airspeed, hold_airspeed
from companion.net.commands import Formation, Order, Switch
from companion.planning.formations import FormationSpec
from companion.planning.types import Kinematics, Pose, Route
from companion.rounds import Estimate, PlanRun, poses_body, poses_from_body
from companion.vehicle_link import REACHED_KEPT, TransferStatus, VehicleLink
from vehicle.aircraft import Aircraft
from vehicle.geo import LocalFrame
from vehicle.mavlink.endpoint import MavlinkEndpoint
from vehicle.model import InitialState, MissionItem, Mode


def _run(members: tuple[int, ...] = (1, 2, 3)) -> PlanRun:
    formation = Formation(shape="v")
    return PlanRun(
        order=Order(1, Switch(formation=formation), 8.0, members),
        formation=formation,
        spec=FormationSpec("v"),
        plan_id=1,
        t0_s=10.0,
        plan_at_s=14.0,
        members=members,
        kin=Kinematics(),
        period_s=1.0,
        collect_s=0.8,
        max_rounds=4,
        courtesy_rounds=2,
    )


def _estimate(x: float, complete: bool = False, slots: dict[int, int] | None = None) -> Estimate:
    return Estimate(np.array([x, 0.0]), 90.0, 0.0, 1000.0 + x, slots or {1: 0, 2: 1, 3: 2}, complete)


def test_estimate_and_poses_survive_the_wire_body() -> None:
    est = _estimate(12.5, True)
    est.layers = {1: 0, 2: 1, 3: 0}
    back = Estimate.from_body(est.to_body())
    assert back is not None and back.same_plan(est)
    assert Estimate.from_body({"ref": "nonsense"}) is None
    poses = {2: Pose(1.0, 2.0, 90.0, 45.0), 1: Pose(-3.5, 4.0, 359.99, -12.5)}
    assert poses_from_body(poses_body(poses)) == poses
    assert poses_body(poses)[0] == [1, -3.5, 4.0, 359.99, -12.5]
    # a member of an older build sends [id, x, y, heading]: at the formation altitude
    assert poses_from_body([[1, 0.0, 5.0, 90.0], [2, 1.0, 2.0, 90.0, 45.0]]) == {
        1: Pose(0.0, 5.0, 90.0, 0.0),
        2: Pose(1.0, 2.0, 90.0, 45.0),
    }
    assert poses_from_body([[1, 0.0, float("nan"), 90.0]]) is None
    assert poses_from_body([[1, 0.0, 0.0, 90.0, float("inf")]]) is None
    assert poses_from_body([[1, 0.0]]) is None
    assert poses_from_body([[1, 0.0, 0.0, 90.0, 0.0, 7.0]]) is None


def test_round_schedule_sends_each_round_once_and_a_late_member_catches_up() -> None:
    run = _run()
    assert run.due_to_send(9.9) is None and run.round_at(9.9) is None
    assert run.due_to_send(10.0) == 0
    run.sent.add(0)
    assert run.due_to_send(10.5) is None and run.round_at(10.5) == 0
    assert run.due_to_send(11.0) == 1
    late = _run()
    assert late.due_to_send(12.3) == 2  # started late: the round running now, not stale ones
    late.sent.add(2)
    assert late.due_to_send(16.0) == 6  # rounds 0..4, then two courtesy rounds at most
    late.sent.add(6)
    assert late.due_to_send(30.0) is None
    assert not run.decision_due(14.7) and run.decision_due(14.8)
    run.decide_not_before_s = 20.0  # a late member waits for the answers it asked for
    assert not run.decision_due(19.9) and run.decision_due(20.0)


def test_a_member_is_complete_with_every_candidates_round_0_pose() -> None:
    run = _run()
    run.hear_poses({1: Pose(0, 0, 90), 2: Pose(0, 100, 90)})
    assert not run.complete
    run.hear_poses({3: Pose(0, 200, 90), 2: Pose(9, 9, 9)})  # a relayed copy never replaces the first
    assert run.complete and run.poses0[2] == Pose(0, 100, 90)


def test_the_best_complete_estimate_has_the_most_members_then_the_lowest_sender() -> None:
    run = _run()
    assert not run.hear_complete(3, _estimate(0.0))  # an incomplete estimate is not adopted
    assert run.hear_complete(3, _estimate(1.0, True, {1: 0, 3: 1}))
    assert run.hear_complete(2, _estimate(2.0, True, {1: 0, 2: 1, 3: 2}))  # more members
    assert not run.hear_complete(3, _estimate(3.0, True, {1: 0, 2: 1, 3: 2}))  # same size, higher sender
    assert run.hear_complete(1, _estimate(4.0, True, {1: 0, 2: 1, 3: 2}))
    assert run.best is not None and run.best[0] == 1


def test_courtesy_rounds_follow_the_decision() -> None:
    run = _run()
    run.final_round = 1
    run.sent |= {0, 1, 2}
    assert not run.courtesy_done()
    run.sent.add(3)
    assert run.courtesy_done() and run.rounds_used() == 2


def test_arrival_airspeed_covers_the_remaining_length_in_the_time_left() -> None:
    assert arrival_airspeed(310.0, 10.0, 0.0, 30.0, 4.0) == pytest.approx(31.0)
    assert arrival_airspeed(310.0, 10.0, 2.0, 30.0, 4.0) == pytest.approx(29.0)  # tail wind helps
    assert arrival_airspeed(1000.0, 10.0, 0.0, 30.0, 4.0) == 34.0  # limited
    assert hold_airspeed(20.0, 30.0, 0.0, 0.05, 3.0) == pytest.approx(31.0)
    assert hold_airspeed(-200.0, 30.0, 0.0, 0.05, 3.0) == 27.0


def test_route_progress_projects_onto_the_flown_path_with_arcs() -> None:
    w = np.array([[0.0, 0.0], [1000.0, 0.0], [1000.0, 1000.0]])
    route = Route(w, 0.0)
    prog = RouteProgress(route, 300.0)
    expected_length = 2000.0 - 2 * 300.0 + np.pi * 300.0 / 2
    assert prog.length_m == pytest.approx(expected_length, rel=1e-6)
    assert prog.remaining_m(np.array([500.0, 3.0])) == pytest.approx(expected_length - 500.0, abs=5.0)
    # it only searches forward: a position back at the start does not undo progress
    assert prog.remaining_m(np.array([0.0, 0.0])) == pytest.approx(expected_length - 500.0, abs=5.0)


def test_vehicle_link_uploads_a_mission_the_real_autopilot_flies() -> None:
    """Companion client <-> real MAVLink endpoint <-> real JSBSim aircraft, bytes in memory."""
    init = InitialState(lat_deg=47.0, lon_deg=8.0, heading_deg=90.0, airborne_alt_rel_m=300.0)
    aircraft = Aircraft(init)
    endpoint = MavlinkEndpoint(aircraft, 7)
    endpoint.open_link("c")
    link = VehicleLink(7)
    frame = LocalFrame(47.0, 8.0)

    def wp(seq: int, x: float, y: float) -> MissionItem:
        lat, lon = frame.to_geodetic(x, y)
        return MissionItem(seq=seq, command=16, frame=6, lat_deg=lat, lon_deg=lon, alt_m=300.0)

    t = 0.0
    uploaded = moded = False
    while t < 90.0:
        t = round(t + 0.05, 2)
        aircraft.step(t)
        for _, data in endpoint.poll(t):
            link.receive(data, t)
        out = link.poll(t)
        if out:
            endpoint.receive("c", out, t)
        if t >= 1.0 and not uploaded:
            link.upload_mission([wp(0, 0, 0), wp(1, 1500, 0), wp(2, 1500, 1500)], t)
            uploaded = True
        if link.mission_status is TransferStatus.ACCEPTED and not moded:
            link.set_mode(Mode.AUTO, t)
            moded = True
    assert link.mission_status is TransferStatus.ACCEPTED
    assert link.state.mode == Mode.AUTO
    assert link.command_results.get(176) == 0  # DO_SET_MODE accepted
    assert 1 in link.reached  # the first waypoint was reached
    x, y = frame.to_local(link.state.lat_deg, link.state.lon_deg)
    assert x > 1200.0 and y > 300.0  # turned north toward the second waypoint


def test_the_link_remembers_a_bounded_number_of_reached_items() -> None:
    link = VehicleLink(7)
    vehicle = mavlink2.MAVLink(None, 7, 1)
    for seq in range(10 * REACHED_KEPT):
        link.receive(bytes(vehicle.mission_item_reached_encode(seq % 65536).pack(vehicle)), seq * 0.1)
    assert len(link.reached) == REACHED_KEPT and link.reached[-1] == 10 * REACHED_KEPT - 1
    assert link.state.last_reached == 10 * REACHED_KEPT - 1


def test_a_guarded_step_counts_in_flight_and_raises_in_strict_mode(monkeypatch: pytest.MonkeyPatch) -> None:
    from companion.reporter import Reporter

    def broken() -> None:
        raise KeyError("a bug")

    reporter = Reporter(3, 1.0)
    monkeypatch.setenv("SWARM_STRICT", "1")
    with pytest.raises(KeyError):
        reporter.guarded("step", broken)
    monkeypatch.setenv("SWARM_STRICT", "0")
    reporter.guarded("step", broken)
    assert reporter.errors == {"step: KeyError": 1}
