"""`swarm up -n 1 --mavlink-signing` live: the key file is written 0600 and its path (never the
passphrase) printed; the ground station gets signed telemetry (it has the aircraft's fix, which
it only takes from frames that verify), the companion's signed uplink is served, a console with
the passphrase commands the vehicle and one without cannot; stopping removes the key file."""

from __future__ import annotations

import json
import signal
import stat
import subprocess
import sys
from pathlib import Path

from conftest import free_udp_port
from gcs_support import free_socket, wait_until
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from vehicle.mavlink.signing import key_from_passphrase

M = mavlink2


def _connection(key: bytes | None) -> mavutil.mavfile:
    """A pymavlink console; signing is set up after the first heartbeat, because pymavlink's
    switch to MAVLink 2 on that heartbeat replaces the state `setup_signing` writes to."""
    conn = mavutil.mavlink_connection("tcp:127.0.0.1:5760", source_system=250, source_component=190)
    assert conn.wait_heartbeat(timeout=10) is not None  # telemetry reaches any console (read only)
    if key is not None:
        conn.setup_signing(key, sign_outgoing=True)
    return conn


def _armed(conn: mavutil.mavfile) -> bool:
    hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=2)
    return hb is not None and bool(hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)


def _param_answer(conn: mavutil.mavfile, name: str, value: float | None) -> float | None:
    """PARAM_SET (or PARAM_REQUEST_READ when `value` is None) of `name`; the PARAM_VALUE answer."""
    if value is None:
        conn.mav.param_request_read_send(1, 1, name.encode(), -1)
    else:
        conn.mav.param_set_send(1, 1, name.encode(), value, M.MAV_PARAM_TYPE_REAL32)
    msg = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=4)
    return None if msg is None else float(msg.param_value)


def test_swarm_up_with_mavlink_signing(tmp_path: Path) -> None:
    data = tmp_path / "data"
    with free_socket() as sock:
        gcs_port = str(sock.getsockname()[1])
    argv = [
        sys.executable,
        "-m",
        "swarm",
        "up",
        "-n",
        "1",
        "--insecure",
        "--mavlink-signing",
        "--speedup",
        "4",
    ]
    argv += ["--data-dir", str(data), "--gcs-port", gcs_port, "--bus-port", str(free_udp_port())]
    out = tmp_path / "stdout"
    with out.open("wb") as out_file:
        up = subprocess.Popen(argv, stdout=out_file, stderr=subprocess.STDOUT)
    try:
        started = data / "swarm.json"
        wait_until(lambda: started.exists() or up.poll() is not None, 90, "the swarm started")
        assert up.poll() is None, out.read_text()
        key_file = data / "mavlink-signing.key"
        assert json.loads(started.read_text())["mavlink_signing_key_file"] == str(key_file)
        assert stat.S_IMODE(key_file.stat().st_mode) == 0o600
        passphrase = key_file.read_text().strip()
        printed = out.read_text()
        assert f"passphrase in {key_file}" in printed and passphrase not in printed
        signed, plain = _connection(key_from_passphrase(passphrase)), _connection(None)
        try:
            wait_until(lambda: _armed(plain), 60, "the companion's signed commands to arm the vehicle")
            assert _param_answer(plain, "WP_RADIUS", 77.0) is None  # unsigned: not served
            assert _param_answer(plain, "WP_RADIUS", None) is None
            assert _param_answer(signed, "WP_RADIUS", None) not in (None, 77.0)
            assert _param_answer(signed, "WP_RADIUS", 66.0) == 66.0
        finally:
            signed.close()
            plain.close()
        up.send_signal(signal.SIGTERM)
        assert up.wait(timeout=60) == 0
        assert not key_file.exists() and not started.exists()
        logs = data / "logs"
        for name in ("vehicle-1", "companion-1", "gcs"):
            assert "Traceback" not in (logs / f"{name}.log").read_text()
        assert passphrase not in "".join(p.read_text() for p in logs.iterdir())
    finally:
        if up.poll() is None:
            up.kill()
            up.wait()
