"""The swarm bus as the agent sees it: send a message, receive verified envelopes.

`SwarmBus` joins a BusNode (sealing, verification, replay checks, counters) to a Transport
(moves bytes). Both transports implement the same small interface, so the companion agent,
the ground station and the lockstep runtime share one code path:

    bus = SwarmBus.memory(medium, node_id=3, key=key, boot_s=now_s)     # lockstep
    bus = await SwarmBus.live(node_id=3, key=key, config=UdpBusConfig())  # live: UDP or Zenoh
    bus.send(Beacon(...), now_s)
    for env in bus.receive(now_s): agent.handle(env.message, now_s)

Beacons keep the transport's positions current (own when sent, peers' when received), so a
range-limited topology needs no extra wiring.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol

from companion.net.faults import FaultModel
from companion.net.memory import MemoryMedium
from companion.net.messages import Beacon, Message
from companion.net.node import BusNode
from companion.net.receiver import FrameReceiver
from companion.net.replay import DEFAULT_WINDOW_S
from companion.net.stats import BusStats
from companion.net.udp import UdpBroadcastTransport, UdpBusConfig
from companion.net.wire import Envelope
from companion.net.zenoh_bus import ZenohBusConfig, ZenohTransport


class Transport(Protocol):
    """Moves signed frames between nodes; knows nothing about keys or message types."""

    node_id: int
    stats: BusStats  # the transport counts drops (fault injection) here

    def send(self, frame: bytes, now_s: float) -> None:
        """Broadcast one frame to every other node."""
        ...

    def receive_due(self, now_s: float) -> list[bytes]:
        """Frames that have arrived by now_s, oldest first; never blocks."""
        ...

    def set_position(self, node_id: int, x_m: float, y_m: float) -> None:
        """Where a node is, as this node knows it, for range-limited fault injection."""
        ...

    def close(self) -> None:
        """Stop sending and receiving."""
        ...


class SwarmBus:
    """One node on the bus: `send(message, now_s)` and `receive(now_s) -> [Envelope]`."""

    def __init__(self, node: BusNode, transport: Transport) -> None:
        if transport.stats is not node.stats:
            raise ValueError("node and transport must share one BusStats (use the factories)")
        self.node = node
        self.transport = transport

    @property
    def stats(self) -> BusStats:
        return self.node.stats

    @classmethod
    def memory(
        cls,
        medium: MemoryMedium,
        *,
        node_id: int,
        key: bytes,
        boot_s: float,
        window_s: float = DEFAULT_WINDOW_S,
    ) -> SwarmBus:
        """A node on an in-memory medium (lockstep runtime); `boot_s` is the simulated time now."""
        node = BusNode(node_id, key, boot_s=boot_s, window_s=window_s, decoder=medium.decode)
        return cls(node, medium.attach(node_id, node.stats))

    @classmethod
    async def live(
        cls,
        *,
        node_id: int,
        key: bytes,
        boot_s: float | None = None,
        config: UdpBusConfig | ZenohBusConfig | None = None,
        faults: FaultModel | None = None,
        clock: Callable[[], float] = time.time,
        speedup: float = 1.0,
        window_s: float = DEFAULT_WINDOW_S,
    ) -> SwarmBus:
        """A node of the live runtime, on UDP broadcast (the default) or Zenoh as `config` says;
        `clock` gives the time base of now_s and faults."""
        node = BusNode(node_id, key, boot_s=clock() if boot_s is None else boot_s, window_s=window_s)
        receiving = {"stats": node.stats, "faults": faults, "clock": clock, "speedup": speedup}
        transport: UdpBroadcastTransport | ZenohTransport
        if isinstance(config, ZenohBusConfig):
            transport = await ZenohTransport.open(node_id, config, own_epoch=node.epoch, key=key, **receiving)
        else:
            transport = await UdpBroadcastTransport.open(
                node_id, config, own_epoch=node.epoch, key=key, **receiving
            )
        return cls(node, transport)

    def send(self, message: Message, now_s: float) -> None:
        """Seal and broadcast one message (a beacon also tells the transport where we are)."""
        frame = self.node.seal(message, now_s)
        if isinstance(message, Beacon):
            self.transport.set_position(self.node.node_id, message.x_m, message.y_m)
        self.transport.send(frame, now_s)

    def receive(self, now_s: float) -> list[Envelope]:
        """Every verified message that has arrived by now_s; bad frames are counted and skipped."""
        opened = (self._opened(frame, now_s) for frame in self.transport.receive_due(now_s))
        return [env for env in opened if env is not None]

    async def recv(self, clock: Callable[[], float] = time.time) -> Envelope:
        """Wait for the next verified message (live transports only); `clock` gives now_s."""
        if not isinstance(self.transport, FrameReceiver):
            raise TypeError("recv() needs a live transport; in lockstep call receive(now_s)")
        while True:
            env = self._opened(await self.transport.recv(), clock())
            if env is not None:
                return env

    def _opened(self, frame: bytes, now_s: float) -> Envelope | None:
        """Open one frame; a peer's beacon updates where the transport thinks that peer is."""
        env = self.node.open(frame, now_s)
        if env is not None and isinstance(env.message, Beacon):
            self.transport.set_position(env.sender_id, env.message.x_m, env.message.y_m)
        return env

    def close(self) -> None:
        self.transport.close()

    def __enter__(self) -> SwarmBus:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
