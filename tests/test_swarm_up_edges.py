"""`swarm up -n 4` keeps flying its switch while its edges are attacked.

The ground station watches one more vehicle (`--gcs-watch 9:...`), a fake MAVLink TCP server
that feeds it garbage: random bytes, cut and corrupted frames, values no aircraft can have
(latitude 95 degrees, NaN attitude, infinite airspeed) and frames that claim to be aircraft 2
at latitude 0. At the same time 64 sockets flood aircraft 3's UDP port with garbage datagrams.
The switch is done, no ground-station task dies, aircraft 2 stays where it flies, the fake is
counted and shown as not in the swarm, and the flood gets not one datagram back.
"""

from __future__ import annotations

import math
import random
import socket
import threading
import time
from typing import Any

import httpx
import pytest
from gcs_support import free_socket
from pymavlink.dialects.v20 import ardupilotmega as mavlink2
from test_swarm_up import AUTH, command_done, run_swarm_up
from test_swarm_up_safety import aircraft, switch, wait_assembled, with_logs

from vehicle.ports import udp_port

M = mavlink2
WATCHED = 9  # the fake's aircraft id: above the swarm's 1..4
IMPERSONATED = 2  # the swarm aircraft whose id the fake also writes in its frames
FLOODED = 3  # the aircraft whose UDP port is flooded
FLOOD_SOURCES = 64
FAR_M = 20_000.0  # the swarm flies within this of its origin; latitude 0 is 5000 km away


def _garbage_burst(rng: random.Random, mav: M.MAVLink, liar: M.MAVLink) -> bytes:
    """One burst: random bytes, then hostile frames, some cut short or with a flipped bit."""
    own = [
        mav.global_position_int_encode(0, int(95e7), int(8e7), 300_000, 300_000, 0, 0, 0, 9000),
        mav.attitude_encode(0, math.nan, math.inf, -math.inf, 0.0, 0.0, 0.0),
        mav.vfr_hud_encode(math.inf, math.nan, 90, 50, 1e30, 0.0),
        mav.home_position_encode(int(91e7), 0, 0, 0.0, 0.0, 0.0, [1, 0, 0, 0], 0.0, 0.0, 0.0),
        mav.heartbeat_encode(rng.randrange(256), rng.randrange(256), 255, 2**32 - 1, 255),
    ]
    lies = [
        liar.global_position_int_encode(0, 0, 0, 100_000, 100_000, 0, 0, 0, 0),
        liar.heartbeat_encode(M.MAV_TYPE_FIXED_WING, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, M.MAV_STATE_ACTIVE),
    ]
    out = bytearray(rng.randbytes(rng.randrange(1, 512)))
    for message, sender in [*((m, mav) for m in own), *((m, liar) for m in lies)]:
        frame = bytearray(message.pack(sender))
        damage = rng.random()
        if damage < 0.2:
            frame = frame[: rng.randrange(1, len(frame))]
        elif damage < 0.4:
            frame[rng.randrange(len(frame))] ^= 1 << rng.randrange(8)
        out += frame
    return bytes(out)


class GarbageVehicle:
    """A MAVLink TCP 'vehicle' that answers every connection with garbage (seeded)."""

    def __init__(self, seed: int) -> None:
        self.rng = random.Random(seed)
        self.listener = free_socket()
        self.listener.listen()
        self.listener.settimeout(0.1)
        self.port = self.listener.getsockname()[1]
        self.stop = threading.Event()
        self.bursts = 0
        self.thread = threading.Thread(target=self._serve, daemon=True)

    def __enter__(self) -> GarbageVehicle:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        self.thread.join(5)
        self.listener.close()

    def _serve(self) -> None:
        mav, liar = M.MAVLink(None, WATCHED, 1), M.MAVLink(None, IMPERSONATED, 1)
        while not self.stop.is_set():
            try:
                conn, _ = self.listener.accept()
            except (TimeoutError, OSError):
                continue
            with conn:
                conn.settimeout(0.02)
                while not self.stop.is_set():
                    try:
                        conn.sendall(_garbage_burst(self.rng, mav, liar))
                        self.bursts += 1
                        conn.recv(65536)  # what the ground station asks is ignored
                    except TimeoutError:
                        continue
                    except OSError:
                        break


class UdpFlood:
    """FLOOD_SOURCES sockets sending garbage datagrams to one port, counting what comes back."""

    def __init__(self, port: int, seed: int) -> None:
        self.rng = random.Random(seed)
        self.target = ("127.0.0.1", port)
        self.socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(FLOOD_SOURCES)]
        for sock in self.socks:
            sock.bind(("127.0.0.1", 0))
            sock.setblocking(False)
        self.sent = self.back = 0
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> UdpFlood:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        self.thread.join(5)
        self._drain()
        for sock in self.socks:
            sock.close()

    def _drain(self) -> None:
        for sock in self.socks:
            while True:
                try:
                    sock.recv(65536)
                except BlockingIOError:
                    break
                self.back += 1

    def _run(self) -> None:
        while not self.stop.is_set():
            for sock in self.socks:
                try:
                    sock.sendto(self.rng.randbytes(self.rng.randrange(1, 300)), self.target)
                    self.sent += 1
                except OSError:
                    pass
            self._drain()
            time.sleep(0.05)  # about 1300 datagrams a second


@pytest.mark.slow
def test_a_switch_is_flown_while_a_fake_link_feeds_garbage_and_a_udp_port_is_flooded(tmp_path: Any) -> None:
    with GarbageVehicle(seed=21) as fake:
        swarm = run_swarm_up(tmp_path, "--gcs-watch", f"{WATCHED}:127.0.0.1:{fake.port}")
        try:
            with_logs(next(swarm), lambda ctx, up: attacked(ctx, up, fake))
        finally:
            swarm.close()


def attacked(ctx: dict[str, Any], up: Any, fake: GarbageVehicle) -> None:
    with httpx.Client(base_url=ctx["url"], headers=AUTH, timeout=10) as client:
        wait_assembled(client, up)
        with UdpFlood(udp_port(FLOODED), seed=22) as flood:
            posted = switch(client, "column")
            record = None
            deadline = time.monotonic() + 120
            while record is None:
                assert up.poll() is None and time.monotonic() < deadline, "the column under attack"
                record = command_done(client, posted["id"])
                time.sleep(0.5)
        print(f"flood: {flood.sent} datagrams sent, {flood.back} back; fake: {fake.bursts} bursts")
        assert flood.sent > 1000 and flood.back == 0
        assert fake.bursts > 100

        health = client.get("/healthz").json()
        assert health["task_restarts"] == {}, health
        rows = {i: aircraft(client, i) for i in (1, 2, 3, 4, WATCHED)}
        for ident in (1, 2, 3, 4):
            row = rows[ident]
            assert row["member"] and row["link"]["healthy"], row
            assert math.hypot(row["x_m"], row["y_m"]) < FAR_M, row  # not moved by the impersonator
        fake_row = rows[WATCHED]
        assert not fake_row["member"] and fake_row["link"]["connects"] >= 1, fake_row
        assert fake_row["lat"] is None or -90.0 <= fake_row["lat"] <= 90.0, fake_row
        counted = fake_row["link"]
        assert min(counted[k] for k in ("bad_values", "foreign_messages", "bad_frames")) > 0, counted
