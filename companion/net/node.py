"""A bus node: one sender identity that seals outgoing messages and opens incoming frames.

It joins the pure pieces (wire format, HMAC, replay guard, counters) behind two calls,
`seal(message, now_s) -> bytes` and `open(frame, now_s) -> Envelope | None`, so the agent
never handles keys or counters and a bad frame is counted, never raised.
"""

from __future__ import annotations

from collections.abc import Callable

from companion.net.messages import GCS_ID, Message
from companion.net.replay import DEFAULT_WINDOW_S, ReplayGuard, epoch_at
from companion.net.stats import BusStats
from companion.net.wire import Envelope, WireError, decode, encode
from vehicle.ports import MAX_AIRCRAFT_ID


class BusNode:
    """Seals as `node_id` with a per-boot epoch; opens with replay and time-window checks.

    node_id 0 is a listen-only node (a bus monitor): it opens frames but cannot seal.

    `epoch` defaults to `epoch_at(boot_s)`: pass the clock reading at start (wall clock live,
    simulated clock in lockstep) so a restarted node gets a larger epoch.
    """

    def __init__(
        self,
        node_id: int,
        key: bytes,
        *,
        boot_s: float,
        epoch: int | None = None,
        window_s: float = DEFAULT_WINDOW_S,
        stats: BusStats | None = None,
        decoder: Callable[[bytes, bytes], Envelope] = decode,
    ) -> None:
        if not 0 <= node_id <= 255:
            raise ValueError(
                f"node_id {node_id} outside 0..255 (aircraft 1..{MAX_AIRCRAFT_ID}, ground station {GCS_ID})"
            )
        if not key:
            raise ValueError("empty swarm key; see companion.net.keys.resolve_key")
        self.node_id = node_id
        self.epoch = epoch_at(boot_s) if epoch is None else epoch
        self.stats = stats if stats is not None else BusStats()
        self._key = key
        self._counter = 0
        self._guard = ReplayGuard(window_s)
        self._decode = decoder  # a medium may share one verified decode of a frame among receivers

    def seal(self, message: Message, now_s: float) -> bytes:
        """The signed frame for `message`, counted as sent; ValueError if it cannot be sent."""
        self._counter += 1
        frame = encode(
            message,
            key=self._key,
            sender_id=self.node_id,
            epoch=self.epoch,
            counter=self._counter,
            sent_s=now_s,
        )
        self.stats.sent += 1
        return frame

    def open(self, frame: bytes, now_s: float) -> Envelope | None:
        """The verified message, or None (counted under its reason) for anything unacceptable."""
        try:
            env = self._decode(frame, self._key)
        except WireError as exc:
            self.stats.reject(exc.reason)
            return None
        reason = self._guard.check(env.sender_id, env.epoch, env.counter, env.sent_s, now_s)
        if reason is not None:
            self.stats.reject(reason)
            return None
        self.stats.delivered += 1
        return env

    def forget(self, sender_id: int) -> None:
        """Forget a sender's replay state (it left the swarm)."""
        self._guard.forget(sender_id)
