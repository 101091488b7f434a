"""UDP broadcast transport for the live runtime, as an asyncio DatagramProtocol.

Several processes on one host share one port: every socket sets SO_REUSEADDR (enough on
Linux for broadcast: each bound socket gets its own copy of every broadcast datagram) and
SO_REUSEPORT where the platform has it (BSD/macOS need it), plus SO_BROADCAST, and binds to
the broadcast address itself. On loopback that is 127.255.255.255 (Linux routes it as the
broadcast of lo, see `ip route show table local`); a socket bound to 127.0.0.1 would see no
broadcasts, and binding 127.255.255.255 rather than 0.0.0.0 keeps the bus off every other
interface. In containers or across hosts on one segment use the subnet broadcast (e.g.
172.18.255.255) as broadcast_addr and bind "" (all interfaces) or that same address.

What happens to a frame once it arrives (own frames, duplicate ids, fault injection) is the
receiving end every live transport shares (companion/net/receiver.py).
"""

from __future__ import annotations

import asyncio
import logging
import socket
from dataclasses import dataclass
from typing import Any, cast

from companion.net.receiver import FrameReceiver
from vehicle.ports import BUS_PORT

LOOPBACK_BROADCAST = "127.255.255.255"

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

    def describe(self) -> str:
        return f"udp {self.broadcast_addr}:{self.port}"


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


class UdpBroadcastTransport(FrameReceiver, asyncio.DatagramProtocol):
    """One node's UDP broadcast endpoint; implements the bus Transport interface."""

    def __init__(self, node_id: int, config: UdpBusConfig | None = None, **kwargs: Any) -> None:
        super().__init__(node_id, **kwargs)
        self.config = config or UdpBusConfig()
        self._transport: asyncio.DatagramTransport | None = None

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
        self.frame_received(data)

    def error_received(self, exc: Exception) -> None:
        log.warning("swarm bus socket error: %s", exc)
        self.stats.drop("socket_error")

    def connection_lost(self, exc: Exception | None) -> None:
        self._transport = None

    # the sending half of the Transport interface
    def send(self, frame: bytes, now_s: float | None = None) -> None:
        """Broadcast one frame on the shared port (now_s is unused: UDP sends at once)."""
        if self._transport is None:
            raise RuntimeError("UDP bus transport is not open")
        self._transport.sendto(frame, (self.config.broadcast_addr, self.config.port))

    def close(self) -> None:
        self.cancel_timers()
        if self._transport is not None:
            self._transport.close()
            self._transport = None
