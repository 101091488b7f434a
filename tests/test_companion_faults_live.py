"""A live companion applies "faults" commands to its own bus, on real UDP sockets.

One LiveCompanion (no vehicle needed: commands and beacons are bus traffic), a ground-station
node and a peer node that beacons. A faults command cutting the peer's link must make the
companion drop the peer's frames (and only those) and say so in its Progress metrics; a bad
one must fail with the reason, changing nothing.
"""

from __future__ import annotations

import asyncio
import time
from typing import Any

from conftest import free_udp_port

from companion.agent import CompanionAgent
from companion.agent_config import AgentConfig
from companion.live import LiveCompanion
from companion.net.bus import SwarmBus
from companion.net.clock import SwarmClock
from companion.net.messages import Ack, Beacon, Command, Progress
from companion.net.udp import UdpBusConfig

KEY = b"live-faults-test-key-0123456789"
ME, PEER, GCS = 5, 6, 255


async def _exchange(port: int) -> dict[str, Any]:
    clock = SwarmClock(time.time(), 1.0)
    config = UdpBusConfig(port=port)
    companion = LiveCompanion(
        CompanionAgent(AgentConfig(aircraft_id=ME, origin_lat_deg=47.0, origin_lon_deg=8.0)),
        KEY,
        clock,
        vehicle_host="127.0.0.1",
        vehicle_port=1,
        bus_config=config,
        log=lambda _text: None,
    )
    gcs = await SwarmBus.live(node_id=GCS, key=KEY, config=config, clock=clock)
    peer = await SwarmBus.live(node_id=PEER, key=KEY, config=config, clock=clock)
    running = asyncio.create_task(companion.run())
    heard: dict[int, list[Any]] = {}

    async def until(predicate: Any, what: str, timeout_s: float = 10.0) -> None:
        async with asyncio.timeout(timeout_s):
            while not predicate():
                now = clock()
                beacon = Beacon(PEER, now, 0.0, 0.0, 300.0, 30.0, 0.0, 90.0, 0, 0)
                peer.send(beacon, now)
                for env in gcs.receive(now):
                    if isinstance(env.message, Progress | Ack):
                        heard.setdefault(env.message.command_id, []).append(env.message)
                peer.receive(now)
                await asyncio.sleep(0.05)

    def final(command_id: int) -> Progress | None:
        return next((m for m in heard.get(command_id, []) if isinstance(m, Progress)), None)

    try:
        await until(lambda: PEER in companion.agent.liveness.heard_s, "the peer's beacons")
        cut = {"links": [{"between": [PEER, ME], "loss": 1.0}]}
        gcs.send(Command(1, "faults", cut, clock()), clock())
        await until(lambda: final(1) is not None, "the faults command's progress")
        last_heard = companion.agent.liveness.heard_s[PEER]
        gcs.send(Command(2, "faults", {"loss": 7}, clock()), clock())  # bad: refused, nothing changes
        await until(lambda: bool(heard.get(2)), "the bad command's answer")
        gcs.send(Command(3, "faults", {"delay_ms": 0}, clock()), clock())  # its report carries the drop count
        await until(lambda: final(3) is not None, "a later progress")
        return {
            "cut": final(1),
            "bad": heard[2],
            "later": final(3),
            "config": companion.faults.config,
            "peer_silent": companion.agent.liveness.heard_s[PEER] == last_heard,
        }
    finally:
        companion.stop()
        await running
        gcs.close()
        peer.close()


def test_a_faults_command_cuts_the_named_link_on_the_companions_own_bus() -> None:
    result = asyncio.run(_exchange(free_udp_port()))
    assert result["cut"].status == "done"
    assert result["config"].link_loss == {(PEER, ME): 1.0, (ME, PEER): 1.0}  # the bad one changed nothing
    bad = result["bad"]
    assert not any(isinstance(m, Progress) for m in bad)  # refused, not started
    assert any(isinstance(m, Ack) and not m.ok and "loss" in m.detail and "1" in m.detail for m in bad)
    assert result["peer_silent"], "the peer's beacons still got through the cut link"
    later = result["later"]
    assert later.status == "done" and later.metrics["bus_dropped"] >= 1, later.metrics  # the peer's beacons
    assert later.metrics["bus_rejected"] == 0
