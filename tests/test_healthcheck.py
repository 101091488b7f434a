"""`python -m swarm.healthcheck` against the real processes it checks, and when they are absent.

vehicle: a real `python -m vehicle` (its HEARTBEAT over TCP); companion: signed frames on a
loopback bus, with the right key, a wrong key and another sender; gcs: the real app served.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
from conftest import free_udp_port
from gcs_support import ServedApp
from mavlink_support import vehicle_process

from companion.net.messages import Beacon
from companion.net.udp import LOOPBACK_BROADCAST, UdpBusConfig
from companion.net.wire import encode
from gcs.app import create_app
from gcs.settings import GcsSettings
from swarm.healthcheck import companion_healthy, gcs_healthy, main, vehicle_healthy
from swarm.up_plan import vehicle_ports

KEY = b"healthcheck-test-key-0123456789"
VEHICLE_ID = 39  # TCP 6140: clear of the other live tests' vehicles


def test_a_running_vehicle_is_healthy_and_a_missing_one_is_not() -> None:
    assert vehicle_healthy(VEHICLE_ID, "127.0.0.1", 2.0) is not None  # nothing listens yet
    with vehicle_process(VEHICLE_ID, speedup=4.0):
        assert vehicle_healthy(VEHICLE_ID, "127.0.0.1", 5.0) is None
        done = subprocess.run(
            [sys.executable, "-m", "swarm.healthcheck", "vehicle", str(VEHICLE_ID)],
            capture_output=True,
            text=True,
            timeout=30,
        )
        assert (done.returncode, done.stdout.strip()) == (0, "vehicle: healthy")
    problem = vehicle_healthy(VEHICLE_ID, "127.0.0.1", 1.0)
    assert problem is not None and f"127.0.0.1:{vehicle_ports(VEHICLE_ID)[0]}" in problem


@pytest.fixture
def beacons() -> Iterator[tuple[int, list[tuple[int, bytes]]]]:
    """A sender of signed beacons on a loopback bus port; set `senders` to (id, key) pairs."""
    port = free_udp_port()
    senders: list[tuple[int, bytes]] = []
    stop = threading.Event()

    def send() -> None:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
            counter = 0
            while not stop.wait(0.1):
                for node, key in list(senders):
                    counter += 1
                    beacon = Beacon(node, 0.0, 0.0, 0.0, 300.0, 30.0, 0.0, 90.0, 0, 0)
                    frame = encode(beacon, key=key, sender_id=node, epoch=1, counter=counter, sent_s=0.0)
                    sock.sendto(frame, (LOOPBACK_BROADCAST, port))

    thread = threading.Thread(target=send, daemon=True)
    thread.start()
    try:
        yield port, senders
    finally:
        stop.set()
        thread.join(5)


def test_a_companion_is_healthy_only_when_its_own_signed_frames_are_heard(
    beacons: tuple[int, list[tuple[int, bytes]]], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    port, senders = beacons
    key_file = tmp_path / "key"
    key_file.write_text(KEY.decode() + "\n")
    bus = UdpBusConfig(port=port)
    assert companion_healthy(3, bus, key_file, 0.5) is not None  # silence
    senders[:] = [(4, KEY), (3, b"another-key-of-16-bytes-or-more")]
    problem = companion_healthy(3, bus, key_file, 0.8)
    assert problem is not None and "no verified frame from companion 3" in problem
    senders.append((3, KEY))
    assert companion_healthy(3, bus, key_file, 2.0) is None
    monkeypatch.delenv("SWARM_KEY", raising=False)
    problem = companion_healthy(3, bus, None, 0.5)
    assert problem is not None and "no swarm key" in problem


def test_the_ground_station_is_healthy_while_served(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with ServedApp(create_app(GcsSettings(data_dir=tmp_path), token="t")) as served:
        assert gcs_healthy(served.port, 5.0) is None
        assert main(["gcs", "--port", str(served.port)]) == 0
        port = served.port
    assert "gcs: healthy" in capsys.readouterr().out
    assert main(["--timeout", "1", "gcs", "--port", str(port)]) == 1
    assert "Connection refused" in capsys.readouterr().out


def test_the_check_imports_nothing_heavy() -> None:
    """Every container runs it every interval, 25 of them at 12 aircraft: a check that imports
    pydantic or the planner costs half a second of CPU each time."""
    heavy = "{'pydantic', 'numpy', 'scipy', 'jsbsim'}"
    probe = f"import sys, swarm.healthcheck; print(sorted({heavy} & set(sys.modules)))"
    done = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, timeout=60, check=True
    )
    assert done.stdout.strip() == "[]"
