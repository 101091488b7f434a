"""Unit tests of the ground station's pure parts: telemetry state machine, geometry, fan-out,
tlog rotation, store, progress folding, settings, bodies, the telemetry frame. No sockets here."""

from __future__ import annotations

import asyncio
import json
import math
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from companion.net.commands import Avoid, Drop, Switch
from companion.net.kinds import PROGRESS_ORDER
from companion.net.messages import PROGRESS_STATUSES, Progress
from gcs.__main__ import build_parser, settings_from_args
from gcs.api.bodies import AvoidCommand, DropCommand, FormationCommand
from gcs.api.models import CommandOut
from gcs.api.routes.page import live_map
from gcs.api.routes.telemetry import RECENT_COMMANDS, build_frame, recent_commands
from gcs.fanout import FanOut
from gcs.fleet import Fleet
from gcs.mavlink_client import MavlinkLink, next_backoff_s
from gcs.settings import AircraftEndpoint, GcsSettings, Origin, parse_aircraft_list, resolve_token
from gcs.sink import UnwiredSink
from gcs.state import GcsState
from gcs.store import Store
from gcs.telemetry import AircraftTelemetry, local_xy_m, mode_name
from station.progress import summarise
from tests.mavlink_support import KinematicAircraft
from vehicle.geo import LocalFrame
from vehicle.mavlink import MavlinkEndpoint
from vehicle.mavlink.tlog import RotatingTlog
from vehicle.ports import GCS_HTTP_PORT
from vehicle.ports import tcp_port as vehicle_tcp_port


def frames(sysid: int, compid: int = 1) -> tuple[mavlink2.MAVLink, list[bytes]]:
    mav = mavlink2.MAVLink(None, sysid, compid)
    out = [
        mav.heartbeat_encode(1, 3, mavlink2.MAV_MODE_FLAG_SAFETY_ARMED, 10, 4).pack(mav),
        mav.global_position_int_encode(
            1000, 470010000, 80020000, 350_000, 300_000, 100, 2500, -50, 4500
        ).pack(mav),
        mav.vfr_hud_encode(28.5, 27.0, 45, 60, 350.0, 1.5).pack(mav),
        mav.attitude_encode(1000, math.radians(10), math.radians(-2), math.radians(45), 0, 0, 0).pack(mav),
        mav.sys_status_encode(0, 0, 0, 0, 12600, 500, 87, 0, 0, 0, 0, 0, 0).pack(mav),
    ]
    return mav, [bytes(f) for f in out]


def test_state_from_bytes_split_anywhere() -> None:
    _, data = frames(3)
    blob = b"".join(data)
    telemetry = AircraftTelemetry(3)
    for start in range(0, len(blob), 7):  # arbitrary TCP segmentation
        telemetry.feed(blob[start : start + 7], now_s=1.0, unix_s=100.0)
    s = telemetry.state
    assert (s.mode_number, s.armed, mode_name(s.mode_number)) == (10, True, "AUTO")
    assert (s.lat, s.lon, s.alt_msl_m, s.alt_m) == (47.001, 8.002, 350.0, 300.0)
    assert (s.vn_mps, s.ve_mps) == (1.0, 25.0)
    assert s.heading_deg == 45.0  # VFR_HUD came after GLOBAL_POSITION_INT's 45.00
    assert (s.airspeed_mps, s.groundspeed_mps, s.throttle_pct) == (28.5, 27.0, 60)
    assert s.roll_deg == pytest.approx(10.0, abs=1e-4) and s.pitch_deg == pytest.approx(-2.0, abs=1e-4)
    assert (s.battery_remaining_pct, s.battery_voltage_v) == (87, 12.6)
    assert s.home == Origin(lat=47.001, lon=8.002, alt_m=50.0)  # straight below, relative_alt above
    assert telemetry.link.messages == 5 and telemetry.link.last_seen_unix_s == 100.0


def test_other_systems_and_components_do_not_steer_the_state() -> None:
    telemetry = AircraftTelemetry(3)
    _, foreign = frames(4)
    telemetry.feed(b"".join(foreign), 1.0, 1.0)
    assert telemetry.state.lat is None and telemetry.link.foreign_messages == 5
    _, companion = frames(3, compid=191)  # the companion's heartbeat is not the autopilot's mode
    telemetry.feed(companion[0], 2.0, 2.0)
    assert telemetry.state.mode_number is None and telemetry.link.messages == 1
    mav = mavlink2.MAVLink(None, 3, 1)
    home = mav.home_position_encode(470000000, 80000000, 10_000, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0)
    telemetry.feed(bytes(home.pack(mav)), 3.0, 3.0)
    assert telemetry.state.home == Origin(lat=47.0, lon=8.0, alt_m=10.0)
    assert mode_name(99) == "MODE_99"


def test_garbage_costs_at_most_the_frame_it_hides() -> None:
    telemetry = AircraftTelemetry(3)
    _, data = frames(3)
    # a false start (0xFD, length 2) swallows the start of the next real frame; later frames parse
    telemetry.feed(b"\x00\x01garbage" + data[0] + b"\xfd\x02zz" + b"".join(data[1:]), 1.0, 1.0)
    assert telemetry.state.armed and telemetry.state.airspeed_mps == 28.5
    assert telemetry.state.battery_remaining_pct == 87
    assert telemetry.link.bad_frames >= 1


@given(east_m=st.floats(-20_000, 20_000), north_m=st.floats(-20_000, 20_000), lat0=st.floats(-60, 60))
def test_local_xy_is_the_swarm_local_plane(east_m: float, north_m: float, lat0: float) -> None:
    origin = Origin(lat=lat0, lon=8.0)
    lat, lon = LocalFrame(lat0, 8.0).to_geodetic(east_m, north_m)
    x_m, y_m = local_xy_m(lat, lon, 0.0, origin)
    assert x_m == pytest.approx(east_m, abs=0.01)
    assert y_m == pytest.approx(north_m, abs=0.01)


def test_origin_precedence() -> None:
    fleet = Fleet([2, 1], None, link_timeout_s=3.0)
    assert fleet.origin() is None and list(fleet.aircraft) == [1, 2]
    _, data = frames(2)
    fleet.aircraft[2].feed(b"".join(data), 10.0, 10.0)
    assert fleet.origin() == fleet.aircraft[2].state.home  # first aircraft home
    view = fleet.view_one(2, now_s=11.5)
    assert view is not None and view["x_m"] == pytest.approx(0.0, abs=1e-6) and view["last_seen_s"] == 1.5
    assert view["link"]["healthy"] is False  # bytes fed, but no TCP link_up: not connected
    fleet.set_origin(Origin(lat=47.0, lon=8.0))
    view = fleet.view_one(2, now_s=11.5)
    assert view is not None and view["y_m"] == pytest.approx(111.0, abs=1.0)
    assert fleet.view_one(9, 0.0) is None


def test_fanout_drops_only_the_full_subscriber() -> None:
    async def run() -> None:
        fan = FanOut(maxsize=2)
        slow, fast = fan.subscribe(), fan.subscribe()
        dropped_calls: list[str] = []
        slow.on_drop = lambda: dropped_calls.append("slow")
        for n in range(5):
            fan.publish(f"frame{n}")
            fast.queue.get_nowait()  # fast keeps up
        assert slow.dropped and not fast.dropped and dropped_calls == ["slow"]
        assert fan.subscribers == {fast} and fan.clients_dropped == 1
        assert slow.queue.get_nowait() == "frame0"

    asyncio.run(run())


def test_tlog_rotates_under_a_size_cap(tmp_path: Path) -> None:
    tlog = RotatingTlog(tmp_path, 7, max_bytes=4096, keep_files=2)
    _, data = frames(7)
    for n in range(2000):
        tlog.write(data[n % len(data)], unix_s=1_700_000_000 + n * 0.01)
    tlog.close()
    files = tlog.files()
    assert [f.name for f in files] == ["aircraft-7.tlog", "aircraft-7.tlog.1", "aircraft-7.tlog.2"]
    assert all(f.stat().st_size <= 4096 for f in files)
    assert sum(f.stat().st_size for f in tmp_path.iterdir()) <= 3 * 4096
    log = mavutil.mavlink_connection(str(files[1]))
    first = log.recv_match()
    assert first is not None and first.get_srcSystem() == 7 and first._timestamp > 1_700_000_000
    log.close()


def test_listing_scenarios_reads_no_body(tmp_path: Path) -> None:
    store = Store(tmp_path / "db.sqlite3")
    kept = store.add_scenario("kept", {"name": "kept"})
    store.record_start(kept.id, store.add_command("start", {}, kept.id).id)
    broken = store.add_scenario("broken", {"name": "broken"})
    db = sqlite3.connect(tmp_path / "db.sqlite3")  # a body no parser could read
    db.execute("UPDATE scenarios SET body = '{not json' WHERE id = ?", (broken.id,))
    db.commit()
    db.close()
    listed = store.list_scenarios()
    assert [(e.name, len(e.started_unix_s)) for e in listed] == [("kept", 1), ("broken", 0)]
    store.close()


def test_store_persists_and_uses_wal(tmp_path: Path) -> None:
    store = Store(tmp_path / "db.sqlite3")
    assert store.journal_mode() == "wal"
    scenario = store.add_scenario("s", {"name": "s"})
    command = store.add_command("switch", {"formation": {"shape": "v"}}, scenario.id)
    assert command.status == "queued"
    store.record_start(scenario.id, command.id)
    assert store.update_command(command.id, "executing", 3, {"x": 1.0}) is not None
    done = store.update_command(command.id, "done", 4, None)
    assert done is not None and (done.status, done.comm_rounds, done.metrics) == ("done", 4, {"x": 1.0})
    waiting = store.add_command("switch", {"formation": {"shape": "v"}})
    store.update_command(waiting.id, "queued", queued_behind=command.id)
    store.close()
    again = Store(tmp_path / "db.sqlite3")
    record = again.get_command(command.id)
    assert record is not None and (record.status, record.metrics) == ("done", {"x": 1.0})
    stored = again.get_scenario(scenario.id)
    assert stored is not None and len(stored.started_unix_s) == 1
    assert [c.id for c in again.list_commands()] == [waiting.id, command.id]
    behind = again.get_command(waiting.id)
    assert behind is not None and behind.queued_behind == command.id
    assert again.fail_unfinished("ground station restarted") == 1  # the done one stays done
    failed = again.get_command(waiting.id)
    assert failed is not None and (failed.status, failed.reason, failed.queued_behind) == (
        "failed",
        "ground station restarted",
        None,
    )
    again.close()


def test_a_store_of_the_first_format_gains_the_new_columns(tmp_path: Path) -> None:
    import sqlite3

    path = tmp_path / "old.sqlite3"
    old = sqlite3.connect(path)
    old.executescript(
        "CREATE TABLE commands (id INTEGER PRIMARY KEY AUTOINCREMENT, kind TEXT NOT NULL, body TEXT NOT NULL,"
        " status TEXT NOT NULL, comm_rounds INTEGER, metrics TEXT NOT NULL DEFAULT '{}', scenario_id TEXT,"
        " created_unix_s REAL NOT NULL, updated_unix_s REAL NOT NULL);"
        "INSERT INTO commands (kind, body, status, created_unix_s, updated_unix_s)"
        " VALUES ('formation', '{}', 'executing', 1.0, 1.0);"
    )
    old.commit()
    old.close()
    store = Store(path)
    assert store.fail_unfinished("ground station restarted") == 1
    record = store.get_command(1)
    assert record is not None and (record.status, record.reason) == ("failed", "ground station restarted")
    store.close()


def test_frame_carries_the_recent_commands_newest_first(tmp_path: Path) -> None:
    store = Store(tmp_path / "db.sqlite3")
    older = [store.add_command("switch", {}) for _ in range(RECENT_COMMANDS)]
    store.update_command(older[-1].id, "failed", 0, {}, "not delivered: no bus")
    running = store.add_command("switch", {"formation": {"shape": "v"}}, "scenario-1")
    store.update_command(running.id, "planning", 3, {"reporting_aircraft": 2.0, "deadline_s": 9.0})
    waiting = store.add_command("avoid", {})
    store.update_command(waiting.id, "queued", queued_behind=running.id)
    rows = recent_commands(store)
    newest_first = [waiting.id, running.id, *(c.id for c in reversed(older))]
    assert [r["id"] for r in rows] == newest_first[:RECENT_COMMANDS]
    assert rows[:3] == [
        {
            "id": waiting.id,
            "kind": "avoid",
            "status": "queued",
            "reason": "",
            "queued_behind": running.id,
            "comm_rounds": None,
            "planned_arrival_s": None,
            "members": [],
            "reporting_aircraft": None,
            "scenario_id": None,
        },
        {
            "id": running.id,
            "kind": "switch",
            "status": "planning",
            "reason": "",
            "queued_behind": None,
            "comm_rounds": 3,
            "planned_arrival_s": None,
            "members": [],
            "reporting_aircraft": 2,
            "scenario_id": "scenario-1",
        },
        {
            "id": older[-1].id,
            "kind": "switch",
            "status": "failed",
            "reason": "not delivered: no bus",
            "queued_behind": None,
            "comm_rounds": 0,
            "planned_arrival_s": None,
            "members": [],
            "reporting_aircraft": None,
            "scenario_id": None,
        },
    ]
    for record, row in zip(store.list_commands(RECENT_COMMANDS), rows, strict=True):  # as GET shows them
        shown = CommandOut.model_validate(record, from_attributes=True).model_dump()
        same = row.keys() - {"reporting_aircraft"}  # that one comes from metrics
        assert {k: shown[k] for k in same} == {k: row[k] for k in same}
    state = GcsState(
        settings=GcsSettings(data_dir=tmp_path, aircraft=[AircraftEndpoint(id=1)]),
        token="t",
        store=store,
        fleet=Fleet([1], None, 3.0),
        fanout=FanOut(8),
        sink=UnwiredSink(),
    )
    frame = build_frame(state, 7, 0.0, 100.0, rows, swarm_s=42.0)
    assert list(frame) == [
        "type",
        "seq",
        "unix_s",
        "swarm_s",
        "origin",
        "aircraft",
        "overlay",
        "commands",
        "figures",
    ]
    assert frame["swarm_s"] == 42.0
    assert json.loads(json.dumps(frame))["commands"] == rows
    assert build_frame(state, 8, 0.0, 100.0)["commands"] == []
    store.close()


def test_progress_folds_per_aircraft_reports() -> None:
    expected = frozenset({1, 2, 3})
    reports = {1: Progress(1, 9, "done", 4, {"err_m": 2.0}, planned_arrival_s=50.0, plan_complete=True)}
    assert summarise(reports, expected).status == "executing"  # 2 and 3 not heard
    reports[2] = Progress(2, 9, "planning", 2, {"err_m": 5.0})
    assert summarise(reports, expected).status == "planning"
    reports[2] = Progress(2, 9, "done", 6, {"err_m": 1.0}, planned_arrival_s=61.5, plan_complete=False)
    reports[3] = Progress(3, 9, "done", 5)
    summary = summarise(reports, expected)
    assert (summary.status, summary.comm_rounds, summary.metrics["err_m"]) == ("done", 6, 2.0)
    assert summary.metrics["reporting_aircraft"] == 3.0
    assert (summary.planned_arrival_s, summary.plan_complete) == (61.5, False)  # the latest; not all complete
    failed = summarise(
        {1: Progress(1, 9, "failed", 1, detail="no route"), 2: Progress(2, 9, "done")}, expected
    )
    assert (failed.status, failed.reason) == ("failed", "aircraft 1: no route")
    assert failed.planned_arrival_s is None and not failed.plan_complete


def test_settings_and_aircraft_lists(monkeypatch: pytest.MonkeyPatch) -> None:
    endpoints = parse_aircraft_list("1, 2:10.0.0.9:7000,3:localhost")
    assert [(e.id, e.host, e.tcp_port()) for e in endpoints] == [
        (1, "127.0.0.1", 5760),
        (2, "10.0.0.9", 7000),
        (3, "localhost", vehicle_tcp_port(3)),
    ]
    with pytest.raises(ValueError, match="id and port must be integers"):
        parse_aircraft_list("x")
    monkeypatch.setenv("SWARM_GCS_AIRCRAFT", "4,5")
    monkeypatch.setenv("SWARM_GCS_TOKEN", "from-env")
    settings = GcsSettings()
    assert [a.id for a in settings.aircraft] == [4, 5]
    assert settings.host == "127.0.0.1" and settings.port == GCS_HTTP_PORT
    assert resolve_token(settings) == ("from-env", False)
    monkeypatch.delenv("SWARM_GCS_TOKEN")
    token, generated = resolve_token(GcsSettings())
    assert generated and len(token) >= 24 and token != resolve_token(GcsSettings())[0]


def test_backoff_doubles_within_bounds() -> None:
    assert [next_backoff_s(s, 0.2, 5.0) for s in (0.1, 0.2, 1.0, 4.0, 5.0)] == [0.2, 0.4, 2.0, 5.0, 5.0]


@pytest.mark.parametrize(
    ("body", "entry"), [(FormationCommand, Switch), (AvoidCommand, Avoid), (DropCommand, Drop)]
)
def test_bodies_are_timeline_entries_without_command(body: type, entry: type) -> None:
    """The same fields with the same types, defaults and ranges (a body is refused where the
    command would be: never a 500 when the route builds the command)."""
    assert set(body.model_fields) - {"preempt"} == set(entry.model_fields) - {"command"}
    for name, field in entry.model_fields.items():
        if name != "command":
            theirs = body.model_fields[name]
            assert (theirs.annotation, theirs.metadata) == (field.annotation, field.metadata), name
            assert theirs.get_default(call_default_factory=True) == field.get_default(
                call_default_factory=True
            )


def test_progress_order_covers_the_bus_statuses() -> None:
    assert {*PROGRESS_ORDER, "failed"} == PROGRESS_STATUSES


def test_non_finite_numbers_are_refused_naming_the_field() -> None:
    with pytest.raises(ValidationError) as info:
        DropCommand.model_validate({"aircraft": [1], "at_s": math.inf})
    assert info.value.errors()[0]["loc"] == ("at_s",)
    with pytest.raises(ValidationError) as info:
        FormationCommand.model_validate({"formation": {"shape": "v", "spacing_m": math.nan}})
    assert info.value.errors()[0]["loc"] == ("formation", "spacing_m")


def test_cli_help_and_bad_arguments(tmp_path: Path) -> None:
    helped = subprocess.run(
        [sys.executable, "-m", "gcs", "--help"], capture_output=True, text=True, cwd=tmp_path
    )
    assert helped.returncode == 0 and "--aircraft" in helped.stdout and "--data-dir" in helped.stdout
    bad = subprocess.run(
        [sys.executable, "-m", "gcs", "--aircraft", "1:x:y"], capture_output=True, text=True, cwd=tmp_path
    )
    assert bad.returncode == 2 and "id and port must be integers" in bad.stderr


def test_health_probes_stay_out_of_the_access_log() -> None:
    import logging

    from gcs.__main__ import NotHealthProbes

    def record(path: str) -> logging.LogRecord:
        args = ("127.0.0.1:5000", "GET", path, "1.1", 200)
        return logging.LogRecord("uvicorn.access", logging.INFO, "", 0, '%s - "%s %s HTTP/%s" %d', args, None)

    probe_filter = NotHealthProbes()
    assert not probe_filter.filter(record("/healthz"))
    assert probe_filter.filter(record("/api/aircraft")) and probe_filter.filter(record("/healthz?x=1"))


def test_the_streams_the_ground_station_asks_for_feed_its_state_at_a_third_of_every_group_at_10_hz() -> None:
    aircraft = KinematicAircraft()
    endpoint = MavlinkEndpoint(aircraft, 4)
    telemetry = AircraftTelemetry(4)
    link = MavlinkLink(AircraftEndpoint(id=4, host="127.0.0.1"), telemetry, None, 0.5, 4.0)
    endpoint.receive("gcs", link.stream_requests(), 0.0)
    parser = mavlink2.MAVLink(None)
    counts: dict[str, int] = {}
    for step in range(1, 501):  # 10 s
        now = step * 0.02
        aircraft.step(now)
        for _, data in endpoint.poll(now):
            for message in parser.parse_buffer(data) or []:
                counts[message.get_type()] = counts.get(message.get_type(), 0) + 1
                telemetry.handle(message, now, now)
    assert 99 <= counts["GLOBAL_POSITION_INT"] <= 101  # the map's rate
    assert 49 <= counts["ATTITUDE"] <= 51 and 49 <= counts["VFR_HUD"] <= 51
    assert {"HEARTBEAT", "SYS_STATUS", "HOME_POSITION", "GPS_RAW_INT", "BATTERY_STATUS"} <= set(counts)
    assert sum(counts.values()) / 10.0 < 40.0, counts  # every group at 10 Hz was 111 a second
    assert telemetry.state.home is not None and telemetry.state.battery_remaining_pct is not None


def test_the_tile_url_reaches_the_page_escaped(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """None by default (the map is the local plane, nothing fetched from outside); set by
    SWARM_GCS_TILE_URL or --tile-url, and the page carries it in data-tile-url, HTML-escaped."""
    assert GcsSettings().tile_url is None
    monkeypatch.setenv("SWARM_GCS_TILE_URL", "http://env.example/{z}/{x}/{y}.png")
    assert GcsSettings().tile_url == "http://env.example/{z}/{x}/{y}.png"
    url = 'http://tiles.local/{z}/{x}/{y}.png?key=a&style="x"'
    settings = settings_from_args(build_parser().parse_args(["--tile-url", url, "--data-dir", str(tmp_path)]))
    assert settings.tile_url == url
    store = Store(tmp_path / "db.sqlite3")
    state = GcsState(settings, "t", store, Fleet([], None, 3.0), FanOut(8), UnwiredSink())
    page = bytes(live_map(state).body).decode()
    store.close()
    assert 'data-tile-url="http://tiles.local/{z}/{x}/{y}.png?key=a&amp;style=&quot;x&quot;"' in page
