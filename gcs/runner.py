"""The ground station's live shell around `station.ground.GroundStation`: asyncio, SQLite, the bus.

`CommandRunner` feeds the one ground-station object: REST routes and scenario starts submit
commands through it (written to the store at once, so each has its id and is visible), the
bus receiver hands it every verified envelope (`on_envelope`), and `run()` steps it on the
swarm clock, puts the orders it returns on the bus (an order that cannot be delivered fails
its command with the reason) and writes its change records into the store. It wakes on each
envelope and at least every `TICK_S` wall seconds (deadlines, a drop's `at_s`, a timeline
waiting for the swarm). What a command goes through, and how a start runs its timeline, is
the station's (station/ground.py); what is left here is I/O.

Commands left unfinished when the ground station stops end `failed` ("the ground station
stopped"); any found unfinished in the store at start-up end `failed` ("ground station
restarted").
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
from fastapi.concurrency import run_in_threadpool

from companion.net.commands import CommandSpec, Setup
from companion.net.kinds import CommandKind, CommandState
from companion.net.wire import Envelope
from gcs.fleet import Airborne
from gcs.scenario_input import validate_scenario
from gcs.state import GcsState, LiveFigures
from gcs.store import CommandRecord, ScenarioRecord
from station.director import Timing
from station.figures import instant_figures
from station.ground import CommandChange, FlightInEffect, GroundStation
from station.separation import PairDistances, SeparationMonitor

log = logging.getLogger(__name__)
TICK_S = 0.1  # wall seconds between steps when nothing arrives
STOPPED = "the ground station stopped"
RESTARTED = "ground station restarted"


class CannotFlyYet(ValueError):
    """A command the swarm cannot fly in its present state (REST answers 409 with the reason)."""


class CommandRunner:
    """Runs the director for `state` on `clock` (swarm seconds); see the module docstring."""

    def __init__(self, state: GcsState, clock: Callable[[], float], timing: Timing) -> None:
        self.state = state
        self.clock = clock
        self.recover()
        members = (a.id for a in state.settings.aircraft)
        self.station = GroundStation(members, timing, first_id=state.store.next_command_id())
        state.companion_errors = self.station.companion_errors  # what /metrics shows
        # the separation rule as the telemetry shows it, per running command (station/separation.py)
        default = Setup()
        self.separation = SeparationMonitor(default.safe_distance_m, default.vertical_separation_m)
        self._wake = asyncio.Event()

    # ------------------------------------------------------------------ commands in
    async def submit(
        self, spec: CommandSpec, body: dict[str, Any], *, preempt: bool = False
    ) -> CommandRecord:
        """Queue one command (`body` as the client sent it) and return it as stored;
        CannotFlyYet when it could not be flown now."""
        refusal = self.station.refusal(spec, self.state.fleet.on_catapult())
        if refusal is not None:
            raise CannotFlyYet(refusal)
        command_id = self.station.submit(spec, self.clock(), preempt=preempt, body=body)
        self.state.commands_accepted[spec.command] += 1
        self._step()  # sent at once when nothing is in its way, so the answer says so
        return await self._settle(command_id)

    async def cancel(self, command_id: int) -> str | None:
        """Cancel a queued command; None when done, else why not."""
        error = self.station.cancel(command_id, self.clock())
        if error is None:
            await self._settle(command_id)
        return error

    async def start_record(self, record: ScenarioRecord) -> CommandRecord:
        """Start a stored scenario: its origin and obstacles go to the map, the station queues
        its timeline under a `start` command once every aircraft is heard."""
        state = self.state
        validated = await run_in_threadpool(validate_scenario, record.body)
        state.fleet.set_origin(validated.origin)
        state.overlay = validated.overlay
        aircraft = validated.scenario.aircraft
        state.turn_radius_m = aircraft.turn_radius_m
        self.separation.set_minimums(aircraft.safe_distance_m, aircraft.vertical_separation_m)
        body = {"scenario_id": record.id, "scenario": record.body}
        start = self.station.start(
            validated.scenario, self.clock(), scenario_id=record.id, body=body, wait_for_swarm=True
        )
        state.commands_accepted[CommandKind.START] += 1
        await self._persist()
        await run_in_threadpool(state.store.record_start, record.id, start.command_id)
        return await self._settle(start.command_id)

    def on_envelope(self, envelope: Envelope) -> None:
        """A verified bus message: the station takes what is for it."""
        if self.station.on_message(envelope.message, self.clock()):
            self._wake.set()

    # ------------------------------------------------------------------ loop
    def recover(self) -> int:
        """Before anything is submitted: commands an earlier run left unfinished end failed."""
        failed = self.state.store.fail_unfinished(RESTARTED)
        if failed:
            log.warning("%d commands left unfinished by an earlier run failed: %s", failed, RESTARTED)
        return failed

    async def run(self) -> None:
        """Until cancelled: step the station, send, store; unfinished commands fail on the way out."""
        try:
            while True:
                self._wake.clear()
                self._step()
                self.observe_separation()
                await self._persist()
                with contextlib.suppress(TimeoutError):
                    async with asyncio.timeout(TICK_S):
                        await self._wake.wait()
        finally:
            self.state.store.fail_unfinished(STOPPED)

    def _step(self) -> None:
        """Step the station now and put what it sends on the bus; undeliverable orders fail."""
        now = self.clock()
        for order in self.station.step(now):
            error = self.state.sink.send(order)
            if error is not None:
                self.station.undeliverable(order, error, now)

    def observe_separation(self) -> None:
        """The fleet's airborne positions now, to the separation monitor, for the running command;
        and the figures of this instant (formation error, closest pair) for the telemetry frame."""
        airborne = self.state.fleet.airborne()
        monitor = self.separation
        pairs = monitor.observe(self.clock(), airborne.ids, airborne.positions, self.station.director.active)
        flight = self.station.flight_in_effect()
        self.state.figures = live_figures(
            airborne, flight, pairs, monitor.safe_distance_m, monitor.vertical_separation_m
        )

    def separation_of(self, command_id: int) -> dict[str, Any] | None:
        """The separation rule's figures over the ticks `command_id` was running (None: never)."""
        figures = self.separation.by_command.get(command_id)
        return None if figures is None else figures.report()

    # ------------------------------------------------------------------ store
    async def _settle(self, command_id: int) -> CommandRecord:
        """Write pending changes, wake the loop, and return the command as stored now."""
        await self._persist()
        self._wake.set()
        record = await run_in_threadpool(self.state.store.get_command, command_id)
        assert record is not None
        return record

    async def _persist(self) -> None:
        changes = self.station.drain_changes()
        if changes:
            await run_in_threadpool(self.state.store.write, changes)
            _log_ends(changes)


def live_figures(
    airborne: Airborne,
    flight: FlightInEffect | None,
    pairs: PairDistances | None,
    safe_distance_m: float,
    vertical_separation_m: float,
) -> LiveFigures:
    """One instant's figures (pure): the closest pair among every airborne member (`pairs`, the
    separation monitor's for the same positions), the formation error among those the flight
    in effect was sent to and the swarm controls (a dropped aircraft flying home, or one a
    console took over, is not in the formation), against that flight's formation."""
    minimums = (safe_distance_m, vertical_separation_m)
    v = airborne.velocities_xy
    closest = instant_figures(airborne.ids, airborne.positions, v, None, pairs, *minimums)
    if flight is None or flight.formation is None:
        return LiveFigures(closest, *minimums, None if flight is None else flight.command_id)
    flown = np.array([i in flight.members for i in airborne.ids], dtype=bool) & airborne.swarm_controlled
    ids = [i for i, f in zip(airborne.ids, flown, strict=True) if f]
    shape = instant_figures(ids, airborne.positions[flown], v[flown], flight.formation, None, *minimums)
    figures = replace(
        closest,
        formation_error_max_m=shape.formation_error_max_m,
        formation_error_rms_m=shape.formation_error_rms_m,
    )
    return LiveFigures(figures, *minimums, flight.command_id)


def _log_ends(changes: list[CommandChange]) -> None:
    for c in changes:
        if (
            c.state in (CommandState.FAILED, CommandState.SUPERSEDED, CommandState.CANCELLED)
            and c.new is None
        ):
            log.warning("command %d (%s) %s: %s", c.command_id, c.kind, c.state, c.reason)
