"""Real clients against a real `python -m vehicle` (JSBSim aircraft) on loopback ports.

pymavlink fetches and sets parameters (persisted across a restart) and changes mode with several
clients attached at once (two TCP, one UDP); MAVSDK (4.x asyncio API) discovers the aircraft,
reads position, mode and arming, uploads a MissionRaw mission, starts it, sees items reached, then
sends it to a point in GUIDED (DO_REPOSITION) and home (RTL); MAVProxy connects headless, uploads
and lists a mission and changes mode, and loads the parameters over MAVLink FTP. Ids 35..39 and 201
are this suite's (the companion's live test uses 41..44, the gcs's picks free ids from 100 up).
"""

from __future__ import annotations

import asyncio
import json
import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from tests.consoles import mavproxy
from tests.mavlink_support import ROOT, tcp_port, udp_port, vehicle_process
from vehicle.params import PARAM_SPECS

M = mavlink2
HOME = (47.0, 8.0)


def _connect(url: str, system_id: int) -> mavutil.mavfile:
    return mavutil.mavlink_connection(
        url, source_system=system_id, source_component=190, dialect="ardupilotmega"
    )


def _param(conn: mavutil.mavfile, name: str, timeout_s: float = 10.0) -> float:
    conn.mav.param_request_read_send(conn.target_system, 1, name.encode(), -1)
    while True:
        msg = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=timeout_s)
        assert msg is not None, f"no PARAM_VALUE for {name}"
        if msg.param_id == name:
            return float(msg.param_value)


def _set_param(conn: mavutil.mavfile, name: str, value: float) -> float:
    conn.mav.param_set_send(conn.target_system, 1, name.encode(), value, M.MAV_PARAM_TYPE_REAL32)
    while True:
        msg = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=10)
        assert msg is not None, f"no PARAM_VALUE after setting {name}"
        if msg.param_id == name:
            return float(msg.param_value)


def test_pymavlink_params_mode_several_clients(tmp_path: Path) -> None:
    vid = 35
    params_file = tmp_path / "aircraft-35.params.json"
    with vehicle_process(vid, "--params-file", str(params_file)) as vp:
        a, b = _connect(vp.tcp, 255), _connect(vp.tcp, 254)
        u = _connect(f"udpout:127.0.0.1:{udp_port(vid)}", 253)
        try:
            u.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            for conn in (a, b, u):
                hb = conn.wait_heartbeat(timeout=15)
                assert hb is not None and hb.get_srcSystem() == vid and hb.get_srcComponent() == 1
                assert (hb.type, hb.autopilot) == (M.MAV_TYPE_FIXED_WING, M.MAV_AUTOPILOT_ARDUPILOTMEGA)
            a.write(os.urandom(700))  # garbage on both transports first: must change nothing
            u.write(os.urandom(300))
            a.mav.param_request_list_send(vid, 1)
            values: dict[str, float] = {}
            while len(values) < len(PARAM_SPECS):
                msg = a.recv_match(type="PARAM_VALUE", blocking=True, timeout=10)
                assert msg is not None, f"param list stalled after {len(values)}"
                assert msg.param_count == len(PARAM_SPECS)
                values[msg.param_id] = msg.param_value
            assert values == pytest.approx(
                {s.name: float(s.default) for s in PARAM_SPECS}, rel=1e-6
            )  # float32
            assert _set_param(a, "WP_RADIUS", 45.0) == 45.0
            assert _set_param(a, "WP_RADIUS", 99999.0) == 45.0  # out of range: refused, value unchanged
            assert _param(u, "WP_RADIUS") == 45.0  # over UDP too
            a.set_mode(a.mode_mapping()["LOITER"])
            ack = a.recv_match(type="COMMAND_ACK", blocking=True, timeout=10)
            assert ack is not None and ack.result == M.MAV_RESULT_ACCEPTED
            for conn in (b, u):  # every client sees the new mode
                for _ in range(30):
                    hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
                    if hb is not None and hb.custom_mode == 12:
                        break
                assert conn.flightmode == "LOITER"
        finally:
            for conn in (a, b, u):
                conn.close()
    assert vp.returncode == 0 and "Traceback" not in vp.stderr, "SIGTERM must stop the vehicle cleanly"
    assert json.loads(params_file.read_text())  # the change was persisted
    with vehicle_process(vid, "--params-file", str(params_file)) as vp:
        conn = _connect(vp.tcp, 255)
        try:
            assert conn.wait_heartbeat(timeout=15) is not None
            assert _param(conn, "WP_RADIUS") == 45.0
        finally:
            conn.close()


def test_port_in_use_one_line_error_and_sigint_stops() -> None:
    with vehicle_process(36, stop_signal=signal.SIGINT) as vp:
        done = subprocess.run(
            [sys.executable, "-m", "vehicle", "--id", "36", "--airborne-alt", "300"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
        )
    assert vp.returncode == 0 and "Traceback" not in vp.stderr, "SIGINT must stop the vehicle cleanly"
    assert done.returncode == 1
    assert "Traceback" not in done.stderr
    assert done.stderr.strip().splitlines()[-1].startswith("python -m vehicle: error: port in use")


def _mission_items(raw_item: type) -> list:
    lat, lon = HOME
    points = [(lat, lon), (lat, lon + 0.008), (lat + 0.005, lon + 0.008)]
    items = []
    for seq, (p_lat, p_lon) in enumerate(points):
        frame = M.MAV_FRAME_GLOBAL if seq == 0 else M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        alt = 0.0 if seq == 0 else 300.0
        x, y = round(p_lat * 1e7), round(p_lon * 1e7)
        current = 1 if seq == 1 else 0  # MAVSDK wants exactly one item marked current
        items.append(
            raw_item(seq, frame, M.MAV_CMD_NAV_WAYPOINT, current, 1, 0.0, 0.0, 0.0, 0.0, x, y, alt, 0)
        )
    return items


def _guided_towards(conn: mavutil.mavfile, target: tuple[float, float]) -> tuple[float, float]:
    """Wait for GUIDED in the heartbeat; then (NAV_CONTROLLER_OUTPUT.wp_dist, true distance), m."""
    for _ in range(200):
        hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
        assert hb is not None
        if hb.custom_mode == 15:
            break
    assert conn.flightmode == "GUIDED"
    pos = conn.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=10)
    nav = conn.recv_match(type="NAV_CONTROLLER_OUTPUT", blocking=True, timeout=10)
    assert pos is not None and nav is not None
    north = math.radians(target[0] - pos.lat * 1e-7) * 6_371_000.0
    east = math.radians(target[1] - pos.lon * 1e-7) * 6_371_000.0 * math.cos(math.radians(target[0]))
    return float(nav.wp_dist), math.hypot(north, east)


def test_mavsdk_discovers_flies_mission_raw() -> None:
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action.action import ActionAsync
    from mavsdk.asyncio.plugins.mission_raw.mission_raw import MissionRawAsync
    from mavsdk.asyncio.plugins.telemetry.telemetry import TelemetryAsync
    from mavsdk.plugins.mission_raw import MissionItem
    from mavsdk.plugins.telemetry import FlightMode

    vid = 37

    async def scenario() -> None:
        config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        async with Mavsdk(config) as sdk:
            await sdk.add_any_connection(f"tcpout://127.0.0.1:{tcp_port(vid)}")
            system = await sdk.first_autopilot(timeout_s=20)
            assert system is not None and await system.get_system_id() == vid
            telemetry, mission = TelemetryAsync(system), MissionRawAsync(system)
            async with asyncio.timeout(20):
                async for pos in telemetry.subscribe_position():
                    if not math.isnan(pos.latitude_deg):
                        break
            assert abs(pos.latitude_deg - HOME[0]) < 0.01 and abs(pos.longitude_deg - HOME[1]) < 0.02
            assert abs(pos.relative_altitude_m - 300.0) < 30.0
            async with asyncio.timeout(20):
                async for armed in telemetry.subscribe_armed():
                    if armed:
                        break
            await mission.upload_mission(_mission_items(MissionItem))
            downloaded = await mission.download_mission()
            assert [(i.seq, i.x, i.y) for i in downloaded[1:]] == [
                (i.seq, i.x, i.y) for i in _mission_items(MissionItem)[1:]
            ]
            await mission.start_mission()
            async with asyncio.timeout(20):
                async for mode in telemetry.subscribe_flight_mode():
                    if mode == FlightMode.MISSION:
                        break
            seen: list[int] = []
            async with asyncio.timeout(60):
                async for progress in mission.subscribe_mission_progress():
                    seen.append(progress.current)
                    if progress.current >= 2:
                        break
            assert seen[-1] >= 2, seen  # item 1 reached, flying to item 2
            reached = await asyncio.to_thread(
                watcher.recv_match, type="MISSION_ITEM_REACHED", blocking=True, timeout=30
            )
            assert reached is not None and reached.seq == 1

            # GUIDED by DO_REPOSITION (MAVSDK sends it as COMMAND_INT, altitude AMSL), then RTL.
            action = ActionAsync(system)
            target = (HOME[0] - 0.01, HOME[1] + 0.012)
            await action.goto_location_fixedwing(target[0], target[1], 250.0, 0.0)
            wp_dist, distance = await asyncio.to_thread(_guided_towards, watcher, target)
            assert abs(wp_dist - distance) < 150.0
            await action.return_to_launch()
            async with asyncio.timeout(20):
                async for mode in telemetry.subscribe_flight_mode():
                    if mode == FlightMode.RETURN_TO_LAUNCH:
                        break

    with vehicle_process(vid, speedup=10.0) as vp:
        watcher = _connect(vp.tcp, 250)  # an independent pymavlink view of the same vehicle
        try:
            asyncio.run(scenario())
        finally:
            watcher.close()
    assert vp.returncode == 0 and "Traceback" not in vp.stderr


def test_mavproxy_shows_mode_and_mission(tmp_path: Path) -> None:
    vid = 38
    lat, lon = HOME
    (tmp_path / "mission.txt").write_text(
        "QGC WPL 110\n"
        f"0\t1\t0\t16\t0\t0\t0\t0\t{lat}\t{lon}\t0\t1\n"
        f"1\t0\t3\t16\t0\t0\t0\t0\t{lat}\t{lon + 0.01}\t300\t1\n"
        f"2\t0\t3\t16\t0\t0\t0\t0\t{lat + 0.004}\t{lon + 0.01}\t250\t1\n"
    )
    with vehicle_process(vid, speedup=4.0) as vp:
        console = mavproxy(vp.tcp, tmp_path, "log,wp,mode,param,cmdlong,misc")
        try:
            console.expect(r"online system 38")
            console.expect(r"Mode GUIDED")
            console.send("wp load mission.txt")
            console.expect(r"Sent all 3 waypoints")
            console.expect(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
            console.send("wp list")
            console.expect(r"Requesting 3 waypoints")
            line = console.expect(r"^16 3 47\.004")
            assert "250" in line
            console.send("mode AUTO")
            console.expect(r"DO_SET_MODE: ACCEPTED")
            console.expect(r"Mode AUTO")
            console.send("mode RTL")
            console.expect(r"Mode RTL")
        finally:
            console.close()
    assert vp.returncode == 0 and "Traceback" not in vp.stderr


def _param_list(conn: mavutil.mavfile, vid: int) -> dict[str, float]:
    conn.mav.param_request_list_send(vid, 1)
    values: dict[str, float] = {}
    while len(values) < len(PARAM_SPECS):
        msg = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=10)
        assert msg is not None, f"param list stalled after {len(values)}"
        values[msg.param_id] = msg.param_value
    return values


def _parm_file(path: Path) -> dict[str, float]:
    return {name: float(value) for name, value in (line.split() for line in path.read_text().splitlines())}


def test_mavproxy_loads_parameters_over_ftp(tmp_path: Path) -> None:
    """MAVProxy's first parameter download is the FTP file (no time-out, no fallback), and what it
    saves is what PARAM_REQUEST_LIST gives; the defaults it saves are the specs' defaults;
    `param show FS_COMP_*` shows the companion-loss failsafe's parameters."""
    vid = 201
    params_file = tmp_path / "params.json"
    params_file.write_text(json.dumps({"WP_RADIUS": 45.0, "TECS_PTCH_DAMP": 0.7}))
    with vehicle_process(vid, "--params-file", str(params_file), speedup=4.0) as vp:
        console = mavproxy(vp.tcp, tmp_path, "log,param,ftp")
        try:
            console.expect(rf"online system {vid}")
            console.expect(rf"Received {len(PARAM_SPECS)} parameters \(ftp\)", timeout_s=20)
            saved = Path(console.expect(r"Saved \d+ parameters to ").split(" to ", 1)[1])
            defaults = Path(console.expect(r"Saved \d+ defaults to ").split(" to ", 1)[1])
            console.send("param show WP_RADIUS")
            assert console.expect(r"WP_RADIUS\s").split()[-2:] == ["WP_RADIUS", "45.0"]
            console.send("param show FS_COMP_*")  # the companion-loss failsafe, at its defaults
            assert console.expect(r"FS_COMP_ACTION\s").split()[-2:] == ["FS_COMP_ACTION", "1"]
            assert console.expect(r"FS_COMP_TIMEOUT\s").split()[-2:] == ["FS_COMP_TIMEOUT", "15.0"]
            conn = _connect(vp.tcp, 254)
            try:
                listed = _param_list(conn, vid)
            finally:
                conn.close()
        finally:
            console.close()
    assert not [line for line in console.seen if "FTP" in line and ("timed out" in line or "failed" in line)]
    assert not [line for line in console.seen if "Requested parameter list" in line]
    assert _parm_file(saved) == pytest.approx(listed, abs=1e-6)  # MAVProxy writes 6 decimals
    assert _parm_file(defaults) == pytest.approx({s.name: s.default for s in PARAM_SPECS}, abs=1e-6)
    assert listed["WP_RADIUS"] == 45.0
    assert vp.returncode == 0 and "Traceback" not in vp.stderr
