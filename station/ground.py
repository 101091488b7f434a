"""The ground station without I/O: the one object both runtimes drive.

`GroundStation` owns what the ground station does besides sockets, SQLite and the clock:
command ids, the director, scenario starts and their timelines, the dispatch of verified bus
messages (Progress, Ack, Beacon) and the change records the store writes. The live shell
(`gcs.runner`: asyncio, SQLite, the bus socket) and the lockstep shell (`swarm.lockstep`: the
simulated clock, the in-memory medium) feed it messages and `now_s` and put on their network
what `step` returns. They differ only in what they pass in: the `Timing` (its `Schedule`,
the live one for the clock's speedup or the lockstep agents' own, and margins such as the
lockstep hold between commands) and how a start begins (lockstep at time 0, live once
every member has been heard on the bus).

A started scenario is a `start` record whose timeline (its network faults first, as a `faults`
command, then every timeline entry with its `at_s`) is queued with it; it is `executing` until
each entry has ended, then `done`, or `failed` with the first failed entry's reason. A newer
start supersedes an older one: its queued entries are cancelled, its running one superseded.

`formation_in_effect()` is the formation the swarm should be in now, from the flight commands
sent (what the ground station's plots measure the formation error against).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from companion.net.commands import (
    Assemble,
    Avoid,
    CommandSpec,
    Drop,
    Faults,
    Formation,
    Hold,
    Order,
    Rtl,
    Switch,
)
from companion.net.kinds import CommandKind, CommandState
from companion.net.messages import Ack, Beacon, Message, Progress
from station.director import Director, Timing, Tracked
from station.scenario import Scenario

SUPERSEDED_BY_START = "superseded by a newer start"
NOT_LAUNCHED = (
    "every aircraft is still on its catapult and no launch is queued: start a scenario whose"
    " timeline assembles the swarm first"
)
_NOT_FLOWN = (CommandState.FAILED, CommandState.CANCELLED, CommandState.SUPERSEDED)


@dataclass(frozen=True, slots=True)
class TimelineEntry:
    """One command of a scenario's timeline, with the scenario time it may start at."""

    spec: CommandSpec
    at_s: float


def timeline_of(scenario: Scenario) -> list[TimelineEntry]:
    """A scenario's timeline as commands: its network faults first (if any), then each entry."""
    network = scenario.network
    head = [TimelineEntry(network.channel(), 0.0)] if network.faulty() else []
    return head + [TimelineEntry(e, e.at_s if isinstance(e, Drop) else 0.0) for e in scenario.timeline]


def body_of(spec: CommandSpec) -> dict[str, Any]:
    """The command as stored and shown: its fields without `command` (a faults command: only those given)."""
    return spec.model_dump(
        mode="json", exclude={"command"}, exclude_unset=isinstance(spec, Faults), by_alias=True
    )


@dataclass(frozen=True, slots=True)
class NewCommand:
    """What the store keeps of a command from its creation on."""

    body: dict[str, Any]
    scenario_id: str | None


@dataclass(frozen=True, slots=True)
class CommandChange:
    """One command as it stands now, for the store: `new` the first time it appears."""

    command_id: int
    kind: CommandKind
    state: CommandState
    reason: str = ""
    queued_behind: int | None = None
    comm_rounds: int | None = None
    metrics: dict[str, float] = field(default_factory=dict)
    deadline_s: float | None = None
    planned_arrival_s: float | None = None
    plan_complete: bool = False
    members: tuple[int, ...] = ()  # the aircraft it was sent to (none before it is sent)
    new: NewCommand | None = None


@dataclass(frozen=True, slots=True)
class FlightInEffect:
    """The newest flight command sent and what it leaves the swarm flying: `formation` (None
    while it circles), `members` the aircraft it was sent to, `circling` after an rtl or hold
    (a drop then re-plans nothing: each companion stays on its circle)."""

    command_id: int
    formation: Formation | None
    members: frozenset[int]
    circling: bool = False


def flight_after(before: FlightInEffect | None, order: Order) -> FlightInEffect:
    """What the swarm flies once `order` (a flight command, sent for the first time) is out."""
    spec, members = order.spec, frozenset(order.members)
    if isinstance(spec, Rtl | Hold):
        return FlightInEffect(order.command_id, None, members, circling=True)
    if isinstance(spec, Drop):
        if before is not None and before.circling:
            return FlightInEffect(order.command_id, None, members, circling=True)
        kept = None if before is None else before.formation
        return FlightInEffect(order.command_id, spec.formation or kept, members)
    assert not isinstance(spec, Faults)
    return FlightInEffect(order.command_id, spec.final_formation, members)


@dataclass(slots=True)
class Start:
    """A running scenario start: its record's id and the ids of its timeline's commands (how it
    ends goes to the store as a change record)."""

    command_id: int
    entry_ids: list[int]


class GroundStation:
    """Commands in, orders out, changes for the store (see the module docstring)."""

    def __init__(self, members: Iterable[int], timing: Timing, *, first_id: int = 1) -> None:
        self.director = Director(members, timing)
        self.starts: dict[int, Start] = {}  # running starts by their command id
        self.companion_errors: dict[tuple[int, str], int] = {}  # (aircraft, reason) -> count
        self._next_id = first_id
        self._pending: list[CommandChange] = []  # created commands and ended starts, in order
        self._flight: FlightInEffect | None = None  # the newest flight command sent
        self._flight_before: FlightInEffect | None = None  # and the one before it

    # ------------------------------------------------------------------ commands in
    def submit(
        self,
        spec: CommandSpec,
        now_s: float,
        *,
        preempt: bool = False,
        body: dict[str, Any] | None = None,
        scenario_id: str | None = None,
    ) -> int:
        """Queue one command; its id. `body` is what is stored and shown (default: the command's
        fields). An `rtl` or `hold` always preempts, and cancels every command queued."""
        command_id = self._allocate(CommandKind(spec.command), body or body_of(spec), scenario_id)
        if isinstance(spec, Rtl | Hold):
            self._stop_flights(f"{spec.command} {command_id}", now_s)
            preempt = True
        self.director.submit(command_id, spec, now_s, preempt=preempt)
        return command_id

    def _stop_flights(self, by: str, now_s: float) -> None:
        """An `rtl` or `hold` ends the flying the swarm was told to do: every queued flight command
        is cancelled (a faults command stays: it changes the network, not the flight) and every
        running start ends superseded."""
        director = self.director
        flights = [i for i in director.queue if not isinstance(director.commands[i].spec, Faults)]
        director.supersede(flights, now_s, f"cancelled by {by}")
        for start in list(self.starts.values()):
            self._pending.append(self._end_start(start, CommandState.SUPERSEDED, f"superseded by {by}"))

    def refusal(self, spec: CommandSpec, on_catapult: bool) -> str | None:
        """Why a command cannot be flown yet, or None: a formation command while every aircraft
        waits on its catapult (`on_catapult`, as the shell's telemetry says) and no launch is
        queued, running or done would be planned from the catapult and never flown."""
        if on_catapult and isinstance(spec, Switch | Avoid) and not self.launch_queued():
            return NOT_LAUNCHED
        return None

    def launch_queued(self) -> bool:
        """An assembly is queued, running or done: the swarm is, or will be, launched."""
        return any(
            isinstance(t.spec, Assemble) and t.state not in _NOT_FLOWN
            for t in self.director.commands.values()
        )

    def cancel(self, command_id: int, now_s: float) -> str | None:
        """Cancel a queued command; None when done, else why not."""
        return self.director.cancel(command_id, now_s)

    def start(
        self,
        scenario: Scenario,
        now_s: float,
        *,
        scenario_id: str | None = None,
        body: dict[str, Any] | None = None,
        start_s: float | None = None,
        wait_for_swarm: bool = False,
    ) -> Start:
        """Start a scenario: its setup goes with every command, older starts end, and its
        timeline is queued under a `start` record. Its entries' `at_s` count from `start_s`,
        or (`wait_for_swarm`) from when every member has been heard on the bus."""
        director = self.director
        director.setup = scenario.setup()
        for old in list(self.starts.values()):
            director.supersede(old.entry_ids, now_s, SUPERSEDED_BY_START)
            self._pending.append(self._end_start(old, CommandState.SUPERSEDED, SUPERSEDED_BY_START))
        start_id = self._allocate(CommandKind.START, body or {}, scenario_id, CommandState.EXECUTING)
        entries = [
            (self._allocate(CommandKind(e.spec.command), body_of(e.spec), scenario_id), e.spec, e.at_s)
            for e in timeline_of(scenario)
        ]
        director.submit_timeline(entries, now_s, start_s=start_s, wait_for_swarm=wait_for_swarm)
        start = Start(start_id, [command_id for command_id, _, _ in entries])
        self.starts[start_id] = start
        director.pinned |= set(start.entry_ids)  # read until the start ends (drain_changes)
        return start

    def on_message(self, message: Message, now_s: float) -> bool:
        """A verified bus message; whether it was one for the ground station."""
        director = self.director
        if isinstance(message, Progress):
            for reason, count in message.errors.items():
                self.companion_errors[(message.aircraft_id, reason)] = count
            director.on_progress(message, now_s)
        elif isinstance(message, Ack):
            director.on_ack(message.aircraft_id, message.command_id, message.ok, message.detail, now_s)
        elif isinstance(message, Beacon):
            director.on_beacon(message, now_s)
        else:
            return False
        return True

    # ------------------------------------------------------------------ orders out
    def step(self, now_s: float) -> list[Order]:
        """Advance to now_s; the orders to put on the bus, in order."""
        orders = self.director.step(now_s)
        for order in orders:
            first_time = self._flight is None or order.command_id != self._flight.command_id
            if not isinstance(order.spec, Faults) and first_time:  # (a repeat is of the newest)
                self._flight_before, self._flight = self._flight, flight_after(self._flight, order)
        return orders

    def undeliverable(self, order: Order, error: str, now_s: float) -> None:
        """An order the shell could not put on the bus: its command fails with the reason (and,
        the first time, never having reached the swarm, leaves it flying what it flew before)."""
        self.director.fail(order.command_id, now_s, error)
        first_send = order.issued_s == now_s  # a repeat goes out a retransmit period later
        if first_send and self._flight is not None and self._flight.command_id == order.command_id:
            self._flight, self._flight_before = self._flight_before, None

    def flight_in_effect(self) -> FlightInEffect | None:
        """The newest flight command sent (assemble, switch, avoid, drop, rtl, hold), whatever its
        state now: a failed or superseded one still left the swarm flying towards its formation."""
        return self._flight

    def formation_in_effect(self) -> Formation | None:
        """The formation the swarm should be in now: the newest sent flight command's final
        formation (a drop without one keeps the one before); None while it circles (rtl, hold,
        and a drop after them: the companions stay on their circles) or before anything was sent."""
        return None if self._flight is None else self._flight.formation

    def settle(self, order: Order, error: str | None, now_s: float) -> None:
        """An order the shell carried out itself (lockstep's medium takes a faults command)."""
        self.director.settle(order.command_id, now_s, error)

    @property
    def idle(self) -> bool:
        return self.director.idle

    def tracked(self, command_id: int) -> Tracked | None:
        return self.director.commands.get(command_id)

    # ------------------------------------------------------------------ changes for the store
    def drain_changes(self) -> list[CommandChange]:
        """What changed since the last call, in the order the store must write it: commands
        created (with what the store keeps of them), then each command whose state or figures
        changed, once, then the starts that ended."""
        out, self._pending = self._pending, []
        out += [self._change_of(t) for t in self.director.drain_changes()]
        for start in list(self.starts.values()):
            entries = [self.director.commands[i] for i in start.entry_ids]
            if all(t.terminal for t in entries):
                failed = [t for t in entries if t.state == CommandState.FAILED]
                first = failed[0] if failed else None
                reason = (
                    ""
                    if first is None
                    else f"command {first.command_id} ({first.spec.command}): {first.reason}"
                )
                out.append(
                    self._end_start(start, CommandState.FAILED if failed else CommandState.DONE, reason)
                )
        return out

    def _allocate(
        self,
        kind: CommandKind,
        body: dict[str, Any],
        scenario_id: str | None,
        state: CommandState = CommandState.QUEUED,
    ) -> int:
        command_id = self._next_id
        self._next_id += 1
        self._pending.append(CommandChange(command_id, kind, state, new=NewCommand(body, scenario_id)))
        return command_id

    def _end_start(self, start: Start, state: CommandState, reason: str) -> CommandChange:
        del self.starts[start.command_id]
        self.director.pinned -= set(start.entry_ids)
        count = {"commands": float(len(start.entry_ids))}
        return CommandChange(start.command_id, CommandKind.START, state, reason, metrics=count)

    @staticmethod
    def _change_of(t: Tracked) -> CommandChange:
        return CommandChange(
            t.command_id,
            CommandKind(t.spec.command),
            t.state,
            t.reason,
            t.queued_behind,
            t.comm_rounds,
            dict(t.metrics),
            t.deadline_s,
            t.planned_arrival_s,
            t.plan_complete,
            tuple(sorted(t.members)),
        )
