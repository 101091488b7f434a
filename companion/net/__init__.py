"""The swarm bus: signed, versioned wire format, transports (UDP broadcast, in-memory) and fault injection.

Pieces, each one concern (pure unless noted):
- messages: typed dataclasses Beacon, Command, Plan, Ack, Progress.
- wire: the frame (version byte, header, msgpack body, HMAC-SHA256 tag); encode/decode.
- replay: per-sender boot epoch + counter window + time window (restart without lock-out).
- keys: resolve the swarm key (--key-file, SWARM_KEY, or --insecure demo key).
- node: BusNode.seal / BusNode.open, counting every rejection by reason.
- faults: FaultModel.decide -> drop or deliver at t (loss, loss by round, delay, jitter,
  partitions, range), seeded, shared by both transports.
- memory: in-memory medium for the lockstep runtime (simulated time, deliver_due(now_s)).
- udp: UDP broadcast transport for asyncio (I/O edge).
- bus: SwarmBus = BusNode + Transport: send(message, now_s), receive(now_s).
- stats: BusStats counters, report() -> {"sent", "delivered", "dropped", "rejected"}.
- __main__: `python -m companion.net listen | send`, a bus monitor and a one-message sender.

See docs/swarm-bus.md.
"""

from __future__ import annotations

from companion.net.bus import SwarmBus, Transport
from companion.net.faults import FaultConfig, FaultModel, Partition, Verdict
from companion.net.keys import MissingKeyError, resolve_key
from companion.net.memory import MemoryMedium, MemoryPort
from companion.net.messages import (
    GCS_ID,
    Ack,
    Beacon,
    Command,
    Message,
    MessageError,
    Plan,
    Progress,
)
from companion.net.node import BusNode
from companion.net.stats import BusStats
from companion.net.udp import DEFAULT_PORT, UdpBroadcastTransport, UdpBusConfig
from companion.net.wire import Envelope, WireError, decode, encode

__all__ = [
    "DEFAULT_PORT",
    "GCS_ID",
    "Ack",
    "Beacon",
    "BusNode",
    "BusStats",
    "Command",
    "Envelope",
    "FaultConfig",
    "FaultModel",
    "MemoryMedium",
    "MemoryPort",
    "Message",
    "MessageError",
    "MissingKeyError",
    "Partition",
    "Plan",
    "Progress",
    "SwarmBus",
    "Transport",
    "UdpBroadcastTransport",
    "UdpBusConfig",
    "Verdict",
    "WireError",
    "decode",
    "encode",
    "resolve_key",
]
