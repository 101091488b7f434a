"""The ground-station object both shells drive, on a fake clock: no sockets, no store.

What the live shell (gcs.runner) and the lockstep shell (swarm.lockstep) both rely on: ids in
order, a start's timeline under it (the network's faults first), change records the store can
write in order, the bus messages dispatched, and the queued, preempt, cancel and deadline paths.
"""

from __future__ import annotations

from typing import Any

from companion.net.commands import Area, Assemble, Avoid, Drop, Faults, Formation, Hold, Rtl, Switch
from companion.net.kinds import CommandKind, CommandState
from companion.net.messages import Ack, Beacon, Plan, Progress
from companion.net.schedule import Schedule
from station.director import Timing
from station.ground import GroundStation, body_of
from station.scenario import parse_scenario
from vehicle.control import Control

TIMING = Timing(Schedule(settle_s=5.0), margin_s=10.0, margin_share=0.0)
V = Switch(formation=Formation(shape="v"))
LINE = Switch(formation=Formation(shape="line_abreast"))
SCENARIO: dict[str, Any] = {
    "name": "station-test",
    "aircraft": {"count": 3, "initial": {"positions": [[0, 0], [0, 100], [0, 200]]}},
    "network": {"loss": 0.1},
    "timeline": [
        {"command": "switch", "formation": {"shape": "v"}},
        {"command": "drop", "aircraft": [3], "at_s": 30},
    ],
}


def beacon(aircraft_id: int) -> Beacon:
    return Beacon(aircraft_id, 0.0, 0.0, 0.0, 300.0, 30.0, 0.0, 90.0, 0, 0)


def all_report(station: GroundStation, command_id: int, status: str, now_s: float, **kw: Any) -> None:
    for i in (1, 2, 3):
        assert station.on_message(Progress(i, command_id, status, 1, **kw), now_s)


def test_a_start_queues_its_timeline_behind_the_networks_faults_and_records_every_change() -> None:
    station = GroundStation([1, 2, 3], TIMING, first_id=7)
    start = station.start(parse_scenario(SCENARIO), 0.0, scenario_id="s1", body={"scenario_id": "s1"})
    assert (start.command_id, start.entry_ids) == (7, [8, 9, 10])
    created = station.drain_changes()
    assert [(c.command_id, c.kind, c.state) for c in created] == [
        (7, CommandKind.START, CommandState.EXECUTING),
        (8, CommandKind.FAULTS, CommandState.QUEUED),
        (9, CommandKind.SWITCH, CommandState.QUEUED),
        (10, CommandKind.DROP, CommandState.QUEUED),
        (8, CommandKind.FAULTS, CommandState.QUEUED),  # then as the director queued them
        (9, CommandKind.SWITCH, CommandState.QUEUED),
        (10, CommandKind.DROP, CommandState.QUEUED),
    ]
    assert all(c.new is not None and c.new.scenario_id == "s1" for c in created[:4])
    assert created[1].new is not None and created[1].new.body == {
        "topology": "full",
        **body_of(station.tracked(8).spec),
    }  # type: ignore[union-attr]
    assert [c.queued_behind for c in created[4:]] == [None, 8, 9]
    orders = station.step(0.0)
    assert [(o.command_id, o.kind) for o in orders] == [
        (8, "faults"),
        (9, "switch"),
    ]  # faults wait for nothing
    assert isinstance(orders[0].spec, Faults) and orders[0].spec.loss == 0.1
    station.settle(orders[0], None, 0.0)  # lockstep: the medium took it
    assert station.tracked(8).state == CommandState.DONE  # type: ignore[union-attr]
    all_report(station, 9, "executing", 1.0, planned_arrival_s=60.0, plan_complete=True)
    switch = station.tracked(9)
    assert switch is not None and switch.state == CommandState.EXECUTING
    assert (switch.planned_arrival_s, switch.plan_complete, switch.deadline_s) == (60.0, True, 75.0)
    all_report(station, 9, "done", 20.0)
    assert station.step(20.0) == []  # the drop waits for its at_s, from the timeline's start
    drop = station.step(30.0)
    assert [(o.command_id, o.members) for o in drop] == [(10, (1, 2))]
    for i in (1, 2):
        station.on_message(Progress(i, 10, "done"), 92.0)
    station.on_message(Progress(3, 10, "done"), 92.0)
    changes = station.drain_changes()
    assert changes[-1].command_id == 7 and changes[-1].state == CommandState.DONE  # the start ends last
    assert station.starts == {} and station.idle


def test_a_newer_start_supersedes_the_older_ones_commands() -> None:
    station = GroundStation([1, 2, 3], TIMING)
    first = station.start(parse_scenario(SCENARIO), 0.0, start_s=0.0)
    station.step(0.0)
    station.drain_changes()
    second = station.start(parse_scenario(SCENARIO), 5.0, start_s=5.0)
    states = {c.command_id: c.state for c in station.drain_changes()}
    running, queued = first.entry_ids[1], first.entry_ids[2]
    assert states[first.command_id] == CommandState.SUPERSEDED
    assert (states[running], states[queued]) == (CommandState.SUPERSEDED, CommandState.CANCELLED)
    assert second.command_id in station.starts and first.command_id not in station.starts


def test_queued_cancel_preempt_and_deadline_through_the_station() -> None:
    station = GroundStation([1, 2, 3], TIMING)
    a = station.submit(V, 0.0)
    b = station.submit(LINE, 0.0)
    (sent,) = station.step(0.0)
    assert sent.command_id == a and station.tracked(b).queued_behind == a  # type: ignore[union-attr]
    assert station.cancel(b, 1.0) is None
    assert station.cancel(a, 1.0) == f"command {a} is sent: only a queued command can be cancelled"
    c = station.submit(LINE, 2.0, preempt=True)
    (preempting,) = station.step(2.0)
    assert preempting.command_id == c
    assert station.tracked(a).state == CommandState.SUPERSEDED  # type: ignore[union-attr]
    assert station.tracked(b).state == CommandState.CANCELLED  # type: ignore[union-attr]
    for t in range(3, 200):  # the members never answer: the planning deadline ends it
        station.on_message(Ack(1, c), float(t))
        station.step(float(t))
    ended = station.tracked(c)
    assert (
        ended is not None
        and ended.state == CommandState.FAILED
        and ended.reason.startswith("deadline passed")
    )


def test_bus_messages_reach_the_station_and_others_do_not() -> None:
    station = GroundStation([1, 2], TIMING)
    command_id = station.submit(V, 0.0)
    station.step(0.0)
    assert station.on_message(beacon(1), 0.5)
    assert station.director.liveness.ever_heard(1)
    assert station.on_message(Progress(2, command_id, "planning", errors={"bus.Plan: KeyError": 3}), 1.0)
    assert station.companion_errors == {(2, "bus.Plan: KeyError"): 3}
    assert not station.on_message(Plan(1, command_id, 5, 0), 1.0)
    assert station.on_message(Ack(1, command_id, ok=False, detail="no launch"), 1.5)
    tracked = station.tracked(command_id)
    assert tracked is not None and tracked.state == CommandState.FAILED
    assert tracked.reason == "aircraft 1 refused the command: no launch"


def test_an_undeliverable_order_fails_its_command_with_the_reason() -> None:
    station = GroundStation([1], TIMING)
    station.submit(V, 0.0)
    (order,) = station.step(0.0)
    station.undeliverable(order, "no bus", 0.0)
    tracked = station.tracked(order.command_id)
    assert tracked is not None and (tracked.state, tracked.reason) == (CommandState.FAILED, "no bus")


def test_an_aircraft_a_console_took_over_is_left_out_until_its_beacons_say_swarm_again() -> None:
    station = GroundStation([1, 2, 3], TIMING)
    running = station.submit(V, 0.0)
    station.step(0.0)
    for i in (1, 2, 3):
        station.on_message(beacon(i), 0.5)
    station.on_message(Beacon(3, 0.0, 0.0, 0.0, 300.0, 30.0, 0.0, 90.0, 0, 0, [], Control.CONSOLE), 1.0)
    for i in (1, 2):  # the running command no longer waits for aircraft 3
        station.on_message(Progress(i, running, "done"), 2.0)
    station.step(2.0)
    assert station.tracked(running).state == CommandState.DONE  # type: ignore[union-attr]
    later = station.submit(LINE, 3.0)
    (order,) = station.step(3.0)
    assert (order.command_id, order.members) == (later, (1, 2))
    for i in (1, 2):
        station.on_message(Progress(i, later, "done"), 4.0)
    for i in (1, 2, 3):  # aircraft 3 released: its companion beacons swarm control again
        station.on_message(beacon(i), 5.0)
    station.step(5.0)
    third = station.submit(V, 6.0)
    (order,) = station.step(6.0)
    assert (order.command_id, order.members) == (third, (1, 2, 3))


def test_an_rtl_cancels_the_queued_flights_but_not_the_networks_faults_and_ends_the_start() -> None:
    station = GroundStation([1, 2, 3], TIMING)
    start = station.start(parse_scenario(SCENARIO), 0.0, wait_for_swarm=True)  # waits: nothing heard
    station.drain_changes()
    rtl = station.submit(Rtl(), 1.0)
    faults, switch, drop = start.entry_ids
    assert station.tracked(faults).state == CommandState.QUEUED  # type: ignore[union-attr]
    for cancelled in (switch, drop):
        t = station.tracked(cancelled)
        assert t is not None and (t.state, t.reason) == (CommandState.CANCELLED, f"cancelled by rtl {rtl}")
    ended = {c.command_id: c for c in station.drain_changes()}
    assert (ended[start.command_id].state, ended[start.command_id].reason) == (
        CommandState.SUPERSEDED,
        f"superseded by rtl {rtl}",
    )
    (order,) = station.step(1.0)
    assert (order.command_id, order.kind) == (rtl, "rtl")  # sent at once: it preempts


def test_an_aircraft_a_command_was_not_sent_to_has_no_say_in_it() -> None:
    station = GroundStation([1, 2, 3], TIMING)
    station.on_message(Beacon(3, 0.0, 0.0, 0.0, 300.0, 30.0, 0.0, 90.0, 0, 0, [], Control.CONSOLE), 0.0)
    command_id = station.submit(V, 0.0)
    (order,) = station.step(0.0)
    assert order.members == (1, 2)
    station.on_message(Progress(3, command_id, "failed", detail="forged or confused"), 1.0)
    station.on_message(Ack(3, command_id, ok=False, detail="refused by a non-member"), 1.0)
    assert station.tracked(command_id).state == CommandState.SENT  # type: ignore[union-attr]
    for i in (1, 2):
        station.on_message(Progress(i, command_id, "done"), 2.0)
    assert station.tracked(command_id).state == CommandState.DONE  # type: ignore[union-attr]


def finish(
    station: GroundStation, command_id: int, now_s: float, members: tuple[int, ...] = (1, 2, 3)
) -> None:
    for i in members:
        station.on_message(Progress(i, command_id, "done"), now_s)


def test_the_formation_in_effect_is_the_newest_sent_flight_commands() -> None:
    station = GroundStation([1, 2, 3], TIMING)
    assert station.formation_in_effect() is None  # nothing sent
    column = Formation(shape="column", spacing_m=120.0)
    assemble = station.submit(Assemble(point=(0.0, 2000.0), formation=column), 0.0)
    switch = station.submit(V, 0.0)
    assert station.formation_in_effect() is None  # queued is not sent
    station.step(0.0)
    assert station.formation_in_effect() == column
    for t in (5.0, 10.0):  # repeated while unacknowledged: still the assembly's
        station.step(t)
        assert station.formation_in_effect() == column
    finish(station, assemble, 11.0)
    assert station.formation_in_effect() == column  # done: the swarm holds it
    station.step(11.0)
    assert station.formation_in_effect() == V.formation
    flight = station.flight_in_effect()
    assert flight is not None and (flight.command_id, flight.members) == (switch, frozenset({1, 2, 3}))
    finish(station, switch, 12.0)
    station.submit(Faults(loss=0.2), 12.0)  # the network, not the flight
    station.step(12.0)
    assert station.formation_in_effect() == V.formation
    drop = station.submit(Drop(aircraft=[3]), 13.0)
    station.step(13.0)
    assert station.formation_in_effect() == V.formation  # a drop without formation keeps the one before
    flight = station.flight_in_effect()
    assert flight is not None and (flight.command_id, flight.members) == (drop, frozenset({1, 2}))
    finish(station, drop, 14.0, (1, 2))
    reform = Drop(aircraft=[2], formation=Formation(shape="line_abreast"))
    reform_id = station.submit(reform, 14.0)
    station.step(14.0)
    assert station.formation_in_effect() == reform.formation  # a drop with one reforms into it
    finish(station, reform_id, 15.0, (1,))
    avoid = Avoid(area=Area(center=(0.0, 0.0), length_m=1000.0, width_m=1000.0), reform=column)
    avoid_id = station.submit(avoid, 16.0)
    station.step(16.0)
    assert station.formation_in_effect() == column  # its reform
    for t in range(17, 400):  # never answered: it fails at its deadline and is still what was flown
        station.step(float(t))
    assert station.tracked(avoid_id).state == CommandState.FAILED  # type: ignore[union-attr]
    assert station.formation_in_effect() == column


def test_rtl_and_hold_circle_and_a_drop_after_them_leaves_the_swarm_circling() -> None:
    for stop in (Rtl(), Hold()):
        station = GroundStation([1, 2, 3], TIMING)
        station.submit(V, 0.0)
        station.step(0.0)
        assert station.formation_in_effect() == V.formation
        station.submit(stop, 1.0)
        station.step(1.0)
        assert station.formation_in_effect() is None
        flight = station.flight_in_effect()
        assert flight is not None and flight.circling
        station.submit(Drop(aircraft=[3], formation=Formation(shape="column")), 2.0, preempt=True)
        station.step(2.0)  # each companion on a circle stays on it (companion.agent)
        assert station.formation_in_effect() is None
        station.submit(LINE, 3.0, preempt=True)
        station.step(3.0)
        assert station.formation_in_effect() == LINE.formation  # flying a formation again


def test_an_order_that_never_left_leaves_the_formation_flown_before() -> None:
    station = GroundStation([1, 2, 3], TIMING)
    station.submit(V, 0.0)
    station.step(0.0)
    station.submit(LINE, 1.0, preempt=True)
    (order,) = station.step(1.0)
    station.undeliverable(order, "no bus", 1.0)
    assert station.formation_in_effect() == V.formation
    lonely = GroundStation([1], TIMING)
    lonely.submit(V, 0.0)
    (order,) = lonely.step(0.0)
    lonely.undeliverable(order, "no bus", 0.0)
    assert lonely.formation_in_effect() is None and lonely.flight_in_effect() is None
