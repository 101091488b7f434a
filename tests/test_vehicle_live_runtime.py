"""The live runtime on real loopback sockets, in-process, around the kinematic STAND-IN aircraft.

Checks the socket shell alone (TCP with several clients, UDP peers answered, --out pushed,
speedup pacing, clean stop); the real aircraft in a real `python -m vehicle` process is covered
by tests/test_vehicle_live_clients.py.
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
from collections.abc import AsyncIterator

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from tests.mavlink_support import KinematicAircraft
from vehicle.live import LiveConfig, LiveVehicle
from vehicle.mavlink import MavlinkEndpoint
from vehicle.ports import tcp_port, udp_port

M = mavlink2
VEHICLE_ID = 39  # 35..39 are this suite's; the companion live test uses 41..44


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _Peer:
    """A pymavlink decoder over whatever bytes arrive."""

    def __init__(self) -> None:
        self.mav = M.MAVLink(None, 255, 190)
        self.mav.robust_parsing = True
        self.encoder = M.MAVLink(None, 255, 190)

    def decode(self, data: bytes) -> list[M.MAVLink_message]:
        return [m for m in (self.mav.parse_buffer(data) or []) if not isinstance(m, M.MAVLink_bad_data)]

    def frame(self, msg: M.MAVLink_message) -> bytes:
        return bytes(msg.pack(self.encoder))


async def _read_until(reader: asyncio.StreamReader, peer: _Peer, name: str, timeout_s: float = 5.0):
    async with asyncio.timeout(timeout_s):
        while True:
            for msg in peer.decode(await reader.read(4096)):
                if msg.get_type() == name:
                    return msg


class _UdpSink(asyncio.DatagramProtocol):
    def __init__(self) -> None:
        self.queue: asyncio.Queue[bytes] = asyncio.Queue()

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        self.queue.put_nowait(data)


async def _udp_until(sink: _UdpSink, peer: _Peer, name: str, timeout_s: float = 5.0):
    async with asyncio.timeout(timeout_s):
        while True:
            for msg in peer.decode(await sink.queue.get()):
                if msg.get_type() == name:
                    return msg


@contextlib.asynccontextmanager
async def _live() -> AsyncIterator[tuple[KinematicAircraft, LiveVehicle, int]]:
    """A LiveVehicle serving the stand-in on real loopback ports, stopped cleanly on exit."""
    out_port = _free_udp_port()
    aircraft = KinematicAircraft()
    endpoint = MavlinkEndpoint(aircraft, VEHICLE_ID)
    config = LiveConfig(VEHICLE_ID, speedup=4.0, outs=[("127.0.0.1", out_port)], status_every_s=0)
    vehicle = LiveVehicle(aircraft, endpoint, config, log=lambda _: None)
    stop = asyncio.Event()
    task = asyncio.create_task(vehicle.run(stop))
    try:
        async with asyncio.timeout(5):
            while True:  # until the TCP port answers
                try:
                    _, probe = await asyncio.open_connection("127.0.0.1", tcp_port(VEHICLE_ID))
                    probe.close()
                    break
                except OSError:
                    await asyncio.sleep(0.02)
        yield aircraft, vehicle, out_port
    finally:
        stop.set()
        async with asyncio.timeout(5):
            await task


def test_live_serves_tcp_udp_and_out() -> None:
    async def main() -> None:
        async with _live() as live:
            await _scenario(live)

    asyncio.run(main())


async def _scenario(live: tuple[KinematicAircraft, LiveVehicle, int]) -> None:
    aircraft, vehicle, out_port = live
    loop = asyncio.get_running_loop()
    peers = [_Peer(), _Peer()]
    conns = [await asyncio.open_connection("127.0.0.1", tcp_port(VEHICLE_ID)) for _ in peers]
    for (reader, _), peer in zip(conns, peers, strict=True):
        hb = await _read_until(reader, peer, "HEARTBEAT")
        assert hb.get_srcSystem() == VEHICLE_ID and hb.type == M.MAV_TYPE_FIXED_WING
    # A command on one TCP client is acknowledged on that client.
    reader, writer = conns[0]
    writer.write(peers[0].frame(peers[0].encoder.set_mode_encode(VEHICLE_ID, 1, 15)))
    ack = await _read_until(reader, peers[0], "COMMAND_ACK")
    assert ack.command == M.MAVLINK_MSG_ID_SET_MODE and ack.result == M.MAV_RESULT_ACCEPTED
    # A UDP peer is answered once it has sent something.
    sink = _UdpSink()
    transport, _ = await loop.create_datagram_endpoint(lambda: sink, local_addr=("127.0.0.1", 0))
    udp_peer = _Peer()
    transport.sendto(
        udp_peer.frame(udp_peer.encoder.timesync_encode(0, 42)), ("127.0.0.1", udp_port(VEHICLE_ID))
    )
    sync = await _udp_until(sink, udp_peer, "TIMESYNC")
    assert sync.ts1 == 42
    transport.close()
    # --out receives telemetry without ever sending.
    out_sink = _UdpSink()
    out_transport, _ = await loop.create_datagram_endpoint(
        lambda: out_sink, local_addr=("127.0.0.1", out_port)
    )
    pos = await _udp_until(out_sink, _Peer(), "GLOBAL_POSITION_INT")
    assert pos.relative_alt == 300_000
    out_transport.close()
    # Simulated time runs at the speedup.
    t0_sim, t0_wall = aircraft.sim_time_s, vehicle.now_s()
    await asyncio.sleep(1.0)
    rate = (aircraft.sim_time_s - t0_sim) / (vehicle.now_s() - t0_wall)
    assert 3.0 < rate < 4.5
    for _, w in conns:
        w.close()


def test_the_simulation_sleeps_until_telemetry_is_due_within_its_bounds() -> None:
    """An idle vehicle does not wake 50 times a second, yet never steps more than 0.1 simulated s
    without looking at its sockets (a command waits at most that long to act)."""
    wall = [1000.0]
    for speedup, longest in ((1.0, 0.1), (2.0, 0.05), (10.0, 0.02)):
        aircraft = KinematicAircraft()
        endpoint = MavlinkEndpoint(aircraft, VEHICLE_ID)
        config = LiveConfig(VEHICLE_ID, speedup=speedup)
        vehicle = LiveVehicle(aircraft, endpoint, config, clock=lambda: wall[0])
        assert vehicle._tick_s() == longest  # no link: nothing is ever due
        endpoint.open_link("console")
        assert vehicle._tick_s() == 0.02  # a new link's telemetry is due at once
        endpoint.poll(vehicle.now_s())  # the default streams sent; the next slot is up to 0.2 s away
        due_in_s = endpoint.next_due_s() - vehicle.now_s()
        assert 0.0 < due_in_s <= 0.2
        assert vehicle._tick_s() == min(longest, max(0.02, due_in_s))
        ping = M.MAVLink(None, 255, 190).command_long_encode(VEHICLE_ID, 1, 520, 0, 1, 0, 0, 0, 0, 0, 0)
        endpoint.receive("console", bytes(ping.pack(M.MAVLink(None, 255, 190))), vehicle.now_s())
        assert vehicle._tick_s() == 0.02  # a reply waits: answered at the shortest tick
