"""The live vehicle runtime: one aircraft and its MAVLink endpoint on real sockets and the wall clock.

Simulated time runs at `speedup` times the wall clock; the aircraft is stepped toward it in small
chunks so socket traffic is served between them. MAVLink 2 is served on TCP (any number of
clients, each its own link) and UDP (each peer address that has sent to us is a link and gets
replies and telemetry), and pushed to any `--out` UDP addresses. The endpoint is given the wall
clock (seconds since start), so stream rates and protocol timeouts are in real seconds whatever the
speedup; message timestamps carry simulated time. With MAVLink signing the runtime also keeps
the endpoint's signing clock on the wall clock's Unix time (the pure endpoint reads no clock).
"""

from __future__ import annotations

import asyncio
import contextlib
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from vehicle.mavlink import MavlinkEndpoint
from vehicle.model import AircraftControl
from vehicle.ports import tcp_port, udp_port

# Wall seconds between simulation ticks: until the next telemetry is due, but at least
# MIN_TICK_S and at most MAX_TICK_SIM_S simulated (MAX_TICK_S wall): commands that arrive meanwhile
# act at the next tick, so a tick longer in simulated time would delay the companion's guidance.
# A wake-up costs about 0.1 ms of CPU here: at 1x a fixed 50 Hz tick was half a vehicle's CPU.
MIN_TICK_S = 0.02
MAX_TICK_S = 0.1
MAX_TICK_SIM_S = 0.1
CHUNK_S = 0.1  # most simulated seconds stepped before yielding to the sockets
MAX_LAG_S = 2.0  # simulated seconds of backlog before the clock is rebased instead of catching up
UDP_PEER_IDLE_S = 60.0  # forget a UDP peer that has sent nothing for this long
# UDP peers served at once (consoles, ground stations); a new one beyond it replaces the one
# heard least recently, so a flood of sources cannot grow the vehicle's memory or its output
MAX_UDP_PEERS = 16
TCP_MAX_BUFFER_B = 1 << 20  # a TCP client this far behind is disconnected


@dataclass(slots=True)
class LiveConfig:
    vehicle_id: int
    speedup: float = 1.0
    bind: str = "127.0.0.1"
    outs: list[tuple[str, int]] = field(default_factory=list)
    status_every_s: float = 10.0  # wall seconds between progress lines, 0 = none


class LiveAircraft(AircraftControl, Protocol):
    """What the runtime needs beyond AircraftControl: the aircraft's simulated clock."""

    @property
    def sim_time_s(self) -> float: ...


class LiveVehicle:
    """Serves one endpoint on sockets and paces the aircraft on the (scaled) wall clock."""

    def __init__(
        self,
        aircraft: LiveAircraft,
        endpoint: MavlinkEndpoint,
        config: LiveConfig,
        *,
        clock: Callable[[], float] = time.monotonic,
        unix_clock: Callable[[], float] = time.time,
        log: Callable[[str], None] = lambda text: print(text, flush=True),
    ) -> None:
        self._aircraft = aircraft
        self._endpoint = endpoint
        self._config = config
        self._clock = clock
        self._unix_clock = unix_clock
        self._log = log
        self._wall0 = clock()
        self._tcp: dict[object, asyncio.StreamWriter] = {}
        self._udp: asyncio.DatagramTransport | None = None
        self._udp_seen: dict[tuple[str, int], float] = {}  # peer -> wall time last heard
        self._udp_fixed: set[tuple[str, int]] = set()  # --out peers, never forgotten
        self._flush_pending = False
        self.lag_rebases = 0

    def now_s(self) -> float:
        """Wall seconds since start: the endpoint's clock."""
        return self._clock() - self._wall0

    def _endpoint_now_s(self) -> float:
        """now_s(), with the signing clock (if any) brought up to the Unix time first."""
        signing = self._endpoint.signing
        if signing is not None:
            signing.advance(self._unix_clock())
        return self.now_s()

    async def run(self, stop: asyncio.Event) -> None:
        """Serve until `stop` is set. Raises OSError if a port cannot be bound."""
        cfg = self._config
        loop = asyncio.get_running_loop()
        server = await asyncio.start_server(self._serve_tcp, cfg.bind, tcp_port(cfg.vehicle_id))
        try:
            transport, _ = await loop.create_datagram_endpoint(
                lambda: _UdpProtocol(self), local_addr=(cfg.bind, udp_port(cfg.vehicle_id))
            )
        except OSError:
            server.close()
            raise
        self._udp = transport
        for host, port in cfg.outs:
            self._endpoint.open_link(("udp", host, port))
            self._udp_fixed.add((host, port))
        self._log(
            f"vehicle {cfg.vehicle_id}: MAVLink 2 on tcp:{cfg.bind}:{tcp_port(cfg.vehicle_id)} "
            f"udp:{cfg.bind}:{udp_port(cfg.vehicle_id)}"
            + "".join(f" out:{h}:{p}" for h, p in cfg.outs)
            + f", speedup {cfg.speedup:g}"
            + (
                ""
                if self._endpoint.signing is None
                else f", signing {self._endpoint.signing.verifier.mode.value}"
            )
        )
        try:
            async with asyncio.TaskGroup() as tasks:
                tasks.create_task(self._simulate(stop))
                if cfg.status_every_s > 0:
                    tasks.create_task(self._report(stop))
        finally:
            server.close()
            for writer in list(self._tcp.values()):
                writer.close()
            transport.close()
            with contextlib.suppress(Exception):
                async with asyncio.timeout(1.0):
                    await server.wait_closed()

    # simulation ---------------------------------------------------------------------------------
    async def _simulate(self, stop: asyncio.Event) -> None:
        aircraft = self._aircraft
        speedup = self._config.speedup
        wall_start = self.now_s()
        sim_start = aircraft.sim_time_s
        while not stop.is_set():
            target = sim_start + (self.now_s() - wall_start) * speedup
            sim = aircraft.sim_time_s
            if target - sim > MAX_LAG_S:  # cannot keep up: drop the backlog rather than spiral
                self.lag_rebases += 1
                wall_start, sim_start = self.now_s(), sim
                target = sim
            while sim < target and not stop.is_set():
                sim = min(target, sim + CHUNK_S)
                aircraft.step(sim)
                self.flush()
                await asyncio.sleep(0)
            self.flush()
            self._expire_udp_peers()
            await asyncio.sleep(self._tick_s())

    def _tick_s(self) -> float:
        """Wall seconds to the next telemetry slot (or a reply or transfer waiting), bounded."""
        longest = max(MIN_TICK_S, min(MAX_TICK_S, MAX_TICK_SIM_S / self._config.speedup))
        return min(longest, max(MIN_TICK_S, self._endpoint.next_due_s() - self.now_s()))

    async def _report(self, stop: asyncio.Event) -> None:
        every = self._config.status_every_s
        last_sim, last_wall = self._aircraft.sim_time_s, self.now_s()
        while not stop.is_set():
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(every):
                    await stop.wait()
            sim, wall = self._aircraft.sim_time_s, self.now_s()
            rate = (sim - last_sim) / max(wall - last_wall, 1e-9)
            last_sim, last_wall = sim, wall
            s = self._aircraft.state()
            state = f"{s.mode.name} {'armed' if s.armed else 'disarmed'} alt={s.alt_rel_m:.0f}m"
            signing = self._endpoint.signing
            counts = (
                ""
                if signing is None
                else f" signing {signing.verifier.mode.value}: {signing.stats.summary()}"
            )
            stats = self._endpoint.stats
            errors = (
                ""
                if not stats.handler_errors
                else f" handler errors {stats.handler_errors} (last {stats.last_handler_error})"
            )
            refused = f" udp refused {stats.links_refused}" if stats.links_refused else ""
            self._log(
                f"vehicle {self._config.vehicle_id}: t={sim:.1f}s ({rate:.1f}x) {state} "
                f"links={len(self._endpoint.links)}{refused}{counts}{errors}"
            )

    # I/O ----------------------------------------------------------------------------------------
    def flush(self) -> None:
        """Send whatever the endpoint has for its links now."""
        self._flush_pending = False
        tcp, udp = self._tcp, self._udp
        for link_id, data in self._endpoint.poll(self._endpoint_now_s()):
            writer = tcp.get(link_id)
            if writer is not None:
                if writer.transport.is_closing():
                    continue  # the client went away; its reader ends the link (writing would only warn)
                if writer.transport.get_write_buffer_size() > TCP_MAX_BUFFER_B:
                    writer.close()  # a client that does not read is dropped, not buffered forever
                    continue
                writer.write(data)
            elif udp is not None and isinstance(link_id, tuple) and link_id[0] == "udp":
                udp.sendto(data, (link_id[1], link_id[2]))

    def _flush_soon(self) -> None:
        """Answer received messages promptly (coalesced to one poll per loop turn)."""
        if not self._flush_pending:
            self._flush_pending = True
            asyncio.get_running_loop().call_soon(self.flush)

    def on_udp(self, data: bytes, addr: tuple[str, int]) -> None:
        """A datagram: a peer not yet served gets a link only for a valid (with signing
        required, signed) MAVLink frame; the peer table holds at most MAX_UDP_PEERS."""
        peer = (addr[0], addr[1])
        now = self._endpoint_now_s()
        if not self._endpoint.receive(("udp", *peer), data, now, admit_only_valid=True):
            return  # garbage from a stranger: no link, no answer (counted as links_refused)
        if peer not in self._udp_fixed:
            self._udp_seen.pop(peer, None)
            self._udp_seen[peer] = now  # insertion order = least recently heard first
            if len(self._udp_seen) > MAX_UDP_PEERS:
                oldest = next(iter(self._udp_seen))
                del self._udp_seen[oldest]
                self._endpoint.close_link(("udp", *oldest))
        self._flush_soon()

    def _expire_udp_peers(self) -> None:
        now = self.now_s()
        for peer, seen in list(self._udp_seen.items()):
            if now - seen > UDP_PEER_IDLE_S:
                del self._udp_seen[peer]
                self._endpoint.close_link(("udp", *peer))

    async def _serve_tcp(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        peer = writer.get_extra_info("peername")
        link_id = ("tcp", *peer[:2]) if isinstance(peer, tuple) else ("tcp", id(writer))
        self._tcp[link_id] = writer
        self._endpoint.open_link(link_id)
        try:
            while data := await reader.read(4096):
                self._endpoint.receive(link_id, data, self._endpoint_now_s())
                self._flush_soon()
        except (ConnectionError, OSError):
            pass
        finally:
            self._tcp.pop(link_id, None)
            self._endpoint.close_link(link_id)
            writer.close()


class _UdpProtocol(asyncio.DatagramProtocol):
    def __init__(self, vehicle: LiveVehicle) -> None:
        self._vehicle = vehicle

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        self._vehicle.on_udp(data, addr)

    def error_received(self, exc: Exception) -> None:
        pass  # ICMP port unreachable from a peer that went away: keep serving the others


def install_signal_handlers(stop: asyncio.Event) -> None:
    """SIGINT / SIGTERM set `stop` so the runtime closes its sockets and returns."""
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(sig, stop.set)
