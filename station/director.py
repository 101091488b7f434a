"""The director: the ground station's command queue and lifecycle, as a pure state machine.

One ordered queue holds every command, a scenario's timeline entries and REST commands alike;
one runs at a time. `submit` queues a command (`queued`, behind the one before it); `step(now_s)`
sends the head of the queue once the running one has ended (and its `not_before_s` has come),
folds what the members reported into the command's state and ends commands whose deadline has
passed; `on_progress`/`on_ack`/`on_beacon` take what the bus brought (beacons tell it who is
alive, as the companions judge it: a member lost on the way is not waited for). A command with
`preempt` supersedes the running one (`superseded`); `cancel` takes a queued one out
(`cancelled`). Every command reaches exactly one terminal state: done, failed (with a
reason), superseded or cancelled, at the latest at its deadline, which the plan gives: the
planned arrival the members report, plus settling and a margin.

No I/O and no clock: `station.ground.GroundStation` owns it, and both shells (the ground
station's `gcs.runner` and the lockstep runtime `swarm.lockstep`) drive that one object.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field

from companion.net.commands import CommandSpec, Drop, Faults, Order, Setup
from companion.net.kinds import TERMINAL_STATES, CommandState, ProgressStatus
from companion.net.liveness import Liveness
from companion.net.messages import GCS_ID, Beacon, Progress
from companion.net.schedule import Schedule
from station.progress import summarise
from vehicle.control import Control

# A running command's state for the least advanced status its members report.
_ADVANCED = {
    ProgressStatus.ACCEPTED: CommandState.SENT,
    ProgressStatus.PLANNING: CommandState.PLANNING,
    ProgressStatus.EXECUTING: CommandState.EXECUTING,
}


# The longest flight a command may plan (swarm seconds): 50 km of planning span flown at a
# slow 15 m/s is under an hour.
MAX_FLIGHT_S = 3600.0
MAX_ENDED_KEPT = 256  # ended commands the director holds (pinned ones always among them)


@dataclass(frozen=True, slots=True)
class Timing:
    """The swarm's schedule (the companions'), from which deadlines follow, and the director's own
    margins (swarm seconds)."""

    schedule: Schedule = field(default_factory=Schedule)
    margin_s: float = 60.0  # added to every deadline
    margin_share: float = 0.2  # and this share of the planned flight time
    dwell_s: float = 0.0  # after a command ends, before the next is sent
    swarm_settle_s: float = 1.0  # a timeline that waits for the swarm: this long after all are heard
    swarm_timeout_s: float = 120.0  # and fails when they are not all heard this long after its start

    def planning_deadline_s(self, issued_s: float) -> float:
        """By when every member must have planned (reported executing) a command issued then."""
        s = self.schedule
        rounds = s.command_lead_s + s.plan_lead_s + (s.max_rounds + s.courtesy_rounds + 2) * s.round_period_s
        return issued_s + rounds + self.margin_s

    def flight_deadline_s(self, issued_s: float, planned_arrival_s: float) -> float:
        """By when a command whose latest planned arrival is `planned_arrival_s` must be done. An
        arrival further than MAX_FLIGHT_S from the issue counts as that far: one member's
        report (a bug, a bad clock) cannot move the deadline out of reach."""
        flight_s = min(max(0.0, planned_arrival_s - issued_s), MAX_FLIGHT_S)
        return issued_s + flight_s + self.schedule.settle_s + self.margin_s + self.margin_share * flight_s

    def deadline_cap_s(self, issued_s: float, first_deadline_s: float) -> float:
        """The latest a command's deadline may move to as re-plans push its arrival back: twice the
        time its first plan was given. A swarm that keeps re-planning (members lost and heard
        again on a bad radio) fails the command instead of keeping it open for good."""
        return first_deadline_s + (first_deadline_s - issued_s)


@dataclass(slots=True)
class Tracked:
    """One command as the director follows it."""

    command_id: int
    spec: CommandSpec
    submitted_s: float
    preempt: bool = False
    not_before_s: float | None = None  # not sent before this swarm time
    timeline: Timeline | None = None  # the scenario timeline it belongs to, if any
    state: CommandState = CommandState.QUEUED
    reason: str = ""
    queued_behind: int | None = None  # the command it waits for, while queued
    issued_s: float | None = None
    members: frozenset[int] = frozenset()  # the aircraft it was sent to
    expected: frozenset[int] = frozenset()  # the aircraft that must report done: members not lost now
    reports: dict[int, Progress] = field(default_factory=dict)  # each member's latest
    acked: set[int] = field(default_factory=set)  # members that acknowledged it
    refusals: dict[int, str] = field(default_factory=dict)  # aircraft -> why it refused
    order: Order | None = None  # as sent (repeated unchanged until every member has acked it)
    sent_s: float | None = None  # when it last went out
    comm_rounds: int = 0
    metrics: dict[str, float] = field(default_factory=dict)  # shown, never decided on
    planned_arrival_s: float | None = None  # the latest any member planned
    plan_complete: bool = False  # every member that planned did so from every pose
    deadline_s: float | None = None
    deadline_cap_s: float | None = None  # set by the first planned arrival (`Timing.deadline_cap_s`)
    ended_s: float | None = None

    @property
    def terminal(self) -> bool:
        return self.state in TERMINAL_STATES


@dataclass(slots=True)
class Timeline:
    """A scenario's timeline: its entries' `at_s` count from `start_s`, given or set when it starts.

    With `wait_for_swarm` it starts once every member has been heard on the bus since
    `created_s` (and `Timing.swarm_settle_s` more, so the companions know each other too).
    """

    created_s: float
    start_s: float | None = None
    wait_for_swarm: bool = False
    heard_all_s: float | None = None


class Director:
    """The command queue of one swarm (see the module docstring)."""

    def __init__(self, members: Iterable[int], timing: Timing | None = None) -> None:
        self.timing = timing or Timing()
        self.members: set[int] = set(members)
        self.setup: Setup | None = None  # what the companions plan with (the started scenario's)
        self.commands: dict[int, Tracked] = {}
        self.queue: list[int] = []  # waiting, in order
        self.active: int | None = None  # sent and not ended (a formation command)
        self.in_flight: set[int] = set()  # faults commands sent and not ended (they wait for nothing)
        self.liveness = Liveness(GCS_ID, self.timing.schedule.peer_timeout_s)  # as the companions see it
        self.last_end_s = -math.inf
        self._changed: list[int] = []
        self._ended: deque[int] = deque()  # ended commands still held, in the order they ended
        self.pinned: set[int] = set()  # ended or not, never forgotten (a running start's entries)
        self._bus_heard_s: float | None = None  # when the first beacon of anyone was heard
        self.controls: dict[int, int] = {}  # aircraft -> who controls it, as its latest beacon says

    # ------------------------------------------------------------------ inputs
    def submit(
        self,
        command_id: int,
        spec: CommandSpec,
        now_s: float,
        *,
        preempt: bool = False,
        not_before_s: float | None = None,
        timeline: Timeline | None = None,
    ) -> Tracked:
        """Queue a command (preempt: at the front, superseding the running one when it is sent)."""
        if command_id in self.commands:
            raise ValueError(f"command {command_id} was submitted before")
        tracked = Tracked(command_id, spec, now_s, preempt, not_before_s, timeline)
        self.commands[command_id] = tracked
        if preempt:
            self.queue.insert(0, command_id)
        else:
            self.queue.append(command_id)
        self._requeue()
        self._changed.append(command_id)
        return tracked

    def submit_timeline(
        self,
        entries: Iterable[tuple[int, CommandSpec, float]],
        now_s: float,
        *,
        start_s: float | None = None,
        wait_for_swarm: bool = False,
    ) -> Timeline:
        """Queue a timeline's (command id, command, at_s) entries in order; `at_s` counts from
        `start_s`, or from when the timeline starts (see `Timeline`)."""
        timeline = Timeline(now_s, start_s, wait_for_swarm)
        for command_id, spec, at_s in entries:
            self.submit(command_id, spec, now_s, not_before_s=at_s, timeline=timeline)
        return timeline

    def cancel(self, command_id: int, now_s: float, reason: str = "cancelled") -> str | None:
        """Take a queued command out (`cancelled`); None when done, else why not."""
        tracked = self.commands.get(command_id)
        if tracked is None:
            return f"no command {command_id}"
        if tracked.state != CommandState.QUEUED:
            return f"command {command_id} is {tracked.state}: only a queued command can be cancelled"
        self.queue.remove(command_id)
        self._end(tracked, CommandState.CANCELLED, now_s, reason)
        self._requeue()
        return None

    def on_beacon(self, beacon: Beacon, now_s: float) -> None:
        """A beacon heard (with the peers its sender heard): who is alive, as the companions judge it."""
        if self._bus_heard_s is None:
            self._bus_heard_s = now_s
        self.liveness.on_beacon(beacon, now_s)
        self.controls[beacon.aircraft_id] = beacon.control

    def lost(self, now_s: float) -> set[int]:
        """Members silent for everyone for a peer timeout (they are not waited for): since last
        heard, or, for one never heard, since the bus was first heard at all (an aircraft lost
        before its first beacon would otherwise be waited for until the deadline)."""
        liveness = self.liveness
        unheard_too_long = self._bus_heard_s is not None and now_s - self._bus_heard_s > liveness.timeout_s
        return {i for i in self.members - liveness.alive(now_s) if unheard_too_long or liveness.ever_heard(i)}

    def unavailable(self, now_s: float) -> set[int]:
        """Members the swarm cannot count on now: lost, or (as their latest beacon says) taken over
        by a console or flying their own failsafe. Commands are sent without them and do not wait
        for them; they are members again once their beacons say the swarm controls them."""
        controlled_elsewhere = {i for i, c in self.controls.items() if c != Control.SWARM}
        return self.lost(now_s) | (controlled_elsewhere & self.members)

    def on_ack(self, aircraft_id: int, command_id: int, ok: bool, detail: str, now_s: float) -> None:
        """A member acknowledged a command; ok=False refuses it (the reason fails the command)."""
        tracked = self.commands.get(command_id)
        if tracked is None or tracked.terminal or aircraft_id not in tracked.members:
            return
        tracked.acked.add(aircraft_id)
        if not ok:
            tracked.refusals[aircraft_id] = detail or "refused"
            self._fold(tracked, now_s)

    def on_progress(self, progress: Progress, now_s: float) -> None:
        """A member's progress on a command; folded into the command's state at once."""
        tracked = self.commands.get(progress.command_id)
        if tracked is None or tracked.issued_s is None or progress.aircraft_id not in tracked.members:
            return  # not sent yet, or from an aircraft it was not sent to: it has no say
        tracked.reports[progress.aircraft_id] = progress
        self._fold(tracked, now_s)

    # ------------------------------------------------------------------ step
    def step(self, now_s: float) -> list[Order]:
        """Advance to now_s: end overdue commands, send what is due; returns the orders to send.

        Formation commands go one at a time in queue order; a faults command goes as soon as it
        is queued (it changes the network, not the formation, so it waits for nothing but the
        start of its timeline)."""
        lost = self.unavailable(now_s)
        for command_id in [*self.in_flight, *([self.active] if self.active is not None else [])]:
            tracked = self.commands[command_id]
            if tracked.members - lost != tracked.expected:
                self._fold(tracked, now_s)
            if not tracked.terminal and tracked.deadline_s is not None and now_s > tracked.deadline_s:
                self._end(tracked, CommandState.FAILED, now_s, self._overdue_reason(tracked))
        if self.active is not None and self.queue and (head := self.commands[self.queue[0]]).preempt:
            self._end(
                self.commands[self.active],
                CommandState.SUPERSEDED,
                now_s,
                f"superseded by command {head.command_id}",
            )
        out = self._repeats(now_s)
        blocked = self.active is not None or now_s < self.last_end_s + self.timing.dwell_s
        for command_id in list(self.queue):
            tracked = self.commands[command_id]
            if tracked.timeline is not None and not self._started(tracked.timeline, now_s):
                break  # nothing goes out before an earlier timeline has started
            if now_s < self._not_before_s(tracked):
                blocked = True
                continue
            if isinstance(tracked.spec, Faults):
                out.append(self._send(tracked, now_s))
            elif not blocked or (tracked.preempt and self.active is None):
                out.append(self._send(tracked, now_s))
                blocked = True
            else:
                blocked = True
        return out

    def _repeats(self, now_s: float) -> list[Order]:
        """Sent commands that some member has not acknowledged yet go out again, unchanged."""
        out = []
        for command_id in sorted([*self.in_flight, *([self.active] if self.active is not None else [])]):
            t = self.commands[command_id]
            due = t.sent_s is not None and now_s >= t.sent_s + self.timing.schedule.retransmit_s
            if t.order is not None and due and not t.members <= t.acked | t.reports.keys():
                t.sent_s = now_s
                out.append(t.order)
        return out

    def fail(self, command_id: int, now_s: float, reason: str) -> None:
        """End a command that cannot go on (e.g. it could not be delivered) as failed."""
        tracked = self.commands[command_id]
        if not tracked.terminal:
            if command_id in self.queue:
                self.queue.remove(command_id)
            self._end(tracked, CommandState.FAILED, now_s, reason)

    def settle(self, command_id: int, now_s: float, error: str | None) -> None:
        """End a sent command that its runtime carried out itself (lockstep's network takes a
        faults command on its medium): done, or failed with the error."""
        tracked = self.commands[command_id]
        if not tracked.terminal:
            self._end(
                tracked, CommandState.DONE if error is None else CommandState.FAILED, now_s, error or ""
            )

    def supersede(self, command_ids: Iterable[int], now_s: float, reason: str) -> None:
        """End these commands: a queued one is cancelled, a running one superseded (a newer start)."""
        for command_id in command_ids:
            tracked = self.commands[command_id]
            if tracked.state == CommandState.QUEUED:
                self.queue.remove(command_id)
                self._end(tracked, CommandState.CANCELLED, now_s, reason)
            elif not tracked.terminal:
                self._end(tracked, CommandState.SUPERSEDED, now_s, reason)
        self._requeue()

    def drain_changes(self) -> list[Tracked]:
        """The commands whose state, reports or figures changed since the last call, once each.
        Then it holds at most MAX_ENDED_KEPT ended commands, the pinned ones and the newest of
        the others: the older are forgotten (the store keeps every one; late reports for them are
        ignored), so a ground station up for weeks holds a bounded number."""
        ids, self._changed = dict.fromkeys(self._changed), []
        changed = [self.commands[i] for i in ids]
        if len(self._ended) > MAX_ENDED_KEPT:
            old = [i for i in self._ended if i not in self.pinned]
            gone = set(old[: len(self._ended) - MAX_ENDED_KEPT])
            for command_id in gone:
                del self.commands[command_id]
            self._ended = deque(i for i in self._ended if i not in gone)
        return changed

    @property
    def idle(self) -> bool:
        """Nothing running, in flight or queued."""
        return self.active is None and not self.in_flight and not self.queue

    # ------------------------------------------------------------------ internals
    def _not_before_s(self, tracked: Tracked) -> float:
        at = tracked.not_before_s
        if at is None:
            return -math.inf
        start = tracked.timeline.start_s if tracked.timeline is not None else tracked.submitted_s
        return -math.inf if start is None else start + at

    def _started(self, timeline: Timeline, now_s: float) -> bool:
        """Whether the timeline has started (starting it now if it may); fails it on a silent swarm."""
        if timeline.start_s is not None:
            return True
        if timeline.wait_for_swarm:
            silent = sorted(i for i in self.members if not self.liveness.heard_since(i, timeline.created_s))
            if silent:
                if now_s > timeline.created_s + self.timing.swarm_timeout_s:
                    why = f"not started: aircraft {silent} not heard on the swarm bus"
                    for command_id in [c for c in self.queue if self.commands[c].timeline is timeline]:
                        self.fail(command_id, now_s, why)
                return False
            if timeline.heard_all_s is None:
                timeline.heard_all_s = now_s
            if now_s < timeline.heard_all_s + self.timing.swarm_settle_s:
                return False
        timeline.start_s = now_s
        return True

    def _send(self, tracked: Tracked, now_s: float) -> Order:
        self.queue.remove(tracked.command_id)
        if isinstance(tracked.spec, Drop):
            self.members -= set(tracked.spec.aircraft)
        tracked.state = CommandState.SENT
        tracked.issued_s = now_s
        tracked.members = frozenset(self.members - self.unavailable(now_s))
        tracked.expected = tracked.members
        tracked.deadline_s = self.timing.planning_deadline_s(now_s)
        if isinstance(tracked.spec, Faults):
            self.in_flight.add(tracked.command_id)
        else:
            self.active = tracked.command_id
        self._requeue()
        self._changed.append(tracked.command_id)
        tracked.order = Order(
            tracked.command_id, tracked.spec, now_s, tuple(sorted(tracked.members)), self.setup
        )
        tracked.sent_s = now_s
        return tracked.order

    def _fold(self, tracked: Tracked, now_s: float) -> None:
        """Fold the reports into figures and (unless ended: a final state stays) the state."""
        # a member lost or out of the swarm's control is waited for again once back
        tracked.expected = tracked.members - self.unavailable(now_s)
        summary = summarise(tracked.reports, tracked.expected)
        tracked.comm_rounds = summary.comm_rounds
        tracked.metrics = summary.metrics
        tracked.planned_arrival_s = summary.planned_arrival_s
        tracked.plan_complete = summary.plan_complete
        self._changed.append(tracked.command_id)
        if tracked.terminal:
            return
        if tracked.refusals:
            who, why = min(tracked.refusals.items())
            self._end(tracked, CommandState.FAILED, now_s, f"aircraft {who} refused the command: {why}")
        elif summary.status == ProgressStatus.FAILED:
            self._end(tracked, CommandState.FAILED, now_s, summary.reason)
        elif summary.status == ProgressStatus.DONE:
            self._end(tracked, CommandState.DONE, now_s)
        else:
            tracked.state = _ADVANCED[summary.status]
            arrival = summary.planned_arrival_s
            if arrival is not None and tracked.issued_s is not None:
                deadline = self.timing.flight_deadline_s(tracked.issued_s, arrival)
                if tracked.deadline_cap_s is None:
                    tracked.deadline_cap_s = self.timing.deadline_cap_s(tracked.issued_s, deadline)
                tracked.deadline_s = min(deadline, tracked.deadline_cap_s)

    def _overdue_reason(self, tracked: Tracked) -> str:
        if not tracked.expected:
            return f"deadline passed: every aircraft it was sent to ({sorted(tracked.members)}) is lost"
        missing = sorted(
            i
            for i in tracked.expected
            if (r := tracked.reports.get(i)) is None or r.status != ProgressStatus.DONE
        )
        phase = "planned" if tracked.state == CommandState.SENT else "done"
        why = f"deadline passed: aircraft {missing} not {phase} by t = {tracked.deadline_s:.1f} s"
        if tracked.deadline_s == tracked.deadline_cap_s:
            why += " (the latest deadline re-plans may move it to)"
        return why

    def _end(self, tracked: Tracked, state: CommandState, now_s: float, reason: str = "") -> None:
        if not tracked.terminal:
            self._ended.append(tracked.command_id)
        tracked.state = state
        tracked.reason = reason
        tracked.ended_s = now_s
        tracked.queued_behind = None
        self._changed.append(tracked.command_id)
        self.in_flight.discard(tracked.command_id)
        if self.active == tracked.command_id:
            self.active = None
            self.last_end_s = now_s
            self._requeue()

    def _requeue(self) -> None:
        """Each queued command waits for the one before it (the head for the running one)."""
        before = self.active
        for command_id in self.queue:
            tracked = self.commands[command_id]
            if tracked.queued_behind != before:
                tracked.queued_behind = before
                self._changed.append(command_id)
            before = command_id
