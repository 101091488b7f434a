"""UDP broadcast transport for the live runtime, as an asyncio DatagramProtocol.

Several processes on one host share one port: every socket sets SO_REUSEADDR (enough on
Linux for broadcast: each bound socket gets its own copy of every broadcast datagram) and
SO_REUSEPORT where the platform has it (BSD/macOS need it), plus SO_BROADCAST, and binds to
the broadcast address itself. On loopback that is 127.255.255.255 (Linux routes it as the
broadcast of lo, see `ip route show table local`); a socket bound to 127.0.0.1 would see no
broadcasts, and binding 127.255.255.255 rather than 0.0.0.0 keeps the bus off every other
interface. In containers use the subnet broadcast (e.g. 172.18.255.255) as broadcast_addr
and bind "" (all interfaces) or that same address.

Fault injection happens on the receiving side, per receiver, with the same FaultModel as the
in-memory medium: each copy of a broadcast is dropped, delayed or duplicated independently,
as on a radio; delayed frames wait on their own timers, so jitter reorders them. A
range-limited link is judged from the sender's position in the beacon itself, or for other
messages from its last verified beacon (SwarmBus keeps `positions` current). A node ignores
its own broadcasts (the kernel loops them back); a frame with its id but another epoch, whose
tag verifies, means a second process runs with the same id: rejected as "duplicate_id". With
the swarm key the transport checks a frame's tag before any fault decision, so a forged frame
gets no delay timer nor duplicate ("bad_signature" at once).
"""

from __future__ import annotations

import asyncio
import itertools
import logging
import socket
import time
from collections import ChainMap
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

from companion.net.stats import BusStats
from companion.net.wire import WireError, authentic, peek, peek_position
from vehicle.ports import BUS_PORT

if TYPE_CHECKING:  # the fault models pull in pydantic; the container health check needs none of it
    from companion.net.faults import FaultModel

LOOPBACK_BROADCAST = "127.255.255.255"
MAX_QUEUED_FRAMES = 4096

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class UdpBusConfig:
    """Where the bus lives: one port, one broadcast address; bind defaults to that address."""

    port: int = BUS_PORT  # the port plan's (vehicle/ports.py)
    broadcast_addr: str = LOOPBACK_BROADCAST
    bind_addr: str | None = None

    @property
    def bind(self) -> tuple[str, int]:
        return (self.broadcast_addr if self.bind_addr is None else self.bind_addr, self.port)


def open_broadcast_socket(config: UdpBusConfig) -> socket.socket:
    """A non-blocking UDP socket that sends to and receives from the shared broadcast port."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        if hasattr(socket, "SO_REUSEPORT"):
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
        sock.bind(config.bind)
        sock.setblocking(False)
    except OSError as exc:
        sock.close()
        host, port = config.bind
        where = f"{host or '*'}:{port}"
        raise OSError(exc.errno, f"cannot open the swarm bus on {where}: {exc.strerror}") from exc
    return sock


class UdpBroadcastTransport(asyncio.DatagramProtocol):
    """One node's UDP broadcast endpoint; implements the bus Transport interface.

    `clock` is the time base of now_s, sent_s and fault windows (scenario or wall seconds);
    `speedup` is clock seconds per real second, so an injected delay of d clock seconds waits
    d / speedup real seconds.
    """

    def __init__(
        self,
        node_id: int,
        config: UdpBusConfig | None = None,
        *,
        stats: BusStats | None = None,
        faults: FaultModel | None = None,
        clock: Callable[[], float] = time.time,
        speedup: float = 1.0,
        own_epoch: int | None = None,
        key: bytes | None = None,
    ) -> None:
        if not speedup > 0:
            raise ValueError("speedup must be positive")
        self.node_id = node_id
        self.config = config or UdpBusConfig()
        self.stats = stats if stats is not None else BusStats()
        self.faults = faults
        self.positions: dict[int, tuple[float, float]] = {}
        self._clock = clock
        self._speedup = speedup
        self._own_epoch = own_epoch
        self._key = key  # checks a frame's tag before a fault timer or a duplicate-id warning
        self._queue: asyncio.Queue[bytes] = asyncio.Queue(MAX_QUEUED_FRAMES)
        self._transport: asyncio.DatagramTransport | None = None
        self._timers: dict[int, asyncio.TimerHandle] = {}  # delayed deliveries by token
        self._tokens = itertools.count()

    @classmethod
    async def open(
        cls, node_id: int, config: UdpBusConfig | None = None, **kwargs: Any
    ) -> UdpBroadcastTransport:
        """Bind the shared port and start receiving on the running loop."""
        self = cls(node_id, config, **kwargs)
        sock = open_broadcast_socket(self.config)
        try:
            await asyncio.get_running_loop().create_datagram_endpoint(lambda: self, sock=sock)
        except BaseException:
            sock.close()
            raise
        return self

    # asyncio.DatagramProtocol
    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self._transport = cast(asyncio.DatagramTransport, transport)  # selector transports lack the base

    def datagram_received(self, data: bytes, addr: tuple[str | Any, int]) -> None:
        try:
            header = peek(data)
        except WireError:
            self._ready(data)  # the node rejects and counts it
            return
        if header.sender_id == self.node_id and self.node_id != 0:
            if self._own_epoch is not None and header.epoch != self._own_epoch and self._authentic(data):
                self._duplicate_id(header.epoch)
            return  # our own broadcast, looped back (or a forgery in our name: dropped)
        if self.faults is None or self.faults.perfect:
            self._ready(data)  # the node verifies it
            return
        if not self._authentic(data):  # no timer, no duplicate for a forged frame
            self.stats.reject("bad_signature")
            return
        now_s = self._clock()
        positions: Mapping[int, tuple[float, float]] = self.positions
        if self.faults.config.range_m is not None and (sent_from := peek_position(data)) is not None:
            positions = ChainMap(
                {header.sender_id: sent_from}, self.positions
            )  # a beacon says where it was sent
        verdict = self.faults.decide(header.sender_id, self.node_id, header.round, now_s, positions)
        if verdict.dropped:
            self.stats.drop(verdict.reason)
        for deliver_at_s in verdict.times:  # a duplicate gets its own timer: it may overtake
            self._deliver_at(data, deliver_at_s, now_s)

    def error_received(self, exc: Exception) -> None:
        log.warning("swarm bus socket error: %s", exc)
        self.stats.drop("socket_error")

    def connection_lost(self, exc: Exception | None) -> None:
        self._transport = None

    # Transport interface
    def send(self, frame: bytes, now_s: float | None = None) -> None:
        """Broadcast one frame on the shared port (now_s is unused: UDP sends at once)."""
        if self._transport is None:
            raise RuntimeError("UDP bus transport is not open")
        self._transport.sendto(frame, (self.config.broadcast_addr, self.config.port))

    def receive_due(self, now_s: float | None = None) -> list[bytes]:
        """Every frame that has arrived (delays were already waited out by timers)."""
        out: list[bytes] = []
        while not self._queue.empty():
            out.append(self._queue.get_nowait())
        return out

    async def recv(self) -> bytes:
        """Wait for the next frame."""
        return await self._queue.get()

    def set_position(self, node_id: int, x_m: float, y_m: float) -> None:
        self.positions[node_id] = (x_m, y_m)

    def close(self) -> None:
        for handle in self._timers.values():
            handle.cancel()
        self._timers.clear()
        if self._transport is not None:
            self._transport.close()
            self._transport = None

    def _authentic(self, data: bytes) -> bool:
        """The tag verifies (True without a key: the node alone judges)."""
        return self._key is None or authentic(data, self._key)

    def _duplicate_id(self, epoch: int) -> None:
        """Another process sends with our id (or replays our old frames): count it, say it once."""
        if not self.stats.rejected_by["duplicate_id"]:
            log.warning(
                "another node sends as id %d (epoch %d, ours %s)", self.node_id, epoch, self._own_epoch
            )
        self.stats.reject("duplicate_id")

    def _deliver_at(self, data: bytes, deliver_at_s: float, now_s: float) -> None:
        """Queue `data` now or when its delivery time comes; each copy has its own timer, so
        frames leave in order of delivery time, not of arrival (jitter reorders them)."""
        if deliver_at_s <= now_s:
            self._ready(data)
            return
        wait_s = (deliver_at_s - now_s) / self._speedup
        token = next(self._tokens)
        self._timers[token] = asyncio.get_running_loop().call_later(wait_s, self._ready_later, token, data)

    def _ready_later(self, token: int, data: bytes) -> None:
        self._timers.pop(token, None)
        self._ready(data)

    def _ready(self, data: bytes) -> None:
        try:
            self._queue.put_nowait(data)
        except asyncio.QueueFull:
            self.stats.drop("overflow")
