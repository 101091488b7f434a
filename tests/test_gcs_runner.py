"""The ground station's command runner on a fake swarm clock: what the store and the bus see.

No sockets: a recording sink stands in for the bus and envelopes are handed to the runner as
the bus receiver would. The swarm clock is a number the test sets, so every wait (a drop's
`at_s`, the timeline waiting for the swarm, a deadline) is checked at its exact second.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from pathlib import Path

from companion.net.commands import Order
from companion.net.messages import Beacon, Message, Progress
from companion.net.wire import Envelope
from gcs.fanout import FanOut
from gcs.fleet import Fleet
from gcs.metrics import render
from gcs.runner import CommandRunner
from gcs.settings import AircraftEndpoint, GcsSettings
from gcs.state import GcsState
from gcs.store import Store
from station.director import Timing
from station.scenario import parse_scenario

SCENARIO = {
    "name": "runner-test",
    "aircraft": {"count": 2, "launch": {"point": [0, 0], "interval_s": 5, "heading_deg": 90}},
    "network": {"loss": 0.1},
    "timeline": [
        {"command": "assemble", "point": [0, 2000], "formation": {"shape": "v"}},
        {"command": "drop", "aircraft": [2], "at_s": 300},
    ],
}
FORMATION = {"formation": {"shape": "line_abreast"}}


@dataclass
class RecordingSink:
    name: str = "recording"
    sent: list[Order] = field(default_factory=list)

    def send(self, order: Order) -> str | None:
        self.sent.append(order)
        return None


@dataclass
class Clock:
    now_s: float = 1000.0

    def __call__(self) -> float:
        return self.now_s


def envelope(message: Message, sender: int, sent_s: float) -> Envelope:
    return Envelope(sender_id=sender, epoch=1, counter=1, sent_s=sent_s, message=message)


def with_runner(
    tmp_path: Path, body: Callable[[CommandRunner, RecordingSink, Clock], Awaitable[None]]
) -> None:
    async def main() -> None:
        settings = GcsSettings(data_dir=tmp_path, aircraft=[AircraftEndpoint(id=i, port=1) for i in (1, 2)])
        store = Store(tmp_path / "gcs.sqlite3")
        sink = RecordingSink()
        state = GcsState(settings, "token", store, Fleet([1, 2], None, 3.0), FanOut(8), sink)
        clock = Clock()
        runner = CommandRunner(state, clock, Timing(margin_s=10.0, margin_share=0.0))
        runner.recover()
        task = asyncio.create_task(runner.run())
        try:
            await body(runner, sink, clock)
        finally:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
            store.close()

    asyncio.run(main())


def beacons(runner: CommandRunner, clock: Clock) -> None:
    """Both aircraft heard now (a member silent for the peer timeout is not waited for)."""
    for i in (1, 2):
        runner.on_envelope(envelope(Beacon(i, clock.now_s, 0, 0, 0, 0, 0, 90, 0, 65535), i, clock.now_s))


async def settled(runner: CommandRunner) -> None:
    """Let the runner's loop take one step and write what changed."""
    runner._wake.set()
    await asyncio.sleep(0.05)


def test_a_scenario_plays_behind_its_start_and_a_rest_command_waits_behind_it(tmp_path: Path) -> None:
    async def body(runner: CommandRunner, sink: RecordingSink, clock: Clock) -> None:
        store = runner.state.store
        scenario = store.add_scenario("runner-test", parse_scenario(SCENARIO).model_dump(mode="json"))
        start = await runner.start_record(scenario)
        assert start.status == "executing"
        posted = await runner.submit(parse_switch(), FORMATION)
        assert posted.status == "queued" and posted.queued_behind == start.id + 3  # faults, assemble, drop
        await settled(runner)
        assert sink.sent == []  # nobody heard yet: the timeline waits for the swarm
        beacons(runner, clock)
        await settled(runner)
        assert sink.sent == []  # every member heard: one second more, so they know each other
        clock.now_s += 1.0
        await settled(runner)
        faults, assemble = sink.sent
        assert (faults.kind, assemble.kind) == ("faults", "assemble") and assemble.members == (1, 2)
        assert assemble.setup is not None and assemble.setup.launch is not None
        for i in (1, 2):
            for command in (faults, assemble):
                runner.on_envelope(envelope(Progress(i, command.command_id, "done"), i, clock.now_s))
        await settled(runner)
        assert store.get_command(assemble.command_id).status == "done"  # type: ignore[union-attr]
        clock.now_s += 299.0
        beacons(runner, clock)
        await settled(runner)
        assert len(sink.sent) == 2  # the drop waits for its at_s after the timeline's start
        clock.now_s += 1.0
        await settled(runner)
        drop = sink.sent[2]
        assert drop.kind == "drop" and drop.members == (1,)
        runner.on_envelope(envelope(Progress(1, drop.command_id, "done"), 1, clock.now_s))
        await settled(runner)
        assert store.get_command(start.id).status == "done"  # type: ignore[union-attr]
        assert [o.command_id for o in sink.sent][-1] == posted.id  # the REST command, last
        waiting = store.get_command(posted.id)
        assert waiting is not None and (waiting.status, waiting.queued_behind) == ("sent", None)

    with_runner(tmp_path, body)


def test_preempt_cancel_and_a_restart_leave_every_command_in_a_final_state(tmp_path: Path) -> None:
    async def body(runner: CommandRunner, sink: RecordingSink, clock: Clock) -> None:
        store = runner.state.store
        first = await runner.submit(parse_switch(), FORMATION)
        second = await runner.submit(parse_switch(), FORMATION)
        third = await runner.submit(parse_switch(), FORMATION)
        assert (first.status, second.status, second.queued_behind) == ("sent", "queued", first.id)
        assert (
            await runner.cancel(first.id)
            == f"command {first.id} is sent: only a queued command can be cancelled"
        )
        assert await runner.cancel(second.id) is None
        cancelled = store.get_command(second.id)
        assert cancelled is not None and cancelled.status == "cancelled"
        now = await runner.submit(parse_switch(), FORMATION, preempt=True)
        assert now.status == "sent"
        superseded = store.get_command(first.id)
        assert superseded is not None and (superseded.status, superseded.reason) == (
            "superseded",
            f"superseded by command {now.id}",
        )
        assert store.get_command(third.id).queued_behind == now.id  # type: ignore[union-attr]

    with_runner(tmp_path, body)

    async def after(runner: CommandRunner, sink: RecordingSink, clock: Clock) -> None:
        await settled(runner)
        statuses = {c.id: (c.status, c.reason) for c in runner.state.store.list_commands()}
        assert statuses[4] == statuses[3] == ("failed", "the ground station stopped")
        assert sink.sent == []  # nothing of the earlier run is sent again

    with_runner(tmp_path, after)


def parse_switch():  # type: ignore[no-untyped-def]
    from companion.net.commands import Formation, Switch

    return Switch(formation=Formation(shape="line_abreast"))


def test_what_a_companion_could_not_handle_reaches_the_metrics(tmp_path: Path) -> None:
    async def body(runner: CommandRunner, sink: RecordingSink, clock: Clock) -> None:
        errors = {"bus.Plan: KeyError": 2}
        runner.on_envelope(
            envelope(Progress(2, 7, "executing", 1, {"planning_ms": 3.0}, errors=errors), 2, clock.now_s)
        )
        assert runner.state.companion_errors == {(2, "bus.Plan: KeyError"): 2}
        text = render(runner.state)
        assert 'gcs_companion_errors{aircraft="2",reason="bus.Plan: KeyError"} 2' in text

    with_runner(tmp_path, body)
