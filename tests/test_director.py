"""The director (station/director.py) on a fake clock: queue, lifecycle, deadlines, timelines.

Pure: every call takes `now_s`, nothing sleeps, so each rule is checked at the exact swarm
second it must fire (and one tick before, where it must not).
"""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.net.commands import Drop, Faults, Formation, Switch
from companion.net.kinds import TERMINAL_STATES
from companion.net.messages import Beacon, Progress
from companion.net.schedule import Schedule
from station.director import Director, Timing

V = Switch(formation=Formation(shape="v"))
LINE = Switch(formation=Formation(shape="line_abreast"))
TIMING = Timing(Schedule(settle_s=5.0), margin_s=10.0, margin_share=0.0)


def beacon(aircraft_id: int, heard: list[tuple[int, float]] | None = None) -> Beacon:
    return Beacon(aircraft_id, 0.0, 0.0, 0.0, 300.0, 30.0, 0.0, 90.0, 0, 65535, heard or [])


def report(
    d: Director,
    ids: list[int],
    command_id: int,
    status: str,
    now_s: float,
    planned_arrival_s: float | None = None,
) -> None:
    for i in ids:
        d.on_progress(Progress(i, command_id, status, 1, planned_arrival_s=planned_arrival_s), now_s)


def test_commands_run_one_at_a_time_in_order_and_say_what_they_wait_for() -> None:
    d = Director([1, 2, 3], TIMING)
    d.submit(1, V, 0.0)
    d.submit(2, LINE, 0.0)
    assert [o.command_id for o in d.step(0.0)] == [1]
    assert (d.commands[2].state, d.commands[2].queued_behind) == ("queued", 1)
    d.submit(3, V, 1.0)
    assert d.commands[3].queued_behind == 2
    report(d, [1, 2], 1, "done", 2.0)
    d.on_ack(3, 1, True, "", 2.0)
    assert d.commands[1].state == "executing" and d.step(2.0) == []  # aircraft 3 has not reported
    report(d, [3], 1, "done", 3.0)
    assert d.commands[1].state == "done" and d.commands[1].ended_s == 3.0
    assert d.commands[2].queued_behind is None
    sent = d.step(3.0)
    assert [o.command_id for o in sent] == [2] and sent[0].members == (1, 2, 3) and sent[0].issued_s == 3.0
    assert d.commands[3].queued_behind == 2


def test_state_follows_the_least_advanced_member_and_failure_carries_the_reason() -> None:
    d = Director([1, 2], TIMING)
    d.submit(1, V, 0.0)
    d.step(0.0)
    report(d, [1], 1, "accepted", 0.5)
    assert d.commands[1].state == "sent"
    report(d, [1, 2], 1, "planning", 1.0)
    report(d, [1], 1, "executing", 2.0, planned_arrival_s=100.0)
    assert d.commands[1].state == "planning"
    d.on_progress(Progress(2, 1, "failed", 2, detail="no route: turn radius"), 3.0)
    assert (d.commands[1].state, d.commands[1].reason) == ("failed", "aircraft 2: no route: turn radius")
    report(d, [1, 2], 1, "done", 4.0)  # a final state stays
    assert d.commands[1].state == "failed"


def test_a_refusal_fails_the_command_with_why() -> None:
    d = Director([1, 2], TIMING)
    d.submit(1, V, 0.0)
    d.step(0.0)
    d.on_ack(1, 1, True, "", 0.1)
    assert d.commands[1].state == "sent"
    d.on_ack(2, 1, False, "switch: formation.shape: bad", 0.2)
    assert (d.commands[1].state, d.commands[1].reason) == (
        "failed",
        "aircraft 2 refused the command: switch: formation.shape: bad",
    )


def test_the_deadline_comes_from_the_plan_and_ends_a_silent_command() -> None:
    d = Director([1, 2], TIMING)
    d.submit(1, V, 0.0)
    d.step(0.0)
    planning = TIMING.planning_deadline_s(0.0)
    assert d.commands[1].deadline_s == planning
    report(d, [1, 2], 1, "executing", 5.0, planned_arrival_s=200.0)
    assert d.commands[1].deadline_s == 200.0 + 5.0 + 10.0
    report(d, [1], 1, "done", 212.0)
    d.step(215.0)
    assert d.commands[1].state == "executing"
    d.step(215.1)
    tracked = d.commands[1]
    assert (
        tracked.state == "failed"
        and tracked.reason == "deadline passed: aircraft [2] not done by t = 215.0 s"
    )


def test_nobody_answering_fails_at_the_planning_deadline() -> None:
    d = Director([1], TIMING)
    d.submit(1, V, 0.0)
    d.step(0.0)
    deadline = TIMING.planning_deadline_s(0.0)
    d.step(deadline)
    assert d.commands[1].state == "sent"
    d.step(deadline + 0.1)
    assert d.commands[1].state == "failed" and "not planned" in d.commands[1].reason


def test_preempt_supersedes_the_running_command_and_the_queue_goes_on_after_it() -> None:
    d = Director([1], TIMING)
    d.submit(1, V, 0.0)
    d.submit(2, LINE, 0.0)
    d.step(0.0)
    d.submit(3, V, 1.0, preempt=True)
    assert [o.command_id for o in d.step(1.0)] == [3]
    assert (d.commands[1].state, d.commands[1].reason) == ("superseded", "superseded by command 3")
    assert d.commands[2].queued_behind == 3
    report(d, [1], 3, "done", 2.0)
    assert [o.command_id for o in d.step(2.0)] == [2]


def test_only_a_queued_command_can_be_cancelled() -> None:
    d = Director([1], TIMING)
    d.submit(1, V, 0.0)
    d.submit(2, LINE, 0.0)
    d.submit(3, V, 0.0)
    d.step(0.0)
    assert d.cancel(1, 1.0) == "command 1 is sent: only a queued command can be cancelled"
    assert d.cancel(9, 1.0) == "no command 9"
    assert d.cancel(2, 1.0) is None
    assert d.commands[2].state == "cancelled" and d.commands[3].queued_behind == 1
    report(d, [1], 1, "done", 2.0)
    assert [o.command_id for o in d.step(2.0)] == [3]


def test_faults_go_out_at_once_and_wait_for_nothing() -> None:
    d = Director([1, 2], TIMING)
    d.submit(1, V, 0.0)
    d.step(0.0)
    report(d, [1, 2], 1, "planning", 0.2)
    d.submit(2, LINE, 0.5)
    d.submit(3, Faults(loss=0.2), 1.0)
    sent = d.step(1.0)
    assert [o.command_id for o in sent] == [3] and d.commands[2].state == "queued"
    report(d, [1, 2], 3, "done", 1.5)
    assert d.commands[3].state == "done" and d.commands[1].state == "planning"


def test_a_drop_waits_for_its_time_and_leaves_its_aircraft_out_of_what_follows() -> None:
    d = Director([1, 2, 3], TIMING)
    entries = [(1, V, 0.0), (2, Drop(aircraft=[3], at_s=30.0), 30.0), (3, LINE, 0.0)]
    d.submit_timeline(entries, 0.0, start_s=0.0)
    d.step(0.0)
    report(d, [1, 2, 3], 1, "done", 10.0)
    assert d.step(29.9) == [] and d.commands[2].state == "queued"
    drop = d.step(30.0)
    assert [o.command_id for o in drop] == [2] and drop[0].members == (1, 2)
    report(d, [1, 2], 2, "done", 40.0)  # aircraft 3 is gone: it is not waited for
    assert d.commands[2].state == "done"
    assert d.step(40.0)[0].members == (1, 2)


def test_a_timeline_waits_for_the_whole_swarm_then_settles() -> None:
    d = Director([1, 2], TIMING)
    d.submit_timeline([(1, Faults(loss=0.1), 0.0), (2, V, 0.0)], 10.0, wait_for_swarm=True)
    d.submit(3, LINE, 11.0)  # a REST command posted during the launch goes after the timeline
    d.on_beacon(beacon(1), 9.0)  # heard before the start: does not count
    assert d.step(12.0) == []
    d.on_beacon(beacon(1), 12.5)
    d.on_beacon(beacon(2), 13.0)
    assert d.step(13.0) == []  # all heard now: one settling second more
    assert [o.command_id for o in d.step(14.0)] == [1, 2]
    assert d.commands[3].queued_behind == 2


def test_a_silent_swarm_fails_the_whole_timeline_with_who_is_missing() -> None:
    d = Director([1, 2], TIMING)
    d.submit_timeline([(1, V, 0.0), (2, LINE, 0.0)], 0.0, wait_for_swarm=True)
    d.on_beacon(beacon(1), 1.0)
    d.step(TIMING.swarm_timeout_s)
    assert d.commands[1].state == "queued"
    d.step(TIMING.swarm_timeout_s + 0.1)
    reasons = {d.commands[i].reason for i in (1, 2)}
    assert reasons == {"not started: aircraft [2] not heard on the swarm bus"}
    assert {d.commands[i].state for i in (1, 2)} == {"failed"}


def test_a_newer_start_cancels_the_queued_and_supersedes_the_running() -> None:
    d = Director([1], TIMING)
    d.submit_timeline([(1, V, 0.0), (2, LINE, 0.0)], 0.0, start_s=0.0)
    d.step(0.0)
    d.supersede([1, 2], 5.0, "superseded by a newer start")
    assert (d.commands[1].state, d.commands[2].state) == ("superseded", "cancelled")
    assert d.idle


def test_hold_between_commands() -> None:
    d = Director([1], Timing(dwell_s=60.0))
    d.submit(1, V, 0.0)
    d.submit(2, LINE, 0.0)
    d.step(0.0)
    report(d, [1], 1, "done", 100.0)
    assert d.step(159.9) == []
    assert [o.command_id for o in d.step(160.0)] == [2]


def test_a_command_goes_out_again_until_every_member_has_acked_it() -> None:
    d = Director([1, 2, 3], TIMING)
    d.submit(1, V, 0.0)
    (first,) = d.step(0.0)
    d.on_ack(1, 1, True, "", 0.1)
    assert d.step(0.4) == []
    again = d.step(0.5)  # the retransmission period of the schedule
    assert again == [first] and again[0].issued_s == 0.0  # the same order: every member plans alike
    d.on_ack(2, 1, True, "", 0.6)
    report(d, [3], 1, "planning", 0.7)  # progress counts as an acknowledgement
    assert d.step(1.0) == [] and d.step(5.0) == []


def test_a_member_lost_on_the_way_is_not_waited_for() -> None:
    d = Director([1, 2, 3], TIMING)
    for i in (1, 2, 3):
        d.on_beacon(beacon(i), 0.0)
    d.submit(1, V, 0.0)
    d.step(0.0)
    d.on_beacon(beacon(1, heard=[(2, 0.0)]), 3.0)  # 3 went silent; 2 is heard by 1 only
    report(d, [1, 2], 1, "done", 3.5)
    d.step(3.5)
    assert d.commands[1].state == "executing"
    d.step(4.1)  # 4 s (the peer timeout) after anyone heard 3
    assert d.commands[1].state == "done" and d.lost(4.1) == {3}
    d.submit(2, LINE, 5.0)
    assert d.step(5.0)[0].members == (1, 2)  # a lost member is not sent the next command either
    d.on_beacon(beacon(3), 6.0)  # it is back
    assert d.lost(6.0) == set()


def test_a_member_never_heard_is_lost_a_peer_timeout_after_the_bus_was_first_heard() -> None:
    """An aircraft lost before its first beacon: the others are heard, it never is; the
    command must not wait for it until its deadline."""
    d = Director([1, 2, 3], TIMING)
    d.submit(1, V, 0.0)
    d.step(0.0)
    for at in (0.5, 3.0):
        d.on_beacon(beacon(1), at)
        d.on_beacon(beacon(2), at)
    report(d, [1, 2], 1, "done", 3.0)
    d.step(4.4)
    assert d.commands[1].state == "executing" and d.lost(4.4) == set()
    d.step(4.6)  # the peer timeout after the first beacon of anyone
    assert d.commands[1].state == "done" and d.lost(4.6) == {3}
    assert Director([1]).lost(100.0) == set()  # a director that hears no bus judges nobody lost


def test_a_member_heard_again_is_waited_for_again() -> None:
    """A member the radio hid for a while (not lost) still has to finish: losing it from the
    expected set for good would let the command end without it, or never."""
    d = Director([1, 2], TIMING)
    for i in (1, 2):
        d.on_beacon(beacon(i), 0.0)
    d.submit(1, V, 0.0)
    d.step(0.0)
    d.on_beacon(beacon(1), 4.0)
    d.step(4.5)  # 2 unheard for 4.5 s: lost, not waited for
    assert d.commands[1].expected == {1}
    d.on_beacon(beacon(2), 5.0)
    report(d, [1], 1, "done", 5.0)
    d.step(5.0)
    assert d.commands[1].expected == {1, 2} and d.commands[1].state == "executing"
    report(d, [2], 1, "done", 6.0)
    assert d.commands[1].state == "done"


def test_re_plans_move_the_deadline_at_most_to_twice_the_first_plans_time() -> None:
    d = Director([1, 2], TIMING)
    d.submit(1, V, 10.0)
    d.step(10.0)
    report(d, [1, 2], 1, "executing", 12.0, planned_arrival_s=100.0)
    first = 100.0 + 5.0 + 10.0
    assert d.commands[1].deadline_s == first
    report(d, [1], 1, "executing", 50.0, planned_arrival_s=150.0)  # a re-plan: later arrival
    assert d.commands[1].deadline_s == 150.0 + 15.0
    report(d, [2], 1, "executing", 90.0, planned_arrival_s=400.0)  # re-plan after re-plan
    cap = first + (first - 10.0)
    assert d.commands[1].deadline_s == cap == TIMING.deadline_cap_s(10.0, first)
    d.step(cap + 0.1)
    tracked = d.commands[1]
    assert tracked.state == "failed" and "the latest deadline re-plans may move it to" in tracked.reason


def test_a_command_whose_every_member_is_lost_says_so_at_its_deadline() -> None:
    d = Director([1, 2], TIMING)
    for i in (1, 2):
        d.on_beacon(beacon(i), 0.0)
    d.submit(1, V, 0.0)
    d.step(0.0)
    deadline = TIMING.planning_deadline_s(0.0)
    d.step(deadline + 0.1)
    tracked = d.commands[1]
    assert tracked.state == "failed" and tracked.reason == (
        "deadline passed: every aircraft it was sent to ([1, 2]) is lost"
    )


def test_every_submitted_id_is_tracked_once() -> None:
    d = Director([1], TIMING)
    d.submit(1, V, 0.0)
    with pytest.raises(ValueError, match="submitted before"):
        d.submit(1, V, 0.0)


EVENTS = st.lists(
    st.tuples(
        st.sampled_from(["submit", "preempt", "faults", "cancel", "progress", "fail", "tick"]),
        st.integers(1, 3),  # aircraft or command pick
        st.sampled_from(["accepted", "planning", "executing", "done", "failed"]),
    ),
    max_size=60,
)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(EVENTS)
def test_any_sequence_of_inputs_ends_every_command_in_one_terminal_state(events: list) -> None:
    """Whatever arrives in whatever order, once time runs on every command ends terminal, once."""
    d = Director([1, 2, 3], TIMING)
    now, next_id = 0.0, 1
    ended: dict[int, str] = {}
    for kind, pick, status in events:
        now += 1.0
        if kind in ("submit", "preempt", "faults"):
            spec = Faults(loss=0.1) if kind == "faults" else V
            d.submit(next_id, spec, now, preempt=kind == "preempt")
            next_id += 1
        elif kind == "cancel" and d.commands:
            d.cancel(1 + (pick * 7) % len(d.commands), now)
        elif kind in ("progress", "fail") and d.commands:
            command_id = 1 + (pick * 5) % len(d.commands)
            d.on_progress(Progress(pick, command_id, "failed" if kind == "fail" else status, 1), now)
        d.step(now)
        for t in d.commands.values():
            if t.terminal:
                assert ended.setdefault(t.command_id, t.state) == t.state  # a final state never changes
    for _ in range(200):  # time runs on with no answers: deadlines end everything
        now += 50.0
        d.step(now)
    assert all(t.state in TERMINAL_STATES for t in d.commands.values())
    assert d.idle


def test_an_arrival_out_of_reach_cannot_move_the_deadline_past_the_longest_flight() -> None:
    from station.director import MAX_FLIGHT_S

    d = Director([1, 2], TIMING)
    d.submit(1, V, 0.0)
    d.step(0.0)
    report(d, [2], 1, "executing", 1.0, planned_arrival_s=1e300)  # a bug, or a bad clock, first
    report(d, [1], 1, "executing", 1.0, planned_arrival_s=100.0)
    deadline = d.commands[1].deadline_s
    assert deadline == 0.0 + MAX_FLIGHT_S + 5.0 + 10.0  # issued + longest flight + settle + margin
    d.step(deadline + 0.1)
    assert d.commands[1].state == "failed" and "deadline passed" in d.commands[1].reason


def test_ended_commands_beyond_the_newest_kept_are_forgotten_but_pinned_ones_stay() -> None:
    from station.director import MAX_ENDED_KEPT

    d = Director([1], TIMING)
    d.pinned.add(1)  # e.g. an entry of a start still running
    count = MAX_ENDED_KEPT + 50
    for command_id in range(1, count + 1):
        d.submit(command_id, V, float(command_id))
        d.step(float(command_id))
        report(d, [1], command_id, "done", float(command_id) + 0.5)
        d.drain_changes()
    assert all(t.terminal for t in d.commands.values())
    assert 1 in d.commands  # pinned
    assert len(d.commands) == MAX_ENDED_KEPT  # the pinned one among them
    assert set(d.commands) == {1, *range(count - MAX_ENDED_KEPT + 2, count + 1)}  # and the newest
    d.on_progress(Progress(1, 2, "failed", 1), float(count))  # a late report of a forgotten one
    assert 2 not in d.commands and d.drain_changes() == []
