"""Zenoh transport for the live runtime: the same signed frames as UDP broadcast, carried by
Zenoh pub/sub where a network has no broadcast (routed links, Kubernetes pod networks).

Every node publishes its frames on one key expression and subscribes to it, remote origins
only (Zenoh does not echo a node's own puts back, so the own-frame check is only the
duplicate-id alarm). Frames are opaque bytes to Zenoh: the HMAC, the replay window and fault
injection are those of every transport (companion/net/receiver.py), so a forged or replayed
frame fares as on UDP. Peer mode finds peers by multicast scouting (UDP 224.0.0.224:7446)
unless endpoints are given; client mode goes through a router (`python -m companion.net
router`). Zenoh delivers on its own threads; each frame is handed to the event loop's thread.

The `zenoh` package (eclipse-zenoh) is imported when a Zenoh bus is opened, not before.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import socket
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

from companion.net.receiver import FrameReceiver

if TYPE_CHECKING:
    import zenoh

DEFAULT_KEY = "fixedwing-swarm/bus"
# A peer listens on every IPv4 interface, on a port the kernel picks, unless told otherwise:
# with Zenoh's own default (tcp/[::]:0) peers that met through a router exchanged nothing here.
PEER_LISTEN = ("tcp/0.0.0.0:0",)
ZenohMode = Literal["peer", "client", "router"]

log = logging.getLogger(__name__)


class ZenohBusError(RuntimeError):
    """The Zenoh bus cannot open: the message is one line for the user."""


@dataclass(frozen=True, slots=True)
class ZenohBusConfig:
    """Where the bus lives on Zenoh: the mode, endpoints to connect to and listen on, the key."""

    mode: ZenohMode = "peer"
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    key: str = DEFAULT_KEY
    multicast_scouting: bool = True

    def settings(self) -> dict[str, Any]:
        """The Zenoh configuration, path by path (json5 values)."""
        return {
            "mode": self.mode,
            "connect/endpoints": list(self.connect),
            "listen/endpoints": list(self.listen or (PEER_LISTEN if self.mode == "peer" else ())),
            "scouting/multicast/enabled": self.multicast_scouting and self.mode != "client",
        }

    def describe(self) -> str:
        where = ",".join(self.connect or self.listen) or "multicast scouting"
        return f"zenoh {self.mode} {where} key {self.key}"


def open_session(config: ZenohBusConfig) -> zenoh.Session:
    """A Zenoh session with this configuration (blocking: run it off the event loop)."""
    try:
        import zenoh
    except ImportError as exc:  # pragma: no cover - eclipse-zenoh is a dependency
        raise ZenohBusError("the Zenoh bus needs the eclipse-zenoh package") from exc
    zconfig = zenoh.Config()
    try:
        for path, value in config.settings().items():
            zconfig.insert_json5(path, json.dumps(value))
        return zenoh.open(zconfig)
    except zenoh.ZError as exc:
        raise ZenohBusError(f"cannot open the Zenoh bus ({config.describe()}): {exc}") from None


class ZenohTransport(FrameReceiver):
    """One node's Zenoh endpoint; implements the bus Transport interface."""

    def __init__(self, node_id: int, config: ZenohBusConfig, **kwargs: Any) -> None:
        super().__init__(node_id, **kwargs)
        self.config = config
        self._session: zenoh.Session | None = None
        self._publisher: zenoh.Publisher | None = None
        self._subscriber: zenoh.Subscriber[None] | None = None
        self._loop: asyncio.AbstractEventLoop | None = None

    @classmethod
    async def open(cls, node_id: int, config: ZenohBusConfig, **kwargs: Any) -> ZenohTransport:
        """Open the session, declare the publisher and the subscriber on the running loop."""
        import zenoh

        self = cls(node_id, config, **kwargs)
        self._loop = asyncio.get_running_loop()
        session = await asyncio.to_thread(open_session, config)
        self._session = session
        try:
            self._publisher = session.declare_publisher(
                config.key, express=True, congestion_control=zenoh.CongestionControl.DROP
            )
            self._subscriber = session.declare_subscriber(
                config.key, self._on_sample, allowed_origin=zenoh.Locality.REMOTE
            )
        except BaseException:
            self.close()
            raise
        return self

    def _on_sample(self, sample: zenoh.Sample) -> None:
        """On a Zenoh thread: hand the frame to the loop (dropped once the loop is gone)."""
        loop = self._loop
        if loop is None or loop.is_closed():
            return
        with contextlib.suppress(RuntimeError):  # the loop closed between the check and the call
            loop.call_soon_threadsafe(self.frame_received, sample.payload.to_bytes())

    # the sending half of the Transport interface
    def send(self, frame: bytes, now_s: float | None = None) -> None:
        """Publish one frame to every other node (now_s is unused: Zenoh sends at once)."""
        if self._publisher is None:
            raise RuntimeError("Zenoh bus transport is not open")
        self._publisher.put(frame)

    def close(self) -> None:
        self.cancel_timers()
        self._loop = None
        session, self._session = self._session, None
        self._publisher = self._subscriber = None
        if session is not None:
            close_session(session)


def close_session(session: zenoh.Session) -> None:
    """Close a session; on a lossy link the close can time out, which must not raise into a
    shutdown (the process is leaving anyway)."""
    try:
        session.close()
    except Exception as exc:  # zenoh.ZError, imported lazily
        log.warning("closing the Zenoh session: %s", exc)


def check_listen(config: ZenohBusConfig) -> None:
    """ZenohBusError when a TCP endpoint to listen on cannot be bound (in use, not an address
    of this host): one line before a server starts, not a failure inside it."""
    for endpoint in config.listen:
        proto, _, address = endpoint.partition("/")
        host, _, port = address.partition("#")[0].rpartition(":")
        if proto != "tcp" or not port.isdigit():
            continue
        with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as sock:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                sock.bind((host.strip("[]"), int(port)))
            except OSError as exc:
                raise ZenohBusError(f"cannot listen on {endpoint}: {exc.strerror or exc}") from None
