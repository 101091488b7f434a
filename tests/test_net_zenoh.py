"""The swarm bus over real Zenoh on loopback: a router, client and peer nodes, a subprocess.

Zenoh is pub/sub without history: a frame published before a subscription has reached the
publisher is not delivered, as a broadcast sent before a radio is on. So each scenario first
lets every node hear every other (`settle`: beacons until all are heard), then measures the
frames it sends after that from counters taken at that moment.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import socket
import sys
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from contextlib import AsyncExitStack, asynccontextmanager
from pathlib import Path
from typing import Any

import pytest

from companion.net.bus import SwarmBus
from companion.net.bus_args import bus_config, zenoh_endpoints
from companion.net.faults import FaultConfig, FaultModel
from companion.net.messages import Ack, Beacon, Command
from companion.net.udp import UdpBusConfig
from companion.net.zenoh_bus import ZenohBusConfig, ZenohBusError, check_listen, open_session
from gcs.settings import GcsSettings

KEY = b"zenoh-loopback-test-key-01234567"
REPO = Path(__file__).resolve().parents[1]
TIMEOUT_S = 20.0


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def beacon(aircraft_id: int, round_: int = 0) -> Beacon:
    return Beacon(aircraft_id, 1.0, 100.0 * aircraft_id, 0.0, 300.0, 30.0, 0.0, 90.0, 0, round_)


@asynccontextmanager
async def router() -> AsyncIterator[str]:
    """An in-process Zenoh router on a free loopback port; yields its endpoint."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    config = ZenohBusConfig(mode="router", listen=(endpoint,), multicast_scouting=False)
    session = await asyncio.to_thread(open_session, config)
    try:
        yield endpoint
    finally:
        session.close()


def run(test: Callable[[Callable[..., Awaitable[SwarmBus]]], Awaitable[None]], mode: str = "client") -> None:
    """Run one scenario with `open_bus(node_id, **kwargs)` opening nodes through one router."""

    async def main() -> None:
        async with AsyncExitStack() as stack:
            endpoint = await stack.enter_async_context(router())
            config = ZenohBusConfig(mode=mode, connect=(endpoint,), multicast_scouting=False)  # type: ignore[arg-type]

            async def open_bus(node_id: int, **kwargs: Any) -> SwarmBus:
                bus = await SwarmBus.live(
                    node_id=node_id, key=kwargs.pop("key", KEY), config=config, **kwargs
                )
                stack.callback(bus.close)
                return bus

            await asyncio.wait_for(test(open_bus), TIMEOUT_S)

    asyncio.run(main())


async def settle(buses: dict[int, SwarmBus]) -> None:
    """Beacons from every node until every node has heard every other."""
    heard: dict[int, set[int]] = {i: set() for i in buses}
    while any(heard[i] != set(buses) - {i} for i in buses):
        for i, bus in buses.items():
            bus.send(beacon(i), time.time())
        await asyncio.sleep(0.05)
        for i, bus in buses.items():
            heard[i] |= {env.sender_id for env in bus.receive(time.time())}


async def recv_n(bus: SwarmBus, n: int) -> list[int]:
    return sorted([(await bus.recv()).sender_id for _ in range(n)])


@pytest.mark.parametrize("mode", ["client", "peer"])
def test_every_node_hears_every_other_and_nothing_forged_gets_in(mode: str) -> None:
    async def scenario(open_bus: Callable[..., Awaitable[SwarmBus]]) -> None:
        buses = {i: await open_bus(i) for i in (1, 2, 3)}
        intruder = await open_bus(9, key=b"a-key-that-is-not-the-swarm-key")
        await settle(buses)
        before = {i: bus.stats.delivered for i, bus in buses.items()}
        for i, bus in buses.items():
            bus.send(Ack(i, 7), time.time())
        for i, bus in buses.items():
            assert await recv_n(bus, 2) == [j for j in buses if j != i]
            assert bus.stats.delivered - before[i] == 2
        while not all(bus.stats.rejected_by["bad_signature"] for bus in buses.values()):
            intruder.send(Command(1, "drop", {"aircraft": [1, 2, 3]}), time.time())  # until all heard it
            await asyncio.sleep(0.05)
            for bus in buses.values():
                assert [env.sender_id for env in bus.receive(time.time())] == []  # nothing from 9, ever
        for bus in buses.values():
            assert set(bus.stats.rejected_by) == {"bad_signature"}

    run(scenario, mode)


def test_a_frame_replayed_on_zenoh_is_refused() -> None:
    async def scenario(open_bus: Callable[..., Awaitable[SwarmBus]]) -> None:
        one, two = await open_bus(1), await open_bus(2)
        await settle({1: one, 2: two})
        captured: list[bytes] = []
        spy_session = await asyncio.to_thread(
            open_session,
            ZenohBusConfig("client", one.transport.config.connect, multicast_scouting=False),  # type: ignore[attr-defined]
        )
        try:
            spy = spy_session.declare_subscriber(
                "fixedwing-swarm/bus", lambda s: captured.append(s.payload.to_bytes())
            )
            await asyncio.sleep(0.3)
            one.send(Ack(1, 42), time.time())
            assert (await two.recv()).message == Ack(1, 42)
            deadline = time.monotonic() + 5
            while not captured and time.monotonic() < deadline:
                await asyncio.sleep(0.02)
            assert captured, "the spy heard the frame"
            spy_session.put("fixedwing-swarm/bus", captured[-1])  # the same bytes again
            await asyncio.sleep(0.3)
            assert two.receive(time.time()) == []
            assert sum(n for r, n in two.stats.rejected_by.items() if r != "bad_signature") == 1
            spy.undeclare()
        finally:
            spy_session.close()

    run(scenario)


def test_fault_injection_is_the_same_on_zenoh() -> None:
    async def scenario(open_bus: Callable[..., Awaitable[SwarmBus]]) -> None:
        sender = await open_bus(1)
        lossy_faults = FaultModel(FaultConfig())
        lossy = await open_bus(2, faults=lossy_faults)
        slow_faults = FaultModel(FaultConfig())
        slow = await open_bus(3, faults=slow_faults, speedup=2.0)
        await settle({1: sender, 2: lossy, 3: slow})
        lossy_faults.config = FaultConfig(loss=1.0)
        slow_faults.config = FaultConfig(delay_s=0.6)
        loop = asyncio.get_running_loop()
        sent_at = loop.time()
        for k in range(5):
            sender.send(Ack(1, k), time.time())
        got = [(await slow.recv()).message for _ in range(5)]
        waited_s = loop.time() - sent_at
        assert got == [Ack(1, k) for k in range(5)]
        assert 0.28 <= waited_s < 3.0, waited_s  # 0.6 clock s at speedup 2
        await asyncio.sleep(0.2)
        assert lossy.receive(time.time()) == []
        assert lossy.stats.dropped_by["loss"] == 5

    run(scenario)


def test_a_second_process_with_the_same_id_is_noticed_on_zenoh() -> None:
    async def scenario(open_bus: Callable[..., Awaitable[SwarmBus]]) -> None:
        first = await open_bus(5, boot_s=100.0)
        witness = await open_bus(6)
        await settle({5: first, 6: witness})
        twin = await open_bus(5, boot_s=200.0)
        deadline = time.monotonic() + 10
        while not (first.stats.rejected_by["duplicate_id"] and twin.stats.rejected_by["duplicate_id"]):
            assert time.monotonic() < deadline, "the twins never noticed each other"
            first.send(Ack(5, 1), time.time())
            twin.send(Ack(5, 2), time.time())
            await asyncio.sleep(0.05)

    run(scenario)


def test_router_and_listener_subprocesses_carry_the_bus() -> None:
    async def scenario() -> None:
        endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
        env = {**os.environ, "SWARM_KEY": KEY.decode()}
        routing = await asyncio.create_subprocess_exec(
            sys.executable,
            "-m",
            "companion.net",
            "router",
            "--listen",
            endpoint,
            cwd=REPO,
            env=env,
            stdout=asyncio.subprocess.PIPE,
        )
        assert routing.stdout is not None
        try:
            assert json.loads(await routing.stdout.readline())["ready"] is True
            client = ["--bus", "zenoh", "--zenoh-mode", "client", "--zenoh-connect", endpoint]
            listener = await asyncio.create_subprocess_exec(
                sys.executable,
                "-m",
                "companion.net",
                "listen",
                *client,
                "--count",
                "2",
                "--timeout",
                "15",
                cwd=REPO,
                env=env,
                stdout=asyncio.subprocess.PIPE,
            )
            assert listener.stdout is not None
            assert json.loads(await listener.stdout.readline()) == {"ready": True}
            config = ZenohBusConfig("client", (endpoint,), multicast_scouting=False)
            with await SwarmBus.live(node_id=4, key=KEY, config=config) as bus:
                heard: list[dict[str, Any]] = []
                while len(heard) < 2:  # beacons until the listener's subscription is known
                    bus.send(beacon(4, len(heard)), time.time())
                    try:
                        line = await asyncio.wait_for(listener.stdout.readline(), 0.2)
                    except TimeoutError:
                        continue
                    heard.append(json.loads(line))
            assert [(m["sender"], m["type"]) for m in heard] == [(4, "Beacon"), (4, "Beacon")]
            out, _ = await listener.communicate()
            assert "stats" in json.loads(out.decode().splitlines()[-1])
            assert listener.returncode == 0
        finally:
            routing.terminate()
            assert await routing.wait() == 0

    asyncio.run(asyncio.wait_for(scenario(), TIMEOUT_S))


def test_bus_flags_refuse_contradictions_with_clear_messages() -> None:
    udp = UdpBusConfig()
    assert bus_config(None, udp) is udp
    assert bus_config("zenoh", udp) == ZenohBusConfig()
    with pytest.raises(ValueError, match="need --bus zenoh"):
        bus_config("udp", udp, connect=("tcp/10.0.0.1:7447",))
    with pytest.raises(ValueError, match="client needs --zenoh-connect"):
        bus_config("zenoh", udp, mode="client")
    for bad in ("10.0.0.1:7447", "tcp/10.0.0.1", "tcp/a b:1", "tcp/x:1,udp/"):
        with pytest.raises(ValueError, match="not a Zenoh endpoint"):
            zenoh_endpoints(bad)
    assert zenoh_endpoints("tcp/10.0.0.1:7447, udp/[::1]:7447") == ("tcp/10.0.0.1:7447", "udp/[::1]:7447")
    with pytest.raises(ValueError, match="need --bus zenoh"):
        GcsSettings(zenoh_connect="tcp/10.0.0.1:7447")
    settings = GcsSettings(bus="zenoh", zenoh_mode="client", zenoh_connect="tcp/10.0.0.1:7447")
    assert settings.bus_config() == ZenohBusConfig("client", ("tcp/10.0.0.1:7447",))
    assert GcsSettings().bus_config() is None  # no port, no zenoh: no bus


def test_a_zenoh_endpoint_that_cannot_be_used_is_one_line() -> None:
    with socket.socket() as hog:
        hog.bind(("127.0.0.1", 0))
        hog.listen()
        taken = f"tcp/127.0.0.1:{hog.getsockname()[1]}"
        with pytest.raises(ZenohBusError, match="cannot open the Zenoh bus"):
            open_session(ZenohBusConfig("peer", listen=(taken,), multicast_scouting=False))
        with pytest.raises(ZenohBusError, match=f"cannot listen on {taken}: Address already in use"):
            check_listen(ZenohBusConfig("peer", listen=(taken,)))
    check_listen(ZenohBusConfig("peer", listen=("tcp/127.0.0.1:0", "udp/127.0.0.1:1")))  # usable


def test_the_companion_health_check_hears_a_companion_on_zenoh() -> None:
    """`python -m swarm.healthcheck companion I --bus zenoh ...`: healthy for a companion that
    beacons, not for one that does not (the containers' check on a Zenoh bus)."""

    async def scenario() -> None:
        async with router() as endpoint:
            config = ZenohBusConfig("client", (endpoint,), multicast_scouting=False)
            with await SwarmBus.live(node_id=5, key=KEY, config=config) as companion:
                env = {**os.environ, "SWARM_KEY": KEY.decode()}
                flags = ["--bus", "zenoh", "--zenoh-mode", "client", "--zenoh-connect", endpoint]
                checks = {}
                for ident in (5, 6):
                    check = await asyncio.create_subprocess_exec(
                        sys.executable,
                        "-m",
                        "swarm.healthcheck",
                        "--timeout",
                        "5",
                        "companion",
                        str(ident),
                        *flags,
                        cwd=REPO,
                        env=env,
                        stdout=asyncio.subprocess.PIPE,
                    )
                    checks[ident] = check
                while any(c.returncode is None for c in checks.values()):
                    companion.send(beacon(5), time.time())
                    await asyncio.sleep(0.1)
                    for c in checks.values():
                        with contextlib.suppress(TimeoutError):
                            await asyncio.wait_for(c.wait(), 0.01)
                outs = {i: (await c.communicate())[0].decode() for i, c in checks.items()}
                assert (checks[5].returncode, outs[5].strip()) == (0, "companion: healthy")
                assert checks[6].returncode == 1 and "no verified frame from companion 6 on zenoh" in outs[6]

    asyncio.run(asyncio.wait_for(scenario(), TIMEOUT_S))
