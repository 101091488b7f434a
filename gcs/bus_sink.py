"""The real command sink: orders go onto the swarm bus, every verified message comes back.

`BusSink.send` seals the director's order as a `companion.net.messages.Command` (sender 255, the ground
station) and broadcasts it; `BusSink.run(handler)` receives verified envelopes and hands each
to `handler` (the command runner, which folds progress, refusals and beacons). The clock must
be the companions' swarm clock (`companion.net.clock.SwarmClock`), else every frame falls
outside their replay window at a speedup other than 1.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from companion.net.bus import SwarmBus
from companion.net.commands import Order
from companion.net.messages import MessageError
from companion.net.wire import Envelope


class BusSink:
    """Orders out, envelopes in, over one `SwarmBus` node."""

    name = "swarm-bus"

    def __init__(self, bus: SwarmBus, clock: Callable[[], float] = time.time) -> None:
        self.bus = bus
        self.clock = clock
        self.received = 0

    def send(self, order: Order) -> str | None:
        try:
            self.bus.send(order.to_message(), self.clock())
        except (MessageError, ValueError) as exc:  # e.g. too large for one frame
            return f"cannot put command {order.command_id} on the swarm bus: {exc}"
        return None

    async def run(self, handler: Callable[[Envelope], None]) -> None:
        """Receive until cancelled; every verified envelope goes to `handler`."""
        while True:
            envelope = await self.bus.recv(self.clock)
            self.received += 1
            handler(envelope)

    def close(self) -> None:
        self.bus.close()
