"""The in-memory medium of the lockstep runtime: real frames, simulated time, seeded faults.

One `MemoryMedium` stands for the radio channel; each node attaches a `MemoryPort`. A frame
sent at now_s is offered to every other attached port; the shared FaultModel decides per
receiver to drop it (counted in that receiver's stats) or to deliver it at some time t (or
twice, for a duplicate), and `receive_due(now_s)` hands out, in order of delivery time, the
frames due by now_s: jitter wider than the spacing of frames reorders them, as on a radio.
Nothing here reads a clock: the runtime passes simulated time in.
"""

from __future__ import annotations

import heapq
import itertools

from companion.net.faults import FaultModel
from companion.net.stats import BusStats
from companion.net.wire import Envelope, WireError, decode, peek

_DECODED_MAX = 8192


class MemoryPort:
    """One node's attachment to the medium; implements the bus Transport interface."""

    def __init__(self, medium: MemoryMedium, node_id: int, stats: BusStats) -> None:
        self.medium = medium
        self.node_id = node_id
        self.stats = stats
        self._queue: list[tuple[float, int, bytes]] = []  # (deliver_at_s, arrival order, frame)

    def send(self, frame: bytes, now_s: float) -> None:
        """Broadcast `frame` to every other port attached to the medium."""
        self.medium.broadcast(self.node_id, frame, now_s)

    def receive_due(self, now_s: float) -> list[bytes]:
        """Frames whose delivery time is <= now_s, earliest first."""
        out: list[bytes] = []
        while self._queue and self._queue[0][0] <= now_s:
            out.append(heapq.heappop(self._queue)[2])
        return out

    def next_due_s(self) -> float | None:
        """When the next queued frame becomes due (lets the runtime skip idle time)."""
        return self._queue[0][0] if self._queue else None

    def set_position(self, node_id: int, x_m: float, y_m: float) -> None:
        """Where `node_id` is, as this node learned it; the medium keeps only each node's own.

        The simulated channel knows the truth: a node's own position (reported when it sends
        a beacon) goes into the shared `medium.positions`; what it heard of others, possibly
        delayed, is not needed here. The runtime may also write `medium.positions` directly.
        """
        if node_id == self.node_id:
            self.medium.positions[node_id] = (x_m, y_m)

    def close(self) -> None:
        """Leave the medium (a dropped or restarting aircraft); queued frames are lost."""
        self.medium.detach(self.node_id, self)

    def _enqueue(self, deliver_at_s: float, order: int, frame: bytes) -> None:
        heapq.heappush(self._queue, (deliver_at_s, order, frame))


class MemoryMedium:
    """A broadcast channel between attached ports, with fault injection on every link."""

    def __init__(self, faults: FaultModel | None = None) -> None:
        self.faults = faults or FaultModel()
        self._decoded: dict[tuple[bytes, bytes], Envelope] = {}
        self.positions: dict[int, tuple[float, float]] = {}
        self._ports: dict[int, MemoryPort] = {}
        self._order = itertools.count()

    def attach(self, node_id: int, stats: BusStats | None = None) -> MemoryPort:
        """A new port for `node_id` (replacing any earlier one, as after a restart)."""
        port = MemoryPort(self, node_id, stats if stats is not None else BusStats())
        self._ports[node_id] = port
        return port

    def detach(self, node_id: int, port: MemoryPort | None = None) -> None:
        """Remove `node_id`'s port (only if it is still `port`, when given)."""
        if port is None or self._ports.get(node_id) is port:
            self._ports.pop(node_id, None)

    def broadcast(self, sender_id: int, frame: bytes, now_s: float) -> None:
        """Offer one frame from `sender_id` to every other port, through the fault model."""
        try:
            round_ = peek(frame).round
        except WireError:
            round_ = None  # the receiver rejects and counts it; faults still apply
        if self.faults.perfect:  # no faults configured: the same outcome without a decision per link
            order = next(self._order)
            for receiver_id, port in self._ports.items():
                if receiver_id != sender_id:
                    port._enqueue(now_s, order, frame)
            return
        for receiver_id in sorted(self._ports):
            if receiver_id == sender_id:
                continue
            port = self._ports[receiver_id]
            verdict = self.faults.decide(sender_id, receiver_id, round_, now_s, self.positions)
            if verdict.dropped:
                port.stats.drop(verdict.reason)
            for deliver_at_s in verdict.times:  # a duplicate is queued on its own, at its own time
                port._enqueue(deliver_at_s, next(self._order), frame)

    def decode(self, frame: bytes, key: bytes) -> Envelope:
        """`wire.decode`, verified once per frame for all receivers (the same bytes reach them all).

        Verification is a pure function of (frame, key); replay checks stay per receiver.
        Entries are dropped once many frames have passed, so memory stays bounded.
        """
        hit = self._decoded.get((frame, key))
        if hit is None:
            hit = decode(frame, key)
            if len(self._decoded) >= _DECODED_MAX:
                self._decoded.clear()
            self._decoded[(frame, key)] = hit
        return hit

    def deliver_due(self, now_s: float) -> dict[int, list[bytes]]:
        """Every port's due frames at once: {node_id: [frame, ...]} (ports with none omitted)."""
        due = {node_id: port.receive_due(now_s) for node_id, port in sorted(self._ports.items())}
        return {node_id: frames for node_id, frames in due.items() if frames}

    def next_due_s(self) -> float | None:
        """The earliest delivery time queued on any port."""
        times = [t for port in self._ports.values() if (t := port.next_due_s()) is not None]
        return min(times) if times else None
