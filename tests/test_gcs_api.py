"""The ground station served by uvicorn on loopback, reading a real MAVLink TCP peer.

The peer is the TEST PEER of gcs_support (real pymavlink frames over real TCP), not
the vehicle. REST and WebSocket read its state; auth (401), size (413) and validation (422)
paths; scenarios and commands survive a restart; the link reconnects; tlogs are readable.
"""

from __future__ import annotations

import itertools
import json
import socket
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from gcs_support import ORIGIN_LAT, ORIGIN_LON, MavlinkPeer, ServedApp, free_socket, wait_until
from pymavlink import mavutil
from websockets.sync.client import connect

from gcs.app import create_app
from gcs.settings import AircraftEndpoint, GcsSettings, Origin

TOKEN = "test-token-not-secret"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
SCENARIO_YAML = """
name: api-test
origin: {lat: 47.0, lon: 8.0, alt_m: 0}
aircraft: {count: 2, speed_mps: 30, turn_radius_m: 300, max_turn_deg: 90, altitude_m: 300,
           launch: {point: [0, 0], interval_s: 5, heading_deg: 90}}
network: {topology: full, loss: 0.0, delay_ms: 0}
timeline:
  - {command: assemble, point: [0, 2000], formation: {shape: inverted_v, spacing_m: 100, half_angle_deg: 45}}
  - {command: avoid, area: {center: [7000, 5000], length_m: 10000, width_m: 10000},
     obstacles: [{center: [3000, 7000], radius_m: 500}], reform: {shape: v, spacing_m: 100}}
"""


def make_settings(data_dir: Path, peers: list[MavlinkPeer], **extra: object) -> GcsSettings:
    fields: dict[str, object] = {
        "data_dir": data_dir,
        "aircraft": [AircraftEndpoint(id=p.aircraft_id, port=p.port) for p in peers],
        "origin": Origin(lat=ORIGIN_LAT, lon=ORIGIN_LON, alt_m=0.0),
        "telemetry_rate_hz": 20.0,
        "reconnect_min_s": 0.05,
        "reconnect_max_s": 0.2,
    }
    return GcsSettings.model_validate({**fields, **extra})


@pytest.fixture
def peers() -> Iterator[list[MavlinkPeer]]:
    with MavlinkPeer(1) as one, MavlinkPeer(2) as two:
        yield [one, two]


@pytest.fixture
def served(tmp_path: Path, peers: list[MavlinkPeer]) -> Iterator[ServedApp]:
    with ServedApp(create_app(make_settings(tmp_path, peers), token=TOKEN)) as served:
        yield served


def aircraft(served: ServedApp, ident: int) -> dict[str, object]:
    response = httpx.get(f"{served.url}/api/aircraft/{ident}")
    assert response.status_code == 200
    return response.json()


def test_rest_reads_mavlink_state_and_local_xy(served: ServedApp, peers: list[MavlinkPeer]) -> None:
    first = wait_until(lambda: (a := aircraft(served, 2))["x_m"] is not None and a, what="a position")
    assert first["mode"] == "GUIDED" and first["armed"] is True
    assert first["alt_m"] == pytest.approx(300.0)
    assert first["airspeed_mps"] == pytest.approx(30.0)
    assert first["heading_deg"] == pytest.approx(90.0)
    assert first["y_m"] == pytest.approx(600.0, abs=5.0)  # 500 + 50 * id north of the origin
    assert first["x_m"] > 990.0
    assert first["link"]["connected"] and first["link"]["healthy"]
    later = wait_until(lambda: (a := aircraft(served, 2))["x_m"] > first["x_m"] + 3 and a, what="motion")
    assert later["last_seen_s"] < 1.0
    listing = httpx.get(f"{served.url}/api/aircraft").json()
    assert [a["id"] for a in listing] == [1, 2]
    assert httpx.get(f"{served.url}/api/aircraft/9").status_code == 404
    # the peer heard the ground station's heartbeat from system 255, component 190
    heartbeats = wait_until(
        lambda: [m for m in peers[0].received if m.get_type() == "HEARTBEAT"], what="a GCS heartbeat"
    )
    assert (heartbeats[0].get_srcSystem(), heartbeats[0].get_srcComponent()) == (255, 190)


def test_websocket_frames_follow_the_aircraft(served: ServedApp) -> None:
    with connect(f"{served.ws_url}/api/telemetry?token={TOKEN}", open_timeout=5) as ws:

        def frame_with_positions() -> dict[str, object] | None:
            frame = json.loads(ws.recv(timeout=5))
            return frame if all(a["x_m"] is not None for a in frame["aircraft"]) else None

        first = wait_until(frame_with_positions, what="a frame with positions")
        second = json.loads(ws.recv(timeout=5))
        for _ in range(10):
            second = json.loads(ws.recv(timeout=5))
    assert first["type"] == "telemetry" and second["seq"] > first["seq"]
    assert second["aircraft"][0]["x_m"] > first["aircraft"][0]["x_m"]
    assert first["origin"] == {"lat": ORIGIN_LAT, "lon": ORIGIN_LON, "alt_m": 0.0}


def frames_in(ws_url: str, seconds: float) -> list[dict[str, object]]:
    """Every telemetry frame one client receives in `seconds` after its first."""
    with connect(f"{ws_url}/api/telemetry?token={TOKEN}", open_timeout=5, max_size=None) as ws:
        frames = [json.loads(ws.recv(timeout=5))]
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            try:
                frames.append(json.loads(ws.recv(timeout=left)))
            except TimeoutError:
                break
    return frames[1:]


def test_frames_follow_arrivals_capped_at_the_rate(tmp_path: Path, peers: list[MavlinkPeer]) -> None:
    """Frames go out when telemetry arrives, at most telemetry_rate_hz a second: two peers at
    20 Hz make 40 arrivals a second, a cap of 5 Hz lets at most 5 frames a second through,
    each with the newer positions."""
    with ServedApp(create_app(make_settings(tmp_path, peers, telemetry_rate_hz=5.0), token=TOKEN)) as served:
        wait_until(lambda: aircraft(served, 2)["x_m"] is not None, what="a position")
        frames = frames_in(served.ws_url, 3.0)
    assert 10 <= len(frames) <= 16  # 5 Hz for 3 s, give or take the first gap
    gaps = [b["unix_s"] - a["unix_s"] for a, b in itertools.pairwise(frames)]  # type: ignore[operator]
    assert min(gaps) >= 0.19  # 1/5 s, less the clock's jitter
    xs = [f["aircraft"][0]["x_m"] for f in frames]  # type: ignore[index]
    assert xs == sorted(xs) and xs[-1] > xs[0]


def test_without_telemetry_frames_still_come_once_a_second(tmp_path: Path) -> None:
    """No aircraft answers (nothing listens on its port): nothing arrives, yet a frame comes
    every second so a client sees the links go unhealthy and the ages grow."""
    closed = free_socket()  # bound, never listening: every connect is refused
    settings = make_settings(tmp_path, [], telemetry_rate_hz=50.0)
    settings.aircraft = [AircraftEndpoint(id=1, port=closed.getsockname()[1])]
    with ServedApp(create_app(settings, token=TOKEN)) as served:
        frames = frames_in(served.ws_url, 3.5)
    closed.close()
    assert 2 <= len(frames) <= 4  # 1 Hz, not the 50 Hz cap
    assert all(not f["aircraft"][0]["link"]["connected"] for f in frames)  # type: ignore[index]


def test_mutating_routes_need_the_token(served: ServedApp) -> None:
    body = {"formation": {"shape": "v", "spacing_m": 100}}
    url = f"{served.url}/api/commands/formation"
    assert httpx.post(url, json=body).status_code == 401
    wrong = httpx.post(url, json=body, headers={"Authorization": "Bearer nope"})
    assert wrong.status_code == 401 and wrong.headers["www-authenticate"] == "Bearer"
    assert httpx.post(url, json=body, headers={"Authorization": f"Basic {TOKEN}"}).status_code == 401
    assert httpx.post(f"{served.url}/api/scenarios", content=SCENARIO_YAML).status_code == 401
    accepted = httpx.post(url, json=body, headers=AUTH)
    assert accepted.status_code == 202, accepted.text
    command = httpx.get(f"{served.url}/api/commands/{accepted.json()['id']}").json()
    # no swarm bus is wired: the command is stored and fails as undelivered, never faked as sent
    assert command["status"] == "failed"
    assert command["reason"].startswith("not delivered: the ground station has no swarm bus")
    assert command["body"] == {
        "formation": {"shape": "v", "spacing_m": 100.0, "half_angle_deg": 45.0, "assignment": "optimal"}
    }


def test_oversized_bodies_get_413(served: ServedApp) -> None:
    big = b"x" * (300 * 1024)
    response = httpx.post(f"{served.url}/api/scenarios", content=big, headers=AUTH)
    assert response.status_code == 413
    # a chunked body without Content-Length is counted as it streams
    chunks = (b"y" * 65536 for _ in range(8))
    streamed = httpx.post(f"{served.url}/api/commands/drop", content=chunks, headers=AUTH)
    assert streamed.status_code == 413


@pytest.mark.parametrize(
    ("route", "body", "field"),
    [
        ("formation", {"formation": {"shape": "v", "spacing_m": -5}}, ["body", "formation", "spacing_m"]),
        ("formation", {"formation": {"shape": "star", "spacing_m": 5}}, ["body", "formation", "shape"]),
        ("drop", {"aircraft": [0]}, ["body", "aircraft", 0]),
        ("avoid", {"area": {"center": [0, 0], "length_m": 1, "width_m": 1}}, ["body", "reform"]),
        ("avoid", {"area": {"center": [0], "length_m": 1, "width_m": 1}}, ["body", "area", "center", 1]),
        ("formation", {"formation": {"shape": "custom"}}, ["body", "formation"]),
        ("faults", {"loss": 2}, ["body", "loss"]),
        ("faults", {"los": 0.1}, ["body", "los"]),
        ("faults", {"topology": "range"}, ["body"]),  # a range limit needs its range
    ],
)
def test_bad_command_bodies_get_422_naming_the_field(
    served: ServedApp, route: str, body: dict[str, object], field: list[object]
) -> None:
    response = httpx.post(f"{served.url}/api/commands/{route}", json=body, headers=AUTH)
    assert response.status_code == 422
    assert field in [e["loc"] for e in response.json()["detail"]]


def test_non_finite_command_numbers_get_422(served: ServedApp) -> None:
    raw = b'{"formation": {"shape": "v", "spacing_m": Infinity}}'
    response = httpx.post(
        f"{served.url}/api/commands/formation",
        content=raw,
        headers={**AUTH, "Content-Type": "application/json"},
    )
    assert response.status_code == 422
    error = response.json()["detail"][0]
    assert error["loc"] == ["body", "formation", "spacing_m"] and "finite" in error["msg"]


def test_bad_scenarios_get_422_naming_the_field(served: ServedApp) -> None:
    url = f"{served.url}/api/scenarios"
    yaml_headers = {**AUTH, "Content-Type": "application/yaml"}
    bad_lat = SCENARIO_YAML.replace("lat: 47.0", "lat: 147.0")
    response = httpx.post(url, content=bad_lat, headers=yaml_headers)
    assert response.status_code == 422 and ["body", "origin", "lat"] in [
        e["loc"] for e in response.json()["detail"]
    ]
    unknown_id = SCENARIO_YAML + "  - {command: drop, aircraft: [7]}\n"
    response = httpx.post(url, content=unknown_id, headers=yaml_headers)
    assert response.status_code == 422 and "timeline.2.aircraft" in response.json()["detail"][0]["msg"]
    not_finite = SCENARIO_YAML.replace("speed_mps: 30", "speed_mps: .inf")
    response = httpx.post(url, content=not_finite, headers=yaml_headers)
    assert response.status_code == 422 and response.json()["detail"][0]["loc"] == [
        "body",
        "aircraft",
        "speed_mps",
    ]
    broken = httpx.post(url, content="name: [unclosed", headers=yaml_headers)
    assert broken.status_code == 422 and "YAML" in broken.json()["detail"][0]["msg"]
    not_json = httpx.post(url, content=b"\xff\xfe", headers={**AUTH, "Content-Type": "application/json"})
    assert not_json.status_code == 422
    a_list = httpx.post(url, json=[1, 2], headers=AUTH)
    assert a_list.status_code == 422 and a_list.json()["detail"][0]["loc"] == ["body"]


def test_scenarios_and_commands_survive_a_restart(tmp_path: Path, peers: list[MavlinkPeer]) -> None:
    settings = make_settings(tmp_path, peers)
    with ServedApp(create_app(settings, token=TOKEN)) as served:
        created = httpx.post(
            f"{served.url}/api/scenarios",
            content=SCENARIO_YAML,
            headers={**AUTH, "Content-Type": "text/yaml"},
        )
        assert created.status_code == 201, created.text
        scenario_id = created.json()["id"]
        started = httpx.post(f"{served.url}/api/scenarios/{scenario_id}/start", headers=AUTH)
        assert started.status_code == 202, started.text
        drop = httpx.post(f"{served.url}/api/commands/drop", json={"aircraft": [2]}, headers=AUTH).json()
        assert httpx.post(f"{served.url}/api/scenarios/nope/start", headers=AUTH).status_code == 404
    with ServedApp(create_app(settings, token=TOKEN)) as served:
        listed = httpx.get(f"{served.url}/api/scenarios").json()
        assert [s["id"] for s in listed] == [scenario_id]
        stored = httpx.get(f"{served.url}/api/scenarios/{scenario_id}").json()
        assert stored["name"] == "api-test" and len(stored["started_unix_s"]) == 1
        assert stored["scenario"]["timeline"][1]["obstacles"] == [
            {"center": [3000.0, 7000.0], "radius_m": 500.0}
        ]
        start_command = httpx.get(f"{served.url}/api/commands/{started.json()['command_id']}").json()
        assert start_command["kind"] == "start" and start_command["scenario_id"] == scenario_id
        assert httpx.get(f"{served.url}/api/commands/{drop['id']}").json()["body"] == {
            "aircraft": [2],
            "at_s": 0.0,
        }
        assert httpx.get(f"{served.url}/api/scenarios/missing").status_code == 404
    journal = (tmp_path / "gcs.sqlite3-wal").exists() or (tmp_path / "gcs.sqlite3").exists()
    assert journal


def test_link_reconnects_and_tlog_is_readable(tmp_path: Path, peers: list[MavlinkPeer]) -> None:
    with ServedApp(create_app(make_settings(tmp_path, peers), token=TOKEN)) as served:
        wait_until(lambda: aircraft(served, 1)["link"]["messages"] > 10, what="messages")
        peers[0].drop_connection()
        wait_until(lambda: aircraft(served, 1)["link"]["connects"] >= 2, what="a reconnect")
        assert aircraft(served, 1)["link"]["disconnects"] >= 1
        wait_until(lambda: aircraft(served, 1)["link"]["connected"], what="link up again")
        metrics = httpx.get(f"{served.url}/metrics")
        assert metrics.headers["content-type"].startswith("text/plain")
        assert 'gcs_mavlink_link_up{aircraft="1"} 1' in metrics.text
        assert 'gcs_mavlink_reconnects_total{aircraft="1"} 1' in metrics.text
        assert "# TYPE gcs_mavlink_messages_total counter" in metrics.text
    # shut down: the lifespan closed the tlogs, so every record is on disk
    log = mavutil.mavlink_connection(str(tmp_path / "tlogs" / "aircraft-1.tlog"))
    types = set()
    while (message := log.recv_match()) is not None:
        types.add(message.get_type())
        assert message.get_srcSystem() == 1
    log.close()
    assert {"HEARTBEAT", "GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD"} <= types


def test_slow_websocket_client_is_dropped_and_others_keep_up(
    tmp_path: Path, peers: list[MavlinkPeer]
) -> None:
    # 80 more aircraft whose TCP connects complete in a listen backlog that never answers:
    # their (empty) rows make each frame ~50 kB, so a non-reading client falls behind in seconds.
    silent = free_socket()
    silent.listen(128)
    settings = make_settings(tmp_path, peers, telemetry_rate_hz=100.0, ws_queue_frames=25)
    settings.aircraft += [AircraftEndpoint(id=i, port=silent.getsockname()[1]) for i in range(3, 83)]
    with ServedApp(create_app(settings, token=TOKEN)) as served:
        slow = socket.create_connection(("127.0.0.1", served.port))
        slow.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        slow.sendall(
            f"GET /api/telemetry?token={TOKEN} HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n".encode()
            + b"Connection: Upgrade\r\n"
            b"Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n"
        )  # a WebSocket client that never reads
        with connect(f"{served.ws_url}/api/telemetry?token={TOKEN}", open_timeout=5, max_size=None) as fast:
            seqs: list[int] = []

            def dropped() -> bool:
                seqs.append(json.loads(fast.recv(timeout=5))["seq"])
                health = httpx.get(f"{served.url}/healthz").json()
                return health["ws_clients"] == 1 and served_drops(served) >= 1

            wait_until(dropped, 60, "the slow client to be dropped")
            for _ in range(20):
                seqs.append(json.loads(fast.recv(timeout=5))["seq"])
        slow.close()
    silent.close()
    assert seqs == sorted(seqs) and seqs[-1] - seqs[0] >= 20


def served_drops(served: ServedApp) -> int:
    text = httpx.get(f"{served.url}/metrics").text
    line = next(x for x in text.splitlines() if x.startswith("gcs_ws_clients_dropped_total"))
    return int(float(line.split()[1]))
