"""Real UDP broadcast on loopback: several sockets and a separate process share one port."""

from __future__ import annotations

import asyncio
import json
import os
import socket
import sys
import time
from collections.abc import Awaitable, Callable
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import pytest

from companion.net.bus import SwarmBus
from companion.net.faults import FaultConfig, FaultModel, Partition
from companion.net.messages import Ack, Beacon, Command
from companion.net.udp import LOOPBACK_BROADCAST, UdpBusConfig, open_broadcast_socket
from companion.net.wire import MAX_FRAME_BYTES, VERSION

KEY = b"udp-loopback-test-key-0123456789"
REPO = Path(__file__).resolve().parents[1]
TIMEOUT_S = 10.0


def free_port() -> int:
    """A port no one uses now, picked by the kernel on the loopback broadcast address."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind((LOOPBACK_BROADCAST, 0))
        return int(sock.getsockname()[1])


def beacon(aircraft_id: int, round_: int = 0) -> Beacon:
    return Beacon(aircraft_id, 1.0, 100.0 * aircraft_id, 0.0, 300.0, 30.0, 0.0, 90.0, 0, round_)


def run(test: Callable[[UdpBusConfig, ExitStack], Awaitable[None]]) -> None:
    """Run one async scenario on a fresh port; every bus it opens is closed however it ends."""

    async def main() -> None:
        with ExitStack() as stack:
            await asyncio.wait_for(test(UdpBusConfig(port=free_port()), stack), TIMEOUT_S)

    asyncio.run(main())


async def open_bus(stack: ExitStack, config: UdpBusConfig, node_id: int, **kwargs: Any) -> SwarmBus:
    return stack.enter_context(
        await SwarmBus.live(node_id=node_id, key=kwargs.pop("key", KEY), config=config, **kwargs)
    )


async def recv_n(bus: SwarmBus, n: int) -> list[int]:
    return sorted([(await bus.recv()).sender_id for _ in range(n)])


def test_three_sockets_and_a_subprocess_all_hear_every_broadcast_on_one_port() -> None:
    async def scenario(config: UdpBusConfig, stack: ExitStack) -> None:
        listener = await asyncio.create_subprocess_exec(
            sys.executable,
            "-m",
            "companion.net",
            "listen",
            "--port",
            str(config.port),
            "--count",
            "3",
            "--timeout",
            str(TIMEOUT_S),
            cwd=REPO,
            env={**os.environ, "SWARM_KEY": KEY.decode()},
            stdout=asyncio.subprocess.PIPE,
        )
        assert listener.stdout is not None
        try:
            assert json.loads(await listener.stdout.readline()) == {"ready": True}
            buses = {i: await open_bus(stack, config, i) for i in (1, 2, 3)}
            intruder = await open_bus(stack, config, 9, key=b"a-key-that-is-not-the-swarm-key")
            intruder.send(Command(1, "drop", {"aircraft": [1, 2, 3]}), time.time())
            for i, bus in buses.items():
                bus.send(beacon(i), time.time())
            for i, bus in buses.items():  # each hears the two others, never itself
                assert await recv_n(bus, 2) == [j for j in buses if j != i]
                assert bus.stats.report() == {"sent": 1, "delivered": 2, "dropped": 0, "rejected": 1}
                assert bus.stats.rejected_by == {"bad_signature": 1}
            out, _ = await listener.communicate()
            lines = [json.loads(line) for line in out.decode().splitlines()]
            heard = sorted((m["sender"], m["type"], m["message"]["x_m"]) for m in lines[:-1])
            assert heard == [(1, "Beacon", 100.0), (2, "Beacon", 200.0), (3, "Beacon", 300.0)]
            assert lines[-1]["stats"]["rejected_by"] == {"bad_signature": 1}
            assert listener.returncode == 0
        finally:
            if listener.returncode is None:
                listener.kill()
                await listener.wait()

    run(scenario)


def test_fault_injection_on_udp_drops_and_delays_per_receiver() -> None:
    async def scenario(config: UdpBusConfig, stack: ExitStack) -> None:
        loop = asyncio.get_running_loop()
        sender = await open_bus(stack, config, 1)
        lossy_faults = FaultModel(FaultConfig(loss=1.0))
        lossy = await open_bus(stack, config, 2, faults=lossy_faults)
        slow = await open_bus(stack, config, 3, faults=FaultModel(FaultConfig(delay_s=0.3)), speedup=2.0)
        sent_at = loop.time()
        sender.send(beacon(1), time.time())
        env = await slow.recv()
        waited_s = loop.time() - sent_at
        assert env.sender_id == 1 and 0.14 <= waited_s < 2.0, waited_s  # 0.3 clock s at speedup 2
        lossy_faults.config = FaultConfig(partitions=(Partition(frozenset({1})),))  # changed live
        sender.send(beacon(1, 1), time.time())
        lossy.send(beacon(2), time.time())  # 2 still hears others: the cut is only around 1
        assert (await slow.recv()).sender_id == 1
        assert (await slow.recv()).sender_id == 2
        assert lossy.receive(1.0) == []
        assert lossy.stats.dropped_by == {"loss": 1, "partition": 1}

    run(scenario)


def test_garbage_datagrams_are_counted_not_fatal_and_a_restart_rejoins() -> None:
    async def scenario(config: UdpBusConfig, stack: ExitStack) -> None:
        buses = {i: await open_bus(stack, config, i) for i in (1, 2)}
        with open_broadcast_socket(config) as raw:
            other_version = bytes([VERSION + 1]) + bytes(100)
            oversized = b"\x01" + bytes(MAX_FRAME_BYTES)
            for junk in (b"", bytes([VERSION]), other_version, b"\xff" * 600, oversized):
                raw.sendto(junk, (config.broadcast_addr, config.port))
        buses[1].send(beacon(1), time.time())
        assert (await buses[2].recv()).counter == 1
        assert buses[2].stats.rejected_by == {"truncated": 2, "bad_version": 2, "oversized": 1}
        buses[1].close()
        reborn = await open_bus(stack, config, 1, boot_s=time.time() + 0.01)
        assert reborn.node.epoch > buses[1].node.epoch
        reborn.send(beacon(1), time.time())
        env = await buses[2].recv()
        assert (env.sender_id, env.counter, env.epoch) == (1, 1, reborn.node.epoch)

    run(scenario)


def test_send_on_a_closed_transport_is_a_clear_error() -> None:
    async def scenario(config: UdpBusConfig, stack: ExitStack) -> None:
        bus = await open_bus(stack, config, 1)
        bus.close()
        with pytest.raises(RuntimeError, match="not open"):
            bus.send(beacon(1), time.time())

    run(scenario)


def test_udp_range_limit_learns_positions_from_beacons() -> None:
    async def scenario(config: UdpBusConfig, stack: ExitStack) -> None:
        near_far = await open_bus(stack, config, 1)
        listener = await open_bus(stack, config, 3, faults=FaultModel(FaultConfig(range_m=1000.0)))
        listener.send(beacon(3, 0), time.time())  # x = 300 m: its own position
        far = Beacon(1, 1.0, 5000.0, 0.0, 300.0, 30.0, 0.0, 90.0, 0, 1)
        near = Beacon(1, 1.0, 800.0, 0.0, 300.0, 30.0, 0.0, 90.0, 0, 2)
        near_far.send(far, time.time())  # judged by the position it carries: 4700 m, dropped
        near_far.send(near, time.time())  # 500 m: delivered, and 1's position is learned
        assert (await listener.recv()).message == near
        assert listener.transport.positions[1] == (800.0, 0.0)  # type: ignore[attr-defined]
        near_far.send(Ack(1, 5), time.time())  # no position of its own: the learned one counts
        assert (await listener.recv()).message == Ack(1, 5)
        assert listener.stats.dropped_by == {"range": 1}

    run(scenario)


def test_a_port_held_without_sharing_is_a_clear_error() -> None:
    config = UdpBusConfig(port=free_port())
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as hog:
        hog.bind(config.bind)  # no SO_REUSEADDR: nobody may share it
        with pytest.raises(OSError, match=f"cannot open the swarm bus on 127.255.255.255:{config.port}"):
            open_broadcast_socket(config)


def test_a_second_process_with_the_same_id_is_noticed(caplog: pytest.LogCaptureFixture) -> None:
    async def scenario(config: UdpBusConfig, stack: ExitStack) -> None:
        first = await open_bus(stack, config, 5, boot_s=100.0)
        twin = await open_bus(stack, config, 5, boot_s=200.0)
        witness = await open_bus(stack, config, 6)
        first.send(Ack(5, 1), time.time())
        twin.send(Ack(5, 2), time.time())
        first.send(Ack(5, 3), time.time())  # an older epoch than the twin's: refused by peers
        twin.send(Ack(5, 4), time.time())
        got = [(await witness.recv()).message for _ in range(3)]
        assert [m.command_id for m in got] == [1, 2, 4]  # type: ignore[union-attr]
        assert witness.stats.rejected_by == {"old_epoch": 1}
        assert first.stats.rejected_by == {"duplicate_id": 2}  # each hears the other's frames
        assert twin.stats.rejected_by == {"duplicate_id": 2}

    with caplog.at_level("WARNING", logger="companion.net.receiver"):
        run(scenario)
    assert "another node sends as id 5" in caplog.text
