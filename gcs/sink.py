"""Where the director's orders go: the `CommandSink` seam between the ground station and the swarm bus.

The ground station never plans; its director decides what to send and a sink puts it on the
swarm bus (`gcs.bus_sink.BusSink`), answering None when the order is on its way, else why not
(the command then fails with that reason). `UnwiredSink` is the sink used while no bus is
configured: it keeps what it was given and answers that there is no bus; it never pretends
delivery.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from companion.net.commands import Order


class CommandSink(Protocol):
    name: str

    def send(self, order: Order) -> str | None:
        """Put the order on its way: None when it really is, else why it is not."""
        ...


@dataclass
class UnwiredSink:
    """No swarm bus configured: remember the orders, report them undelivered."""

    received: list[Order] = field(default_factory=list)
    name: str = "unwired"

    def send(self, order: Order) -> str | None:
        self.received.append(order)
        return "not delivered: the ground station has no swarm bus (start it with --swarm-bus-port)"
