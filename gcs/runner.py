"""The director on the ground station: one lifespan task around `station.director.Director`.

`CommandRunner` is the I/O shell of the pure director: REST routes and scenario starts submit
commands through it (stored first, so each has its id and is visible at once), the bus receiver
hands it every verified envelope (`on_envelope`), and `run()` steps the director on the swarm
clock, puts the orders it returns on the bus (a command that cannot be delivered fails with
the reason) and writes every change into the store. It wakes on each envelope and at least
every `TICK_S` wall seconds (deadlines, a drop's `at_s`, a timeline waiting for the swarm).

A started scenario is a `start` command whose timeline entries (its network faults first, as
a `faults` command, then every timeline entry) are queued with it; it is `executing` until
each entry has ended, then `done`, or `failed` with the first failed entry's reason. A newer
start supersedes an older one: its queued entries are cancelled, its running one superseded.
Commands left unfinished when the ground station stops end `failed` ("the ground station
stopped"); any found unfinished in the store at start-up end `failed` ("ground station
restarted").
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Callable
from typing import Any

from fastapi.concurrency import run_in_threadpool

from companion.net.commands import CommandSpec, Drop, Faults
from companion.net.messages import Ack, Beacon, Progress
from companion.net.wire import Envelope
from gcs.scenario_input import validate_scenario
from gcs.state import GcsState
from gcs.store import CommandRecord, ScenarioRecord
from station.director import Director, Timing, Tracked
from station.scenario import Scenario

log = logging.getLogger(__name__)
TICK_S = 0.1  # wall seconds between director steps when nothing arrives
STOPPED = "the ground station stopped"
RESTARTED = "ground station restarted"
ERRORS_PREFIX = "errors."  # Progress metrics counting what a companion could not handle


def timeline_entries(scenario: Scenario) -> list[tuple[CommandSpec, float]]:
    """A scenario's timeline as (command, at_s): its network faults first, if any."""
    network = scenario.network
    head: list[tuple[CommandSpec, float]] = [(network.channel(), 0.0)] if network.faulty() else []
    return head + [(e, e.at_s if isinstance(e, Drop) else 0.0) for e in scenario.timeline]


def body_of(spec: CommandSpec) -> dict[str, Any]:
    """The command as stored and shown: its fields without `command` (a faults command: only those given)."""
    return spec.model_dump(mode="json", exclude={"command"}, exclude_unset=isinstance(spec, Faults))


class CommandRunner:
    """Runs the director for `state` on `clock` (swarm seconds); see the module docstring."""

    def __init__(self, state: GcsState, clock: Callable[[], float], timing: Timing) -> None:
        self.state = state
        self.clock = clock
        self.director = Director((a.id for a in state.settings.aircraft), timing)
        self.starts: dict[int, list[int]] = {}  # start command id -> its timeline's command ids
        self._wake = asyncio.Event()

    # ------------------------------------------------------------------ commands in
    async def submit(
        self,
        kind: str,
        spec: CommandSpec,
        body: dict[str, Any],
        *,
        preempt: bool = False,
        scenario_id: str | None = None,
    ) -> CommandRecord:
        """Store and queue one command; `kind` and `body` as the client sent them."""
        store = self.state.store
        record = await run_in_threadpool(store.add_command, kind, body, scenario_id)
        self.state.commands_accepted[kind] += 1
        self.director.submit(record.id, spec, self.clock(), preempt=preempt)
        self._step()  # sent at once when nothing is in its way, so the answer says so
        return await self._settle(record.id)

    async def cancel(self, command_id: int) -> str | None:
        """Cancel a queued command; None when done, else why not."""
        error = self.director.cancel(command_id, self.clock())
        if error is None:
            await self._settle(command_id)
        return error

    async def start_record(self, record: ScenarioRecord) -> CommandRecord:
        """Start a stored scenario: its origin and obstacles go to the map, its setup to every
        command, the start is recorded, and its timeline is queued under a `start` command."""
        state = self.state
        validated = validate_scenario(record.body)
        state.fleet.set_origin(validated.origin)
        state.overlay = validated.overlay
        self.director.setup = validated.scenario.setup()
        now = self.clock()
        for old_start, ids in self.starts.items():
            self.director.supersede(ids, now, "superseded by a newer start")
            await self._end_start(old_start, "superseded", "superseded by a newer start")
        self.starts.clear()
        body = {"scenario_id": record.id, "scenario": record.body}
        start = await run_in_threadpool(state.store.add_command, "start", body, record.id, "executing")
        state.commands_accepted["start"] += 1
        await run_in_threadpool(state.store.record_start, record.id, start.id)
        entries = []
        for spec, at_s in timeline_entries(validated.scenario):
            stored = await run_in_threadpool(state.store.add_command, spec.command, body_of(spec), record.id)
            entries.append((stored.id, spec, at_s))
        self.starts[start.id] = [command_id for command_id, _, _ in entries]
        self.director.submit_timeline(entries, now, wait_for_swarm=True)
        return await self._settle(start.id)

    def on_envelope(self, envelope: Envelope) -> None:
        """A verified bus message: progress, refusals and beacons go to the director."""
        m, now, director = envelope.message, self.clock(), self.director
        if isinstance(m, Progress):
            for name, count in m.metrics.items():
                if name.startswith(ERRORS_PREFIX):
                    self.state.companion_errors[(m.aircraft_id, name.removeprefix(ERRORS_PREFIX))] = count
            director.on_progress(
                m.aircraft_id, m.command_id, m.status, m.comm_rounds, m.metrics, now, m.detail
            )
        elif isinstance(m, Ack):
            director.on_ack(m.aircraft_id, m.command_id, m.ok, m.detail, now)
        elif isinstance(m, Beacon):
            director.on_beacon(m, now)
        else:
            return
        self._wake.set()

    # ------------------------------------------------------------------ loop
    def recover(self) -> int:
        """Before anything is submitted: commands an earlier run left unfinished end failed."""
        failed = self.state.store.fail_unfinished(RESTARTED)
        if failed:
            log.warning("%d commands left unfinished by an earlier run failed: %s", failed, RESTARTED)
        return failed

    async def run(self) -> None:
        """Until cancelled: step the director, send, store; unfinished commands fail on the way out."""
        try:
            while True:
                self._wake.clear()
                self._step()
                await self._persist()
                with contextlib.suppress(TimeoutError):
                    async with asyncio.timeout(TICK_S):
                        await self._wake.wait()
        finally:
            self.state.store.fail_unfinished(STOPPED)

    def _step(self) -> None:
        """Step the director now and put what it sends on the bus; undeliverable orders fail."""
        now = self.clock()
        for order in self.director.step(now):
            error = self.state.sink.send(order)
            if error is not None:
                self.director.fail(order.command_id, now, error)

    # ------------------------------------------------------------------ store
    async def _settle(self, command_id: int) -> CommandRecord:
        """Write pending changes, wake the loop, and return the command as stored now."""
        await self._persist()
        self._wake.set()
        record = await run_in_threadpool(self.state.store.get_command, command_id)
        assert record is not None
        return record

    async def _persist(self) -> None:
        changes = self.director.drain_changes()
        if changes:
            await run_in_threadpool(self._write, changes)
        for start_id, ids in list(self.starts.items()):
            entries = [self.director.commands[i] for i in ids]
            if all(t.terminal for t in entries):
                failed = [t for t in entries if t.state == "failed"]
                reason = (
                    f"command {failed[0].command_id} ({failed[0].spec.command}): {failed[0].reason}"
                    if failed
                    else ""
                )
                await self._end_start(start_id, "failed" if failed else "done", reason)
                del self.starts[start_id]

    def _write(self, changes: list[Tracked]) -> None:
        store = self.state.store
        for t in changes:
            metrics = {**t.metrics, **({"deadline_s": t.deadline_s} if t.deadline_s is not None else {})}
            store.update_command(t.command_id, t.state, t.comm_rounds, metrics, t.reason, t.queued_behind)
            if t.terminal and t.state != "done":
                log.warning("command %d (%s) %s: %s", t.command_id, t.spec.command, t.state, t.reason)

    async def _end_start(self, start_id: int, status: str, reason: str) -> None:
        count = {"commands": float(len(self.starts.get(start_id, [])))}
        await run_in_threadpool(self.state.store.update_command, start_id, status, None, count, reason)
