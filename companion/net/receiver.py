"""The receiving end every live transport shares: own-frame and duplicate-id checks, fault
injection, delayed delivery on the event loop, and the queue the node reads.

Fault injection happens on the receiving side, per receiver, with the same FaultModel as the
in-memory medium: each copy of a broadcast is dropped, delayed or duplicated independently,
as on a radio; delayed frames wait on their own timers, so jitter reorders them. A
range-limited link is judged from the sender's position in the beacon itself, or for other
messages from its last verified beacon (SwarmBus keeps `positions` current). A node ignores
its own frames (broadcast loops them back); a frame with its id but another epoch, whose tag
verifies, means a second process runs with the same id: rejected as "duplicate_id". With the
swarm key the receiver checks a frame's tag before any fault decision, so a forged frame gets
no delay timer nor duplicate ("bad_signature" at once).

A transport (UDP broadcast, Zenoh) only moves bytes: it hands each arriving frame to
`frame_received` on the event loop's thread and sends with its own `send`.
"""

from __future__ import annotations

import asyncio
import itertools
import logging
import time
from collections import ChainMap
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

from companion.net.stats import BusStats
from companion.net.wire import WireError, authentic, peek, peek_position

if TYPE_CHECKING:  # the fault models pull in pydantic; the container health check needs none of it
    from companion.net.faults import FaultModel

MAX_QUEUED_FRAMES = 4096

log = logging.getLogger(__name__)


class FrameReceiver:
    """One node's receiving end. `clock` is the time base of now_s, sent_s and fault windows
    (scenario or wall seconds); `speedup` is clock seconds per real second, so an injected
    delay of d clock seconds waits d / speedup real seconds."""

    def __init__(
        self,
        node_id: int,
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
        self.stats = stats if stats is not None else BusStats()
        self.faults = faults
        self.positions: dict[int, tuple[float, float]] = {}
        self._clock = clock
        self._speedup = speedup
        self._own_epoch = own_epoch
        self._key = key  # checks a frame's tag before a fault timer or a duplicate-id warning
        self._queue: asyncio.Queue[bytes] = asyncio.Queue(MAX_QUEUED_FRAMES)
        self._timers: dict[int, asyncio.TimerHandle] = {}  # delayed deliveries by token
        self._tokens = itertools.count()

    def frame_received(self, data: bytes) -> None:
        """One frame off the wire: ours, forged, dropped, delayed or queued for the node."""
        try:
            header = peek(data)
        except WireError:
            self._ready(data)  # the node rejects and counts it
            return
        if header.sender_id == self.node_id and self.node_id != 0:
            if self._own_epoch is not None and header.epoch != self._own_epoch and self._authentic(data):
                self._duplicate_id(header.epoch)
            return  # our own frame, looped back (or a forgery in our name: dropped)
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

    # the receiving half of the bus Transport interface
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

    def cancel_timers(self) -> None:
        """Delayed frames not yet delivered are dropped with the transport."""
        for handle in self._timers.values():
            handle.cancel()
        self._timers.clear()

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
