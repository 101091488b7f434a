"""Telemetry fan-out to WebSocket clients with back-pressure: a slow client is dropped, never waited for.

Every client owns a bounded queue. `publish` puts the frame into each queue without
waiting; a client whose queue is full has fallen `maxsize` frames behind, so it is
removed and its `on_drop` callback runs (the route cancels its sender and closes the
socket). The rest never wait for it.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass, field


@dataclass(eq=False)
class Subscriber:
    """One WebSocket client's queue of pending frames."""

    queue: asyncio.Queue[str]
    on_drop: Callable[[], object] = lambda: None
    dropped: bool = False


@dataclass
class FanOut:
    """The set of subscribers and the drop/send counters /metrics reports."""

    maxsize: int
    subscribers: set[Subscriber] = field(default_factory=set)
    frames_published: int = 0
    frames_queued: int = 0
    clients_dropped: int = 0

    def subscribe(self) -> Subscriber:
        subscriber = Subscriber(asyncio.Queue(maxsize=self.maxsize))
        self.subscribers.add(subscriber)
        return subscriber

    def unsubscribe(self, subscriber: Subscriber) -> None:
        self.subscribers.discard(subscriber)

    def publish(self, frame: str) -> list[Subscriber]:
        """Queue `frame` for every subscriber; drop and return those that are full."""
        self.frames_published += 1
        dropped: list[Subscriber] = []
        for subscriber in list(self.subscribers):
            try:
                subscriber.queue.put_nowait(frame)
                self.frames_queued += 1
            except asyncio.QueueFull:
                dropped.append(subscriber)
        for subscriber in dropped:
            self.subscribers.discard(subscriber)
            subscriber.dropped = True
            self.clients_dropped += 1
            subscriber.on_drop()
        return dropped
