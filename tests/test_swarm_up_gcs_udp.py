"""A console on UDP 14550, as QGroundControl listens, sees the whole `swarm up` swarm on one link.

The test binds 127.0.0.1:14550 before the swarm starts, as a QGroundControl already running
would, and starts `swarm up -n 12 --speedup 5` with no push option: every system id must
arrive on that one socket. Then, over the same socket and the way QGroundControl answers a
UDP link (every frame to every address heard on it, a command sent again while unacked), it
asks aircraft 7 for AUTOPILOT_VERSION and sets aircraft 3's mode: the addressed aircraft, and
only it, answers.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from conftest import free_udp_port, stop_process
from consoles import UdpConsole, answers
from gcs_support import free_socket
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from swarm.up_plan import GCS_UDP, vehicle_ports

COUNT = 12
QGC_SYSTEM_ID = 255


@pytest.fixture
def qgc_socket() -> Iterator[socket.socket]:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind(GCS_UDP)
    except OSError:
        sock.close()
        pytest.fail(f"udp {GCS_UDP[0]}:{GCS_UDP[1]} is taken: a console is running on this machine")
    sock.settimeout(0.2)
    yield sock
    sock.close()


@pytest.fixture
def swarm(tmp_path: Path, qgc_socket: socket.socket) -> Iterator[subprocess.Popen[bytes]]:
    with free_socket() as sock:
        gcs_port = sock.getsockname()[1]
    env = {**os.environ, "SWARM_KEY": "swarm-up-gcs-udp-key-0123456789"}
    args = ["-n", str(COUNT), "--speedup", "5", "--gcs-port", str(gcs_port)]
    args += ["--bus-port", str(free_udp_port())]
    with (tmp_path / "up.out").open("wb") as out:
        up = subprocess.Popen(
            [sys.executable, "-m", "swarm", "up", *args, "--data-dir", str(tmp_path / "data")],
            stdout=out,
            stderr=subprocess.STDOUT,
            env=env,
        )
        try:
            yield up
        finally:
            stop_process(up)


def kinds_from(messages: list[mavlink2.MAVLink_message], system_id: int) -> set[str]:
    return {m.get_type() for m in messages if m.get_srcSystem() == system_id}


def log_tail(tmp_path: Path, aircraft_id: int) -> str:
    log = tmp_path / "data" / "logs" / f"vehicle-{aircraft_id}.log"
    return "\n".join(log.read_text().splitlines()[-10:]) if log.exists() else f"{log}: none"


@pytest.mark.slow
def test_a_console_on_udp_14550_sees_and_commands_every_aircraft(
    qgc_socket: socket.socket, swarm: subprocess.Popen[bytes], tmp_path: Path
) -> None:
    console = UdpConsole(qgc_socket)
    deadline = time.monotonic() + 60.0
    heard: set[int] = set()
    while heard != set(range(1, COUNT + 1)):
        assert swarm.poll() is None, f"swarm up exited with {swarm.returncode}"
        assert time.monotonic() < deadline, f"heartbeats within 60 s only from {sorted(heard)}"
        heard |= answers(console.receive(1.0), "HEARTBEAT")
    assert {sid: addr[1] for sid, addr in console.peers.items()} == {
        i: vehicle_ports(i)[1] for i in range(1, COUNT + 1)
    }, "each aircraft pushes from its own UDP port"

    request = mavlink2.MAVLink_command_long_message(
        7, 1, mavlink2.MAV_CMD_REQUEST_MESSAGE, 0, mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0
    )
    replies = console.command(request)
    assert answers(replies, "AUTOPILOT_VERSION") == {7}
    acks = [m for m in replies if m.get_type() == "COMMAND_ACK" and m.target_system == QGC_SYSTEM_ID]
    assert {(m.get_srcSystem(), m.command, m.result) for m in acks} == {
        (7, mavlink2.MAV_CMD_REQUEST_MESSAGE, mavlink2.MAV_RESULT_ACCEPTED)
    }

    custom_fbwa = 5
    set_mode = mavlink2.MAVLink_command_long_message(
        3,
        1,
        mavlink2.MAV_CMD_DO_SET_MODE,
        0,
        mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
        custom_fbwa,
        0,
        0,
        0,
        0,
        0,
    )
    replies = console.command(set_mode)
    acks = [m for m in replies if m.get_type() == "COMMAND_ACK" and m.target_system == QGC_SYSTEM_ID]
    assert {(m.get_srcSystem(), m.command, m.result) for m in acks} == {
        (3, mavlink2.MAV_CMD_DO_SET_MODE, mavlink2.MAV_RESULT_ACCEPTED)
    }, f"from aircraft 3: {sorted(kinds_from(replies, 3))}\n{log_tail(tmp_path, 3)}"
    said = {(m.get_srcSystem(), m.text) for m in replies if m.get_type() == "STATUSTEXT"}
    assert (3, "Mode FBWA") in said and not {s for s, text in said if text == "Mode FBWA"} - {3}
