"""Where accepted commands go: the `CommandSink` seam between the ground station and the swarm bus.

The ground station never plans; it stores a command, then hands it to a sink. A sink that
put the command on the swarm bus answers True (status becomes `sent`); progress coming back
from the bus is applied with `apply_progress` (the bus's statuses: `accepted`, `planning`,
`executing`, `done`, `failed`, with rounds and metrics). `UnwiredSink` is the sink used
while no bus is configured: it keeps what it was given and answers False, so the command
stays `pending`; it never pretends delivery.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

from companion.net.commands import CommandSpec, Setup
from gcs.store import CommandRecord, Store

STATUSES = ("pending", "sent", "accepted", "planning", "executing", "done", "failed")
FINAL_STATUSES = ("done", "failed")


@dataclass(slots=True, frozen=True)
class OutboundCommand:
    """A stored command to hand on: its id, its typed command (None: a `start`, which has no
    bus message) and what the companions plan it with."""

    id: int
    spec: CommandSpec | None
    setup: Setup | None = None


class SinkError(RuntimeError):
    """The sink cannot take this command (e.g. too large for one bus frame): status `failed`."""


class CommandSink(Protocol):
    async def submit(self, command: OutboundCommand) -> bool:
        """Hand the command on; True only when it is really on its way (status `sent`)."""
        ...


@dataclass
class UnwiredSink:
    """No swarm bus configured: remember the commands, report them undelivered."""

    received: list[OutboundCommand] = field(default_factory=list)
    name: str = "unwired"

    async def submit(self, command: OutboundCommand) -> bool:
        self.received.append(command)
        return False


def apply_progress(
    store: Store,
    command_id: int,
    status: str,
    comm_rounds: int | None = None,
    metrics: dict[str, Any] | None = None,
) -> CommandRecord | None:
    """Record progress for a command; a final status is never overwritten by a later message."""
    if status not in STATUSES:
        raise ValueError(f"status must be one of {STATUSES}, not {status!r}")
    current = store.get_command(command_id)
    if current is None or current.status in FINAL_STATUSES:
        return current
    return store.update_command(command_id, status, comm_rounds, metrics)
