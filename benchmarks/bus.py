"""Swarm-bus throughput, and what one node's receiving costs as the swarm grows.

Prints one JSON line per measurement:
{"benchmark": "bus", "case": ..., "messages": n, "seconds": t, "messages_per_s": r, "frame_bytes": b}
and, for the swarm sizes of `--counts`, on each transport of `--transports` and each schedule of
`--schedules` ("before": a beacon every second listing every peer; "after": `beacon_scale`):
{"benchmark": "bus_load", "transport": ..., "schedule": ..., "aircraft": n, "beacons": b,
 "delivered": d, "frame_bytes": f, "cpu_s_per_swarm_s": c, "cpu_us_per_beacon": u}
where c is the CPU one node spends receiving the beacons of n - 1 peers for `--sim-s` swarm
seconds (transport, verification, decoding, replay check, liveness bookkeeping), per swarm
second. UDP and Zenoh are real sockets on free loopback ports (Zenoh through a router); their
peers run in a second process, fed at `--speedup` times swarm time, so only the receiver is
counted.
Run: .venv/bin/python benchmarks/bus.py [--messages N] [--repeat K] [--counts 12,50,100,250]
     [--transports memory,udp,zenoh] [--schedules before,after] [--sim-s 60] [--speedup 10]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing
import random
import socket
import time
from collections.abc import Callable
from multiprocessing.synchronize import Event

from companion.net.bus import SwarmBus
from companion.net.faults import FaultConfig, FaultModel
from companion.net.liveness import Liveness, relay_limit
from companion.net.memory import MemoryMedium
from companion.net.messages import Beacon
from companion.net.node import BusNode
from companion.net.schedule import Schedule
from companion.net.udp import UdpBusConfig
from companion.net.zenoh_bus import ZenohBusConfig, open_session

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


SCHEDULE = Schedule()
CHECK_S = 0.5  # how often a companion asks who is alive (companion/agent.py, LIVENESS_CHECK_S)


def feed(n: int, schedule: str, sim_s: float) -> list[Beacon]:
    """The beacons a node hears from its n - 1 peers in `sim_s` swarm seconds, in time order:
    "before" every second with every peer heard, "after" at the scaled period with the rotating
    share of `relay_limit` (each peer heard all the others)."""
    rng = random.Random(n)
    peers = list(range(1, n))
    period = SCHEDULE.beacon_period_s if schedule == "before" else SCHEDULE.beacon_period_for(n)
    out = []
    for i in peers:
        others = [p for p in range(1, n + 1) if p != i]
        limit = len(others) if schedule == "before" else relay_limit(len(others))
        t, k = rng.uniform(0.0, period), 0
        while t < sim_s:
            start = k * limit % len(others)
            share = sorted((others[start:] + others[:start])[:limit])
            heard = [(p, round(rng.uniform(0.0, period), 3)) for p in share]
            out.append(Beacon(i, t, 100.0 * i, 0.0, 300.0, 30.0, 0.0, 90.0, 1, 65535, heard))
            t, k = t + period, k + 1
    return sorted(out, key=lambda b: b.time_s)


def receiving(liveness: Liveness, beacon: Beacon, next_check_s: float) -> float:
    """What a companion does with a received beacon: liveness, and the alive check when due."""
    liveness.on_beacon(beacon, beacon.time_s)
    if beacon.time_s >= next_check_s:
        liveness.alive(beacon.time_s)
        return beacon.time_s + CHECK_S
    return next_check_s


def load_line(
    transport: str,
    schedule: str,
    n: int,
    beacons: list[Beacon],
    delivered: int,
    cpu_s: float,
    sim_s: float,
    frame_bytes: int,
) -> None:
    line = {"benchmark": "bus_load", "transport": transport, "schedule": schedule, "aircraft": n}
    line |= {"beacons": len(beacons), "delivered": delivered, "frame_bytes": frame_bytes}
    line |= {
        "cpu_s_per_swarm_s": round(cpu_s / sim_s, 5),
        "cpu_us_per_beacon": round(1e6 * cpu_s / max(1, delivered), 1),
    }
    print(json.dumps(line), flush=True)


def load_memory(n: int, schedule: str, sim_s: float) -> None:
    """One node of the in-memory medium receiving (the senders' broadcasts are not counted)."""
    beacons = feed(n, schedule, sim_s)
    medium = MemoryMedium()
    rx = SwarmBus.memory(medium, node_id=n, key=KEY, boot_s=0.0)
    senders = {i: BusNode(i, KEY, boot_s=0.0) for i in range(1, n)}
    frames = [(b.time_s, b.aircraft_id, senders[b.aircraft_id].seal(b, b.time_s)) for b in beacons]
    liveness, next_check_s, cpu_s, delivered = Liveness(n, SCHEDULE.peer_timeout_s), 0.0, 0.0, 0
    for t, sender, frame in frames:
        medium.broadcast(sender, frame, t)
        start = time.process_time()
        for env in rx.receive(t):
            next_check_s = receiving(liveness, env.message, next_check_s)  # type: ignore[arg-type]
            delivered += 1
        cpu_s += time.process_time() - start
    load_line("memory", schedule, n, beacons, delivered, cpu_s, sim_s, max(len(f) for *_, f in frames))


def free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def send_feed(
    transport: str, target: str, n: int, schedule: str, sim_s: float, speedup: float, ready: Event, go: Event
) -> None:
    """The peers' side, in its own process: seal each beacon when due (on the wall clock, which
    the receiver's replay window checks) and put it on UDP broadcast or the Zenoh router."""
    senders = {i: BusNode(i, KEY, boot_s=time.time()) for i in range(1, n)}
    beacons = feed(n, schedule, sim_s)
    if transport == "udp":
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
        address = ("127.255.255.255", int(target))

        def put(frame: bytes) -> None:
            sock.sendto(frame, address)
    else:
        router = open_session(ZenohBusConfig(mode="router", listen=(target,), multicast_scouting=False))
        config = ZenohBusConfig(mode="client", connect=(target,), multicast_scouting=False)
        client = open_session(config)  # held: a session no longer referenced is closed
        publisher = client.declare_publisher(config.key, express=True)

        def put(frame: bytes) -> None:
            publisher.put(frame)

    ready.set()
    go.wait()
    time.sleep(1.0)  # the receiver's subscription reaches the router
    start = time.time()
    for b in beacons:
        delay = start + b.time_s / speedup - time.time()
        if delay > 0:
            time.sleep(delay)
        put(senders[b.aircraft_id].seal(b, time.time()))
    if transport != "udp":
        time.sleep(1.0)
        client.close()
        router.close()


def load_live(transport: str, n: int, schedule: str, sim_s: float, speedup: float) -> None:
    """One live node receiving from a second process: this process's CPU, start to last frame."""
    if transport == "udp":
        target = str(free_port(socket.SOCK_DGRAM))
        config: UdpBusConfig | ZenohBusConfig = UdpBusConfig(port=int(target))
    else:
        target = f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}"
        config = ZenohBusConfig(mode="client", connect=(target,), multicast_scouting=False)
    beacons = feed(n, schedule, sim_s)
    context = multiprocessing.get_context("spawn")
    ready, go = context.Event(), context.Event()
    args = (transport, target, n, schedule, sim_s, speedup, ready, go)
    peers = context.Process(target=send_feed, args=args, daemon=True)
    peers.start()
    ready.wait(60.0)

    async def receive() -> tuple[int, float, int]:
        bus = await SwarmBus.live(node_id=n, key=KEY, config=config)
        liveness, next_check_s, delivered, frame_bytes = Liveness(n, SCHEDULE.peer_timeout_s), 0.0, 0, 0
        go.set()
        start = None
        try:
            while delivered < len(beacons):
                env = await asyncio.wait_for(bus.recv(), 5.0 + 60.0 / speedup)
                start = time.process_time() if start is None else start
                next_check_s = receiving(liveness, env.message, next_check_s)  # type: ignore[arg-type]
                delivered += 1
        except TimeoutError:
            pass  # frames lost on the way: counted in `delivered`
        finally:
            bus.close()
        return delivered, time.process_time() - (start or time.process_time()), frame_bytes

    delivered, cpu_s, _ = asyncio.run(receive())
    peers.join(30.0)
    frame_bytes = len(BusNode(1, KEY, boot_s=0.0).seal(beacons[-1], 0.0))
    load_line(transport, schedule, n, beacons, delivered, cpu_s, sim_s, frame_bytes)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--messages", type=int, default=50_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--counts", default="12,50,100,250", help="swarm sizes for the load lines")
    parser.add_argument("--transports", default="memory,udp,zenoh")
    parser.add_argument("--schedules", default="before,after", help="before: 1 s, every peer listed")
    parser.add_argument("--sim-s", type=float, default=60.0, help="swarm seconds of beacons fed")
    parser.add_argument("--speedup", type=float, default=10.0, help="live feeds, swarm s per wall s")
    parser.add_argument("--load-only", action="store_true", help="skip the throughput cases")
    args = parser.parse_args()
    for transport in args.transports.split(","):
        for schedule in args.schedules.split(","):
            for count in map(int, args.counts.split(",")):
                if transport == "memory":
                    load_memory(count, schedule, args.sim_s)
                else:
                    load_live(transport, count, schedule, args.sim_s, args.speedup)
    if args.load_only:
        return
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
