"""Swarm-bus throughput: encode+sign and verify+decode of a state beacon, messages per second.

Prints one JSON line per measurement:
{"benchmark": "bus", "case": ..., "messages": n, "seconds": t, "messages_per_s": r, "frame_bytes": b}
Run: .venv/bin/python benchmarks/bus.py [--messages N] [--repeat K]
"""

from __future__ import annotations

import argparse
import json
import random
import time
from collections.abc import Callable

from companion.net.bus import SwarmBus
from companion.net.faults import FaultConfig, FaultModel
from companion.net.memory import MemoryMedium
from companion.net.messages import Beacon
from companion.net.node import BusNode

KEY = b"benchmark-swarm-key-0123456789"


def beacon(i: int) -> Beacon:
    return Beacon(3, i * 0.1, 1234.5 + i, 5678.25, 300.0, 29.8, 1.2, 87.5, 7, i % 1000)


def measure(case: str, n: int, run: Callable[[], int], repeat: int) -> None:
    """Best of `repeat` runs: the machine is shared, the minimum is the least disturbed."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        frame_bytes = run()
        times.append(time.perf_counter() - start)
    seconds = min(times)
    line = {"benchmark": "bus", "case": case, "messages": n, "best_of": repeat, "seconds": round(seconds, 4)}
    line |= {"messages_per_s": round(n / seconds), "frame_bytes": frame_bytes}
    print(json.dumps(line), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--messages", type=int, default=50_000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    n, repeat = args.messages, args.repeat
    beacons = [beacon(i) for i in range(n)]
    tx = BusNode(3, KEY, boot_s=0.0)
    frames: list[bytes] = []

    def seal() -> int:
        frames[:] = [tx.seal(b, 1.0) for b in beacons]
        return len(frames[0])

    def open_() -> int:
        rx = BusNode(9, KEY, boot_s=0.0)
        opened = [rx.open(f, 1.0) for f in frames]
        assert all(e is not None for e in opened) and rx.stats.delivered == n
        return len(frames[0])

    def forged() -> int:
        rx = BusNode(9, b"another-key-0123456789", boot_s=0.0)
        assert all(rx.open(f, 1.0) is None for f in frames)
        return len(frames[0])

    def lockstep_round() -> int:
        medium = MemoryMedium(FaultModel(FaultConfig(loss_by_round=(0.18, 0.09)), random.Random(1)))
        buses = [SwarmBus.memory(medium, node_id=i, key=KEY, boot_s=0.0) for i in range(1, 13)]
        rounds = max(1, n // (12 * 11))
        for k in range(rounds):
            for bus in buses:
                bus.send(Beacon(bus.node.node_id, 0.0, 0.0, 0.0, 300.0, 30.0, 0.0, 90.0, 0, k % 2), k * 0.1)
            for bus in buses:
                bus.receive(k * 0.1)
        return len(frames[0])

    measure("beacon encode+sign", n, seal, repeat)
    measure("beacon verify+decode", n, open_, repeat)
    measure("beacon reject forged", n, forged, repeat)
    pairs = max(1, n // 132) * 132
    measure("12-node lockstep broadcast (frame-receiver pairs)", pairs, lockstep_round, repeat)


if __name__ == "__main__":
    main()
