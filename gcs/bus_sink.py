"""The real command sink: commands go onto the swarm bus, Progress comes back into the store.

`BusSink.submit` seals a `companion.net.Command` (sender 255, the ground station) and
broadcasts it; `BusSink.run` receives verified envelopes and folds Progress and refusing
Acks into the command's stored status. A scenario `start` has no bus message in protocol
version 1: submit answers False and the timeline runner (`gcs.timeline`) plays the scenario.

Membership: a command is done when every current member reports done; a `drop` takes its
aircraft out of the members for every later command. Beacons are remembered by sender
(`heard_s`, on the swarm clock) so the timeline can wait until the whole swarm is on the bus.
The clock must be the companions' swarm clock (`companion.live.SwarmClock`), else every frame
falls outside their replay window at a speedup other than 1.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

from fastapi.concurrency import run_in_threadpool

from companion.net import Ack, Beacon, MessageError, Progress, SwarmBus
from companion.net.commands import Drop, Order
from gcs.progress import ProgressTracker
from gcs.sink import OutboundCommand, SinkError, apply_progress
from gcs.store import Store

log = logging.getLogger(__name__)


class BusSink:
    """Commands out, progress in, over one `SwarmBus` node."""

    name = "swarm-bus"

    def __init__(
        self,
        bus: SwarmBus,
        store: Store,
        expected_aircraft: frozenset[int],
        clock: Callable[[], float] = time.time,
    ) -> None:
        self.bus = bus
        self.store = store
        self.clock = clock
        self.tracker = ProgressTracker(expected_aircraft)
        self.members: set[int] = set(expected_aircraft)
        self.heard_s: dict[int, float] = {}
        self.progress_received = 0

    async def submit(self, command: OutboundCommand) -> bool:
        spec = command.spec
        if spec is None:
            return False
        order = Order(command.id, spec, self.clock(), tuple(sorted(self.members)), command.setup)
        try:
            self.bus.send(order.to_message(), order.issued_s)
        except (MessageError, ValueError) as exc:
            raise SinkError(f"cannot put command {command.id} on the swarm bus: {exc}") from exc
        if isinstance(spec, Drop):
            self.members -= set(spec.aircraft)
        self.tracker.expect(command.id, frozenset(self.members))
        return True

    async def run(self) -> None:
        """Receive until cancelled; every Progress or refusing Ack updates its command."""
        while True:
            envelope = await self.bus.recv(self.clock)
            message = envelope.message
            if isinstance(message, Beacon):
                self.heard_s[message.aircraft_id] = envelope.sent_s
            elif isinstance(message, Progress):
                self.progress_received += 1
                summary = self.tracker.update(
                    message.command_id,
                    message.aircraft_id,
                    message.status,
                    message.comm_rounds,
                    message.metrics,
                )
                await run_in_threadpool(
                    apply_progress, self.store, message.command_id, summary.status, summary.comm_rounds,
                    summary.metrics,
                )  # fmt: skip
            elif isinstance(message, Ack) and not message.ok and message.plan_id == 0:
                log.info(
                    "aircraft %d refused command %d: %s",
                    message.aircraft_id,
                    message.command_id,
                    message.detail,
                )
                await run_in_threadpool(
                    apply_progress, self.store, message.command_id, "failed", None,
                    {"refused_by": float(message.aircraft_id)},
                )  # fmt: skip

    def close(self) -> None:
        self.bus.close()
