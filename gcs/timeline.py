"""Playing a started scenario's timeline: each command on the bus once the one before is done.

`timeline_steps(scenario)` is the pure part: the scenario's network faults as a first
"faults" command (live companions apply them to their bus, as the lockstep medium does), then
every timeline entry as the bus `Command` kind and body the companions understand, built as
the lockstep runtime builds them (`swarm.lockstep._timeline_entry`): assemble carries the
launch (point, interval, heading and the launch order 1..n), a drop loses its `at_s` (it
waits for it here instead) and its formation when none is given.

`TimelineRunner` is the shell, one task in the app lifespan. `start(...)` queues a scenario
(a newer start supersedes a running one). Playing it: wait until every member's beacon has
been heard on the bus (the companions must know each other before a plan), then per step
wait for its `at_s` (scenario seconds on the swarm clock since the timeline began), store and
send it like a REST command (`submit_command`, so `GET /api/commands/{id}` shows it) and wait
until its stored status is final (the bus sink folds every current member's Progress; a
drop shrinks the members). A command that is not done within `command_timeout_s` swarm
seconds is failed. The scenario's `start` command mirrors the run: executing, then done
once every step is done, or failed with the reason in its metrics.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from fastapi.concurrency import run_in_threadpool

from companion.net.commands import CommandSpec, Drop, Faults
from gcs.api.routes.common import submit_command
from gcs.scenario_input import validate_scenario
from gcs.sink import FINAL_STATUSES, apply_progress
from gcs.state import GcsState
from gcs.store import CommandRecord, ScenarioRecord
from swarm.scenario import Scenario

log = logging.getLogger(__name__)
POLL_S = 0.1  # wall seconds between looks at a command's stored status


@dataclass(frozen=True, slots=True)
class TimelineStep:
    """One command of a timeline; `at_s` = scenario seconds before which it is not sent."""

    spec: CommandSpec
    at_s: float = 0.0


def timeline_steps(scenario: Scenario) -> list[TimelineStep]:
    """The scenario's timeline as commands, in order; first its network faults, if any."""
    faults = scenario.network.fault_spec()
    steps = [] if faults is None else [TimelineStep(Faults.model_validate(faults))]
    for entry in scenario.timeline:
        steps.append(TimelineStep(entry, entry.at_s if isinstance(entry, Drop) else 0.0))
    return steps


@dataclass(frozen=True, slots=True)
class TimelineStart:
    scenario_id: str
    start_command_id: int
    steps: list[TimelineStep]


class TimelineFailed(RuntimeError):
    """The timeline stops here; the message is stored as the start command's error."""


class TimelineRunner:
    """Plays started scenarios on `state`'s sink; `clock` is the swarm clock (swarm seconds)."""

    def __init__(
        self,
        state: GcsState,
        clock: Callable[[], float],
        *,
        speedup: float = 1.0,
        ready_timeout_s: float = 120.0,
        settle_s: float = 1.0,
        command_timeout_s: float = 1800.0,
    ) -> None:
        self.state = state
        self.clock = clock
        self.speedup = speedup
        self.ready_timeout_s = ready_timeout_s  # wall seconds for the whole swarm to be heard
        self.settle_s = settle_s  # wall seconds after that, so the companions have heard each other
        self.command_timeout_s = command_timeout_s  # swarm seconds
        self._queue: asyncio.Queue[TimelineStart] = asyncio.Queue()
        self._current: tuple[TimelineStart, asyncio.Task[None]] | None = None

    def start(self, scenario: Scenario, scenario_id: str, start_command_id: int) -> None:
        self._queue.put_nowait(TimelineStart(scenario_id, start_command_id, timeline_steps(scenario)))

    async def start_record(self, record: ScenarioRecord) -> CommandRecord:
        """Start a stored scenario: its origin and obstacles go to the map, the start is recorded,
        and its timeline is queued under a `start` command (returned)."""
        validated = validate_scenario(record.body)
        self.state.fleet.set_origin(validated.origin)
        self.state.overlay = validated.overlay
        self.state.setup = validated.scenario.setup()
        body = {"scenario_id": record.id, "scenario": record.body}
        command = await submit_command(self.state, "start", None, body, record.id)
        await run_in_threadpool(self.state.store.record_start, record.id, command.id)
        self.start(validated.scenario, record.id, command.id)
        return command

    async def run(self) -> None:
        """Until cancelled: play each queued start; a newer start supersedes the one running."""
        try:
            while True:
                item = await self._queue.get()
                if self._current is not None and not self._current[1].done():
                    old, task = self._current
                    task.cancel()
                    with contextlib.suppress(asyncio.CancelledError):
                        await task
                    superseded = {"error": "superseded by a newer start"}
                    await self._finish(old.start_command_id, "failed", superseded)
                self._current = (item, asyncio.create_task(self._play(item)))
        finally:  # the ground station stops: a timeline still playing ends failed
            if self._current is not None and not self._current[1].done():
                self._current[1].cancel()
                stopped = {"error": "the ground station stopped"}
                apply_progress(self.state.store, self._current[0].start_command_id, "failed", None, stopped)

    async def _finish(self, command_id: int, status: str, metrics: dict[str, Any] | None = None) -> None:
        await run_in_threadpool(apply_progress, self.state.store, command_id, status, None, metrics)

    async def _play(self, item: TimelineStart) -> None:
        await self._finish(item.start_command_id, "executing")
        try:
            await self._wait_for_swarm()
            t0 = self.clock()
            for k, step in enumerate(item.steps):
                wait_s = (t0 + step.at_s - self.clock()) / self.speedup
                if wait_s > 0:
                    await asyncio.sleep(wait_s)
                await self._run_step(item.scenario_id, k, step)
        except TimelineFailed as exc:
            log.warning("scenario %s stopped: %s", item.scenario_id, exc)
            await self._finish(item.start_command_id, "failed", {"error": str(exc)})
        else:
            await self._finish(item.start_command_id, "done", {"commands": float(len(item.steps))})

    async def _wait_for_swarm(self) -> None:
        heard: dict[int, float] | None = getattr(self.state.sink, "heard_s", None)
        members: set[int] | None = getattr(self.state.sink, "members", None)
        if heard is None or members is None:
            return  # not a bus sink: nothing to wait for (commands will stay pending)
        since = self.clock()
        loop = asyncio.get_running_loop()
        deadline = loop.time() + self.ready_timeout_s
        while missing := sorted(i for i in members if heard.get(i, -1.0) < since):
            if loop.time() > deadline:
                raise TimelineFailed(f"aircraft {missing} not heard on the swarm bus")
            await asyncio.sleep(POLL_S)
        await asyncio.sleep(self.settle_s)

    async def _run_step(self, scenario_id: str, k: int, step: TimelineStep) -> None:
        spec = step.spec
        body = spec.model_dump(mode="json", exclude={"command"}, exclude_unset=isinstance(spec, Faults))
        record = await submit_command(self.state, spec.command, spec, body, scenario_id)
        what = f"timeline command {k + 1} ({spec.command}, id {record.id})"
        if record.status == "pending":
            raise TimelineFailed(f"{what} not delivered: no swarm bus")
        deadline = self.clock() + self.command_timeout_s
        while True:
            current = await run_in_threadpool(self.state.store.get_command, record.id)
            if current is None:
                raise TimelineFailed(f"{what} disappeared from the store")
            if current.status in FINAL_STATUSES:
                if current.status == "failed":
                    raise TimelineFailed(f"{what} failed")
                return
            if self.clock() > deadline:
                await self._finish(record.id, "failed", {"error": "timed out"})
                raise TimelineFailed(f"{what} timed out after {self.command_timeout_s:g} swarm s")
            await asyncio.sleep(POLL_S)
