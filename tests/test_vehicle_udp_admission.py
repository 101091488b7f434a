"""Who the vehicle's UDP port serves: a link opens only for a valid MAVLink frame (with signing
required, a correctly signed one), and at most MAX_UDP_PEERS peers are served at once.

Garbage from 200 sources gets nothing back: before, each such source was served telemetry for
a minute (200 sockets, one datagram each: 26,800 datagrams back in 5 s)."""

from __future__ import annotations

import asyncio
import os
import socket

from pymavlink.dialects.v20 import ardupilotmega as mavlink2
from test_vehicle_live_runtime import VEHICLE_ID, _live

from tests.mavlink_support import KinematicAircraft
from vehicle.live import MAX_UDP_PEERS
from vehicle.mavlink import MavlinkEndpoint
from vehicle.mavlink.signing import LinkSigning, SigningMode, key_from_passphrase, ticks
from vehicle.ports import udp_port

M = mavlink2
KEY = key_from_passphrase("udp-admission-passphrase")
UNIX_S = 1_767_225_600.0


def _heartbeat(key: bytes | None = None, system_id: int = 255) -> bytes:
    mav = M.MAVLink(None, system_id, 190)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.timestamp = ticks(UNIX_S)
        mav.signing.sign_outgoing = True
    return bytes(mav.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(mav))


def _garbage(k: int) -> bytes:
    """Random bytes, a MAVLink 2 start marker with junk, or a real frame with its CRC broken."""
    junk = os.urandom(20 + k % 200)
    if k % 3 == 1:
        return b"\xfd" + junk
    frame = bytearray(_heartbeat())
    frame[-1] ^= 0xFF
    return bytes(frame) if k % 3 == 2 else junk


def test_a_link_opens_only_for_a_valid_frame() -> None:
    endpoint = MavlinkEndpoint(KinematicAircraft(), 7)
    for k in range(300):
        assert not endpoint.receive(("udp", "10.0.0.1", 1000 + k), _garbage(k), 0.0, admit_only_valid=True)
    assert endpoint.links == () and endpoint.stats.links_refused == 300
    assert endpoint.poll(0.0) == ()  # nobody to send to
    assert endpoint.receive(("udp", "10.0.0.2", 5), _heartbeat(), 0.0, admit_only_valid=True)
    assert endpoint.links == (("udp", "10.0.0.2", 5),)


def test_with_signing_required_an_unsigned_or_wrongly_signed_peer_gets_no_link() -> None:
    endpoint = MavlinkEndpoint(KinematicAircraft(), 7, signing=LinkSigning(KEY, SigningMode.REQUIRED, UNIX_S))
    other = key_from_passphrase("not-the-key")
    for k, frame in enumerate([_heartbeat(), _heartbeat(other)] * 20):
        assert not endpoint.receive(("udp", "10.0.0.1", k), frame, 0.0, admit_only_valid=True)
    assert endpoint.links == () and endpoint.stats.links_refused == 40
    assert endpoint.receive(("udp", "10.0.0.3", 9), _heartbeat(KEY), 0.0, admit_only_valid=True)
    assert endpoint.links == (("udp", "10.0.0.3", 9),)


def test_the_live_port_answers_no_garbage_and_serves_at_most_max_peers() -> None:
    async def main() -> None:
        async with _live() as (_, vehicle, out_port):
            target = ("127.0.0.1", udp_port(VEHICLE_ID))
            socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(200)]
            try:
                for k, s in enumerate(socks):
                    s.bind(("127.0.0.1", 0))
                    s.setblocking(False)
                    s.sendto(_garbage(k), target)
                await asyncio.sleep(1.5)  # telemetry goes out several times a second to every link
                back = 0
                for s in socks:
                    while True:
                        try:
                            s.recv(65536)
                            back += 1
                        except BlockingIOError:
                            break
                assert back == 0
                assert vehicle._endpoint.links == (("udp", "127.0.0.1", out_port),)
                assert vehicle._endpoint.stats.links_refused == 200
                for s in socks[: MAX_UDP_PEERS + 10]:  # valid consoles beyond the bound
                    s.sendto(_heartbeat(), target)
                await asyncio.sleep(0.5)
                udp_links = [link for link in vehicle._endpoint.links if link[2] != out_port]
                assert len(udp_links) == MAX_UDP_PEERS
                newest = {("udp", *s.getsockname()) for s in socks[10 : MAX_UDP_PEERS + 10]}
                assert set(udp_links) == newest  # the least recently heard went
            finally:
                for s in socks:
                    s.close()

    asyncio.run(main())
