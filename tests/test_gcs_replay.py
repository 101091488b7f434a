"""Replay over REST: a `swarm run` folder served by the replay app (what `python -m gcs --replay`
runs), and a flight the ground station itself recorded (TEST PEER aircraft over real MAVLink TCP,
a scenario started, a command posted), each read back as its timeline and checked against the
tlogs read independently (pymavlink) and against the report or the store.
"""

from __future__ import annotations

import re
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from gcs_support import ORIGIN_LAT, ORIGIN_LON, MavlinkPeer, ServedApp, wait_until
from replay_support import RUN_SCENARIO, make_run_folder, position_at, tlog_positions

from companion.net.kinds import CommandKind, CommandState
from gcs.app import create_app
from gcs.replay_app import create_replay_app
from gcs.replay_sources import RunFolder, RunFolderError
from gcs.settings import AircraftEndpoint, GcsSettings, Origin
from gcs.store import Store
from gcs.telemetry import local_xy_m
from station.ground import CommandChange, NewCommand

TOKEN = "replay-test-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
RECORDED_SCENARIO = """
name: recorded-flight
origin: {lat: 47.0, lon: 8.0, alt_m: 0}
aircraft: {count: 2, speed_mps: 30, turn_radius_m: 300, max_turn_deg: 90, altitude_m: 300,
           safe_distance_m: 40, vertical_separation_m: 20,
           launch: {point: [0, 0], interval_s: 5, heading_deg: 90}}
network: {topology: full, loss: 0.05, delay_ms: 0}
timeline:
  - {command: assemble, point: [0, 2000], formation: {shape: inverted_v, spacing_m: 100, half_angle_deg: 45}}
  - {command: switch, formation: {shape: column, spacing_m: 120}}
"""


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    out = tmp_path_factory.mktemp("run") / "out"
    return out, make_run_folder(out)


@pytest.fixture(scope="module")
def replay_server(run_folder: tuple[Path, dict[str, Any]]) -> Iterator[ServedApp]:
    with ServedApp(create_replay_app(RunFolder(run_folder[0]), TOKEN)) as served:
        yield served


def timeline_of(url: str, flight: str) -> dict[str, Any]:
    response = httpx.get(f"{url}/api/replay/flights/{flight}", headers=AUTH, timeout=60)
    assert response.status_code == 200, response.text
    document: dict[str, Any] = response.json()
    return document


def test_the_store_keeps_every_state_a_command_showed(tmp_path: Path) -> None:
    store = Store(tmp_path / "db.sqlite3")
    new = NewCommand({"formation": {"shape": "v"}}, None)
    switch, sent, planning = CommandKind.SWITCH, CommandState.SENT, CommandState.PLANNING
    store.write([CommandChange(5, switch, CommandState.QUEUED, queued_behind=4, new=new)])
    store.write([CommandChange(5, switch, sent, members=(1, 2))])
    store.write([CommandChange(5, switch, sent, members=(1, 2), deadline_s=99.0)])  # nothing shown changed
    store.write(
        [
            CommandChange(
                5, switch, planning, comm_rounds=2, members=(1, 2), metrics={"reporting_aircraft": 2.0}
            )
        ]
    )
    assert store.fail_unfinished("the ground station stopped") == 1
    states = store.command_states(5)[5]
    assert [(s.status, s.queued_behind, s.members, s.reporting_aircraft) for s in states] == [
        ("queued", None, (), None),
        ("sent", None, (1, 2), None),
        ("planning", None, (1, 2), 2),
        ("failed", None, (1, 2), 2),
    ]
    assert states[-1].reason == "the ground station stopped" and states[2].comm_rounds == 2
    assert [s.t_s for s in states] == sorted(s.t_s for s in states)  # Unix s, as stored
    assert store.command_states(6) == {} and store.commands_between(5, 6)[0].id == 5
    store.close()


def test_a_run_folder_without_report_or_tlogs_is_one_line(tmp_path: Path) -> None:
    with pytest.raises(RunFolderError, match=re.escape("no report.json")):
        RunFolder(tmp_path)
    (tmp_path / "report.json").write_text("{}")
    with pytest.raises(RunFolderError, match=re.escape("no tlogs/aircraft-<id>.tlog")):
        RunFolder(tmp_path)
    (tmp_path / "tlogs").mkdir()
    (tmp_path / "tlogs" / "aircraft-1.tlog").write_bytes(b"")
    with pytest.raises(RunFolderError, match="no epoch_unix_s and sim_time_s"):
        RunFolder(tmp_path)
    (tmp_path / "report.json").write_text("{not json")
    with pytest.raises(RunFolderError, match="not readable JSON") as caught:
        RunFolder(tmp_path)
    assert "\n" not in str(caught.value)


def test_a_run_folder_replays_what_its_tlogs_and_report_hold(
    replay_server: ServedApp, run_folder: tuple[Path, dict[str, Any]]
) -> None:
    out, report = run_folder
    url = replay_server.url
    page = httpx.get(f"{url}/")
    assert page.status_code == 200 and 'data-replay="run"' in page.text and "/static/replay.js" in page.text
    assert httpx.get(f"{url}/api/replay/flights").status_code == 401
    bad = {"Authorization": "Bearer nope"}
    assert httpx.get(f"{url}/api/replay/flights/run", headers=bad).status_code == 401
    flights = httpx.get(f"{url}/api/replay/flights", headers=AUTH).json()
    epoch, sim = report["epoch_unix_s"], report["sim_time_s"]
    assert flights == [
        {
            "flight": "run",
            "name": "replay-test",
            "source": "run",
            "scenario_id": None,
            "start_unix_s": epoch,
            "end_unix_s": epoch + sim,
            "duration_s": pytest.approx(sim),
            "aircraft": [1, 2, 3, 4],
        }
    ]
    assert httpx.get(f"{url}/api/replay/flights/start-3", headers=AUTH).status_code == 404
    assert httpx.get(f"{url}/api/replay/flights/bogus", headers=AUTH).status_code == 422
    packed = httpx.get(f"{url}/api/replay/flights/run", headers={**AUTH, "Accept-Encoding": "gzip"})
    assert packed.headers["content-encoding"] == "gzip" and packed.headers["cache-control"] == "no-store"
    plain = httpx.get(f"{url}/api/replay/flights/run", headers={**AUTH, "Accept-Encoding": "identity"})
    assert "content-encoding" not in plain.headers
    assert packed.json() == plain.json()  # httpx undoes the gzip
    assert int(packed.headers["content-length"]) < len(plain.content) / 3
    timeline = plain.json()
    assert (timeline["dt_s"], timeline["origin_source"], timeline["swarm_clock"]) == (0.5, "scenario", True)
    assert timeline["count"] == int(sim / 0.5 + 1e-9) + 1 and timeline["start_unix_s"] == epoch
    origin = Origin(**RUN_SCENARIO["origin"])
    for row in timeline["aircraft"]:  # every sample: the tlog's last position at or before it
        positions = tlog_positions(out / "tlogs" / f"aircraft-{row['id']}.tlog")
        for k in range(0, timeline["count"], 37):
            if row["x_m"][k] is None:
                assert positions[0][0] > epoch + k * 0.5
                continue
            lat, lon, alt = position_at(positions, epoch + k * 0.5)
            x, y = local_xy_m(lat, lon, alt, origin)
            assert (row["x_m"][k], row["y_m"][k]) == (pytest.approx(x, abs=0.06), pytest.approx(y, abs=0.06))
        assert row["mode"][-1][1] == "AUTO" and row["armed"][-1][1] is True
        assert max(a for a in row["last_seen_s"] if a is not None) < 1.0
    # commands: the start record, then the entries with the report's times and final states
    commands = {c["id"]: c for c in timeline["commands"]}
    assert [(c["id"], c["kind"]) for c in timeline["commands"]] == [
        (1, "start"),
        (2, "switch"),
        (3, "switch"),
    ]
    for entry, reported in zip((commands[2], commands[3]), report["commands"], strict=True):
        rows = [(r["t_s"], r["status"]) for r in entry["rows"]]
        assert rows == [
            (0.0, "queued"),
            (round(reported["started_at_s"], 2), "executing"),
            (round(reported["completed_at_s"], 2), "done"),
        ]
        assert entry["rows"][-1]["members"] == [1, 2, 3, 4]
    assert commands[1]["rows"][-1]["status"] == "done"
    # figures: the formation flown against each switch, the closest pair all along
    figures = timeline["figures"]
    for k, reported in zip((2, 3), report["commands"], strict=True):
        done_at = round(reported["completed_at_s"] / 0.5) + 10  # five seconds into its (10 s) hold
        assert figures["command_id"][done_at] == k
        assert figures["formation_error_max_m"][done_at] < reported["hold_formation_error_max_m"] + 3.0
    assert figures["formation_error_max_m"][0] is None  # before anything was sent
    assert all(p is not None for p in figures["closest_pair"][4:])
    lowest = min(r for r in figures["ratio"] if r is not None)
    assert lowest == pytest.approx(report["separation"]["ratio"], rel=0.05)


def test_a_flight_the_ground_station_recorded_replays(tmp_path: Path) -> None:
    with MavlinkPeer(1) as one, MavlinkPeer(2) as two:
        settings = GcsSettings(
            data_dir=tmp_path / "data",
            aircraft=[AircraftEndpoint(id=p.aircraft_id, port=p.port) for p in (one, two)],
            origin=Origin(lat=ORIGIN_LAT, lon=ORIGIN_LON),
        )
        with (
            ServedApp(create_app(settings, token=TOKEN)) as served,
            httpx.Client(base_url=served.url) as client,
        ):
            assert client.get("/api/replay/flights", headers=AUTH).json() == []
            wait_until(lambda: client.get("/api/aircraft/2").json()["x_m"] is not None, what="telemetry")
            created = client.post(
                "/api/scenarios", content=RECORDED_SCENARIO, headers={**AUTH, "Content-Type": "text/yaml"}
            )
            started = client.post(f"/api/scenarios/{created.json()['id']}/start", headers=AUTH).json()
            time.sleep(2.0)
            posted_at = time.time()
            switch = client.post(
                "/api/commands/switch", json={"formation": {"shape": "v"}, "preempt": True}, headers=AUTH
            ).json()
            assert switch["status"] == "failed"  # no swarm bus: not delivered
            time.sleep(2.0)
            assert client.get("/api/replay/flights").status_code == 401
            flights = client.get("/api/replay/flights", headers=AUTH).json()
            timeline = timeline_of(served.url, flights[0]["flight"])
    start_id = started["command_id"]
    assert [(f["flight"], f["name"], f["aircraft"]) for f in flights] == [
        (f"start-{start_id}", "recorded-flight", [1, 2])
    ]
    flight = flights[0]
    assert 3.5 < flight["duration_s"] < 30.0 and timeline["start_unix_s"] == flight["start_unix_s"]
    assert (timeline["source"], timeline["origin"], timeline["swarm_clock"]) == (
        "ground-station",
        {"lat": 47.0, "lon": 8.0, "alt_m": 0.0},
        False,
    )
    assert (timeline["safe_distance_m"], timeline["vertical_separation_m"]) == (40.0, 20.0)
    assert timeline["overlays"][0]["overlay"]["area"] is None
    for row in timeline["aircraft"]:  # the TEST PEER flies east at 30 m/s, 500 + 50 * id m north
        xs = [(k, x) for k, x in enumerate(row["x_m"]) if x is not None]
        (k0, x0), (k1, x1) = xs[0], xs[-1]
        assert (x1 - x0) / ((k1 - k0) * timeline["dt_s"]) == pytest.approx(30.0, rel=0.1)
        assert row["y_m"][k1] == pytest.approx(500.0 + 50.0 * row["id"], abs=3.0)
        assert row["mode"][-1][1] == "GUIDED" and row["armed"][-1][1] is True and row["member"]
    figures = timeline["figures"]
    assert figures["closest_pair"][-1] == [1, 2] and figures["horizontal_m"][-1] == pytest.approx(
        50.0, abs=3.0
    )
    assert figures["formation_error_max_m"][-1] is None  # nothing was ever sent to the swarm
    # the commands as the panel showed them: the start and its queued timeline, then the switch
    commands = {c["id"]: c for c in timeline["commands"]}
    kinds = [commands[i]["kind"] for i in sorted(commands)]
    assert kinds == ["start", "faults", "assemble", "switch", "switch"]
    posted_s = posted_at - timeline["start_unix_s"]
    rows = commands[switch["id"]]["rows"]
    assert rows[-1]["status"] == "failed"  # queued and failed at once
    assert rows[0]["t_s"] == pytest.approx(posted_s, abs=0.5) and "not delivered" in rows[-1]["reason"]
    assert [r["status"] for r in commands[start_id]["rows"]] == ["executing"]
    assert commands[start_id + 2]["rows"][-1]["status"] == "queued"  # the assembly waits for the swarm
