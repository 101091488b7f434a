"""The live companion runtime: one agent on real sockets and the swarm clock.

The agent's MAVLink link is a TCP connection to its own vehicle (reconnected with backoff);
the swarm bus is UDP broadcast, with a fault model that a "faults" command changes (the
ground station plays a scenario's network faults that way), and every Progress carries the
node's bus drop and reject counts. Every companion of a swarm reads the same swarm clock,
`epoch + (wall - epoch) * speedup`, so their round schedules and the bus's replay windows
agree across processes; the ground station must use the same clock (see `swarm up`).
MAVLink signing timestamps are real time, not swarm time: this shell keeps the link's signing
clock on the wall clock's Unix time.
"""

from __future__ import annotations

import asyncio
import contextlib
import random
import signal
import time
from collections.abc import Callable
from dataclasses import replace

from companion.agent import CompanionAgent
from companion.net.bus import SwarmBus
from companion.net.bus_args import BusConfig
from companion.net.clock import SwarmClock
from companion.net.commands import Faults
from companion.net.faults import FaultModel
from companion.net.messages import Progress

# The agent steps every TICK_SWARM_S swarm seconds, as in the lockstep runtime, but never more
# often than every MIN_TICK_WALL_S nor less often than every MAX_TICK_WALL_S wall seconds (a
# wake-up costs about 0.1 ms of CPU here: at 1x a 50 Hz tick was a third of a companion's CPU).
TICK_SWARM_S = 0.1
MIN_TICK_WALL_S = 0.02
MAX_TICK_WALL_S = 0.1
RECONNECT_MAX_S = 2.0


def tick_wall_s_at(speedup: float) -> float:
    """Wall seconds between agent steps at `speedup`: TICK_SWARM_S of swarm time, bounded."""
    return min(MAX_TICK_WALL_S, max(MIN_TICK_WALL_S, TICK_SWARM_S / speedup))


class LiveCompanion:
    """Runs `agent` against its vehicle at `vehicle_host:vehicle_port` and the UDP bus."""

    def __init__(
        self,
        agent: CompanionAgent,
        key: bytes,
        clock: SwarmClock,
        *,
        vehicle_host: str,
        vehicle_port: int,
        bus_config: BusConfig,
        log: Callable[[str], None] = lambda text: print(text, flush=True),
    ) -> None:
        self.agent = agent
        self.key = key
        self.clock = clock
        self.vehicle_host = vehicle_host
        self.vehicle_port = vehicle_port
        self.bus_config = bus_config
        self.log = log
        self._writer: asyncio.StreamWriter | None = None
        self._stop = asyncio.Event()
        # A perfect network until a "faults" command changes it (applied on receiving, per node).
        self.faults = FaultModel(rng=random.Random(agent.id))
        agent.apply_faults = self._apply_faults

    def _apply_faults(self, faults: Faults, sent_s: float) -> str | None:
        error = self.faults.apply_command(faults, sent_s)
        self.log(
            f"companion {self.agent.id}: faults {'not changed: ' + error if error else faults.changes()}"
        )
        return error

    def stop(self) -> None:
        self._stop.set()

    def _now(self) -> float:
        """Swarm time, with the vehicle link's signing clock (if any) brought to the Unix time."""
        signing = self.agent.link.signing
        if signing is not None:
            signing.advance(time.time())
        return self.clock()

    async def run(self) -> None:
        bus = await SwarmBus.live(
            node_id=self.agent.id,
            key=self.key,
            boot_s=self.clock(),
            config=self.bus_config,
            clock=self.clock,
            speedup=self.clock.speedup,
            faults=self.faults,
        )
        self.log(
            f"companion {self.agent.id}: vehicle tcp:{self.vehicle_host}:{self.vehicle_port}, "
            f"bus {self.bus_config.describe()}"
        )
        try:
            async with asyncio.TaskGroup() as tasks:
                link = tasks.create_task(self._vehicle_link())
                tick = tasks.create_task(self._tick(bus))
                await self._stop.wait()
                link.cancel()
                tick.cancel()
        finally:
            bus.close()
            if self._writer is not None:
                self._writer.close()

    async def _vehicle_link(self) -> None:
        backoff = 0.1
        while True:
            try:
                reader, writer = await asyncio.open_connection(self.vehicle_host, self.vehicle_port)
            except OSError:
                await asyncio.sleep(backoff)
                backoff = min(backoff * 2.0, RECONNECT_MAX_S)
                continue
            backoff = 0.1
            self._writer = writer
            self.log(f"companion {self.agent.id}: connected to its vehicle")
            try:
                while data := await reader.read(65536):
                    self.agent.on_vehicle(data, self._now())
            except OSError:
                pass
            self._writer = None
            self.log(f"companion {self.agent.id}: vehicle link lost, reconnecting")

    async def _tick(self, bus: SwarmBus) -> None:
        tick_wall_s = tick_wall_s_at(self.clock.speedup)
        while True:
            now = self._now()
            for env in bus.receive(now):
                self.agent.on_bus(env, now)
            to_vehicle, messages = self.agent.step(now)
            if to_vehicle and self._writer is not None:
                self._writer.write(to_vehicle)
            for message in messages:
                if isinstance(message, Progress):  # with the bus counts, so link faults show live
                    stats = bus.stats
                    counts = {"bus_dropped": float(stats.dropped), "bus_rejected": float(stats.rejected)}
                    message = replace(message, metrics={**message.metrics, **counts})
                    self.log(
                        f"companion {self.agent.id}: t={now - self.clock.epoch_s:.1f} s command "
                        f"{message.command_id} {message.status} (rounds {message.comm_rounds}, "
                        f"alive {sorted(self.agent.live_members(now))})"
                        + (f": {message.detail}" if message.detail else "")
                    )
                bus.send(message, now)
            await asyncio.sleep(tick_wall_s)


def install_signal_handlers(companion: LiveCompanion) -> None:
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError):
            loop.add_signal_handler(sig, companion.stop)
