"""`python -m vehicle --signing-key-file F --signing required` live on loopback, with real clients:
pymavlink (its own signing, `mavfile.setup_signing`) and MAVProxy given `signing key PASSPHRASE`;
unusable key files are one line and exit 2. Ids 211..215 are this suite's."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from tests.consoles import mavproxy, never_prints
from tests.mavlink_support import ROOT, vehicle_process
from vehicle.mavlink.signing import key_from_passphrase
from vehicle.params import PARAM_SPECS

M = mavlink2
PASSPHRASE = "live-signing-test-passphrase"


@pytest.fixture
def key_file(tmp_path: Path) -> Path:
    path = tmp_path / "mavlink.key"
    path.write_text(PASSPHRASE + "\n")
    return path


def _console(url: str, system_id: int, key: bytes | None) -> mavutil.mavfile:
    """pymavlink; signing set up after the first heartbeat (its switch to MAVLink 2 on that
    heartbeat replaces the state setup_signing writes)."""
    conn = mavutil.mavlink_connection(url, source_system=system_id, source_component=190)
    assert conn.wait_heartbeat(timeout=15) is not None, "telemetry reaches every console"
    if key is not None:
        conn.setup_signing(key, sign_outgoing=True)
    return conn


def _mode(conn: mavutil.mavfile, watcher: mavutil.mavfile, vid: int, mode: int) -> tuple[int | None, int]:
    """(COMMAND_ACK result or None, custom_mode `watcher` sees two heartbeats later) after
    `conn` sends DO_SET_MODE."""
    while watcher.recv_match(type="HEARTBEAT", blocking=False) is not None:
        pass  # heartbeats buffered from before the command
    conn.mav.command_long_send(vid, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, mode, 0, 0, 0, 0, 0)
    ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=4)
    hb = None
    for _ in range(2):
        hb = watcher.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
    assert hb is not None
    return (None if ack is None else ack.result), hb.custom_mode


def _param(conn: mavutil.mavfile, vid: int, name: str) -> float | None:
    conn.mav.param_request_read_send(vid, 1, name.encode(), -1)
    msg = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=4)
    return None if msg is None else float(msg.param_value)


@pytest.mark.parametrize(("content", "needle"), [(None, "does not exist"), ("\n", "is empty")])
def test_unusable_key_file_is_one_line_exit_2(tmp_path: Path, content: str | None, needle: str) -> None:
    path = tmp_path / "key"
    if content is not None:
        path.write_text(content)
    done = subprocess.run(
        [sys.executable, "-m", "vehicle", "--id", "211", "--signing-key-file", str(path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2 and "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert (
        len(lines) == 1
        and lines[0].startswith("python -m vehicle: error: --signing-key-file")
        and needle in lines[0]
    )


def test_signing_required_serves_signed_clients_only(key_file: Path) -> None:
    vid = 213
    with vehicle_process(vid, "--signing-key-file", str(key_file), "--signing", "required") as vp:
        signed = _console(vp.tcp, 255, key_from_passphrase(PASSPHRASE))
        plain = _console(vp.tcp, 254, None)
        wrong = _console(vp.tcp, 253, key_from_passphrase("not-the-passphrase"))
        try:
            assert _mode(plain, plain, vid, 11) == (None, 15)  # RTL unsigned: no ack, still GUIDED
            assert _mode(wrong, plain, vid, 11) == (None, 15)  # wrong key: the same
            assert wrong.recv_match(type="HEARTBEAT", blocking=True, timeout=3) is None  # ours fail its key
            signed.mav.setup_signing_send(vid, 1, list(key_from_passphrase("taken-over")), 1 << 40)
            assert _mode(signed, plain, vid, 12) == (M.MAV_RESULT_ACCEPTED, 12)  # the key did not change
            assert _param(plain, vid, "WP_RADIUS") is None and _param(signed, vid, "WP_RADIUS") is not None
        finally:
            for conn in (signed, plain, wrong):
                conn.close()
    assert vp.returncode == 0 and "Traceback" not in vp.stderr


def test_mavproxy_with_signing_key_changes_mode_and_sets_parameters(tmp_path: Path, key_file: Path) -> None:
    vid = 215
    with vehicle_process(vid, "--signing-key-file", str(key_file), speedup=4.0) as vp:
        console = mavproxy(vp.tcp, tmp_path, "log,mode,param,cmdlong,misc,signing")
        try:
            console.expect(rf"online system {vid}")
            console.expect(r"Mode GUIDED")
            console.send("mode RTL")  # no key yet: the vehicle must not obey
            never_prints(console, r"Mode RTL|DO_SET_MODE", 4.0)
            console.send(f"signing key {PASSPHRASE}")
            console.expect(r"Setup signing key")
            console.expect(rf"Received {len(PARAM_SPECS)} parameters", 60.0)  # its list, fetched signed
            console.send("mode LOITER")
            console.expect(r"DO_SET_MODE: ACCEPTED")
            console.expect(r"Mode LOITER")
            console.send("param fetch WP_RADIUS")
            default = next(spec.default for spec in PARAM_SPECS if spec.name == "WP_RADIUS")
            console.expect(rf"WP_RADIUS = {float(default):.7f}")
            # MAVProxy prints nothing on a set and sends it from its idle loop, maybe after a fetch
            # typed later: fetch until the new value comes back
            console.send(f"param set WP_RADIUS {default + 17:g}")
            deadline = time.monotonic() + 15.0
            while not console.printed(rf"WP_RADIUS = {float(default + 17):.7f}", 1.0):
                assert time.monotonic() < deadline, f"WP_RADIUS never changed; saw: {console.seen[-10:]}"
                console.send("param fetch WP_RADIUS")
        finally:
            console.close()
    assert vp.returncode == 0 and "Traceback" not in vp.stderr
