"""Log downloads: GET /api/aircraft/{id}/tlog, GET /api/tlogs.zip and a command's tlog links.

The walk that cuts a tlog (vehicle.mavlink.tlog_read) is tested on bytes built here: intervals,
a partial last record, a partial record mid-file (a crash, then the restart appending), chunked
reading and a rotated set. The routes run on the real app under uvicorn, connected to fake
MAVLink aircraft (gcs_support.MavlinkPeer), so the ground station writes and rotates real
tlogs; downloads are parsed with pymavlink and checked with MAVProxy's mavlogdump.
"""

from __future__ import annotations

import io
import subprocess
import sys
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlsplit

import httpx
import pytest
import schemathesis
from conftest import examples
from gcs_support import ORIGIN_LAT, ORIGIN_LON, MavlinkPeer, ServedApp, free_socket, wait_until
from hypothesis import HealthCheck, settings
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from companion.net.commands import Order
from gcs.app import create_app
from gcs.settings import AircraftEndpoint, GcsSettings, Origin
from vehicle.mavlink.signing import Signer, SigningClock
from vehicle.mavlink.tlog import RotatingTlog
from vehicle.mavlink.tlog_read import (
    MAX_STAMP_S,
    STAMP,
    TlogCut,
    cut,
    read_interval,
    stamp_us,
    tlog_files,
    walk,
)

TOKEN = "logs-token-not-secret"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
TYPES = {"HEARTBEAT", "GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD"}
MAX_BYTES = 4096  # the least tlog_max_bytes: the peers' ~3 kB/s rotate a file every second or so
MAVLOGDUMP = Path(sys.executable).parent / "mavlogdump.py"
# the log routes of the app's own OpenAPI, fuzzed against a ground station that has tlogs (the
# schemathesis test of every route runs one without aircraft, where these routes only say 404)
LOG_ROUTES = schemathesis.openapi.from_dict(create_app(GcsSettings(), token=TOKEN).openapi()).include(
    path_regex="tlog"
)


# ---------------------------------------------------------------------- records built here
def frames(system_id: int = 7) -> list[bytes]:
    """A few different MAVLink 2 frames (and one MAVLink 1), as a vehicle sends them."""
    mav = mavlink2.MAVLink(None, system_id, 1)
    messages = [
        mav.heartbeat_encode(mavlink2.MAV_TYPE_FIXED_WING, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 15, 4),
        mav.global_position_int_encode(1000, 470000000, 80000000, 300000, 300000, 0, 3000, 0, 9000),
        mav.attitude_encode(1000, 0.0, 0.05, 1.5, 0.0, 0.0, 0.0),
        mav.vfr_hud_encode(30.0, 30.0, 90, 55, 300.0, 0.0),
        mav.statustext_encode(6, b"tlog test"),
    ]
    out = [bytes(m.pack(mav)) for m in messages]
    out.append(bytes(mav.heartbeat_encode(1, 3, 0, 0, 4).pack(mav, force_mavlink1=True)))
    return out


def record(unix_s: float, frame: bytes) -> bytes:
    return STAMP.pack(stamp_us(unix_s)) + frame


def log_of(stamps_s: list[float]) -> tuple[bytes, list[bytes]]:
    """A tlog with one record per stamp (the frames in turn), and its records."""
    kinds = frames()
    records = [record(t, kinds[i % len(kinds)]) for i, t in enumerate(stamps_s)]
    return b"".join(records), records


def stamps_of(data: bytes) -> list[int]:
    records, _ = walk(data, final=True)
    assert sum(end - start for _, start, end in records) == len(data), "not whole records back to back"
    return [stamp for stamp, _, _ in records]


def test_frames_are_what_a_tlog_holds() -> None:
    kinds = frames()
    assert kinds[-1][0] == 0xFE and all(f[0] == 0xFD for f in kinds[:-1])


def test_cut_keeps_the_records_stamped_in_the_interval_both_ends_included() -> None:
    stamps = [1_700_000_000.0 + 0.5 * i for i in range(20)]
    data, records = log_of(stamps)
    assert cut(data) == data
    inside = cut(data, stamp_us(stamps[4]), stamp_us(stamps[9]))
    assert inside == b"".join(records[4:10])
    assert cut(data, stamp_us(stamps[4] + 0.1), stamp_us(stamps[9] - 0.1)) == b"".join(records[5:9])
    assert cut(data, start_us=stamp_us(stamps[15])) == b"".join(records[15:])
    assert cut(data, end_us=stamp_us(stamps[2])) == b"".join(records[:3])
    assert cut(data, stamp_us(stamps[-1] + 1)) == b""


def test_stamps_out_of_order_are_cut_one_by_one() -> None:
    """A wall clock stepped back: each record is judged on its own stamp, none assumed sorted."""
    data, records = log_of([10.0, 20.0, 5.0, 15.0, 30.0])
    assert cut(data, stamp_us(9.0), stamp_us(21.0)) == records[0] + records[1] + records[3]


@pytest.mark.parametrize("keep", range(1, 40))
def test_a_partial_last_record_is_dropped_never_an_error(keep: int) -> None:
    data, _ = log_of([100.0, 101.0, 102.0])
    last = record(103.0, frames()[1])
    assert keep < len(last)
    cutter = TlogCut()
    out = cutter.feed(data + last[:keep]) + cutter.finish()
    assert out == data
    assert cutter.records == 3 and cutter.dropped_bytes == keep


def test_a_partial_record_mid_file_is_skipped_and_the_rest_kept() -> None:
    """A ground station killed mid-write, and the restarted one appending to the same file."""
    _, records = log_of([1.0, 2.0, 3.0, 4.0, 5.0])
    for keep in range(1, len(records[1])):
        broken = records[0] + records[1][:keep] + b"".join(records[2:])
        cutter = TlogCut()
        assert cutter.feed(broken) + cutter.finish() == records[0] + b"".join(records[2:]), keep
        assert cutter.dropped_bytes == keep
    junk = records[0] + b"\xfd\xff" * 40 + records[1]
    assert cut(junk) == records[0] + records[1]


def test_signed_frames_are_records_too() -> None:
    signer = Signer(bytes(32), SigningClock(1_700_000_000.0))
    signed = signer.sign_frame(frames()[1])
    assert signed[2] & 1 and len(signed) == len(frames()[1]) + 13
    data = record(1.0, signed) + record(2.0, frames()[0])
    assert cut(data) == data


@pytest.mark.parametrize("chunk", [1, 7, 64, 289, 100_000])
def test_chunks_of_any_size_cut_as_the_whole(chunk: int) -> None:
    data, _ = log_of([50.0 + 0.01 * i for i in range(200)])
    broken = data[:1000] + data[1010:] + data[:25]  # a partial record inside, one at the end
    expected = cut(broken, stamp_us(50.3), stamp_us(51.5))
    out = b"".join(read_interval([(io.BytesIO(broken), len(broken))], stamp_us(50.3), stamp_us(51.5), chunk))
    assert out == expected and out
    assert stamps_of(out) == sorted(stamps_of(out))


def test_a_rotated_set_reads_oldest_first_as_one_tlog(tmp_path: Path) -> None:
    tlog = RotatingTlog(tmp_path, 7, max_bytes=600, keep_files=3)
    kinds = frames()
    written = [1000.0 + 0.1 * i for i in range(200)]
    for i, t in enumerate(written):
        tlog.write(kinds[i % len(kinds)], t)
    tlog.close()
    (tmp_path / "aircraft-7.tlog.bak").write_bytes(b"not a rotation")
    (tmp_path / "aircraft-17.tlog").write_bytes(record(1.0, kinds[0]))  # another aircraft's
    files = tlog_files(tmp_path, 7)
    assert [p.name for p in files] == [f"aircraft-7.tlog{suffix}" for suffix in (".3", ".2", ".1", "")]
    assert list(reversed(files)) == tlog.files()  # the writer's own view, newest first
    opened = [(p.open("rb"), p.stat().st_size) for p in files]
    try:
        data = b"".join(read_interval(opened))
    finally:
        for file, _ in opened:
            file.close()
    got = stamps_of(data)
    assert got == [stamp_us(t) for t in written[-len(got) :]]  # the newest records, none lost between files
    assert len(got) > 40
    assert tlog_files(tmp_path / "missing", 7) == []


def test_a_partial_last_record_of_a_rotated_file_is_not_joined_with_the_next(tmp_path: Path) -> None:
    data, records = log_of([1.0, 2.0, 3.0])
    older = data + records[0][:20]
    sources = [(io.BytesIO(older), len(older)), (io.BytesIO(data), len(data))]
    assert b"".join(read_interval(sources)) == data + data


# ---------------------------------------------------------------------- the routes, served
def make_settings(data_dir: Path, endpoints: list[AircraftEndpoint]) -> GcsSettings:
    return GcsSettings(
        data_dir=data_dir,
        aircraft=endpoints,
        origin=Origin(lat=ORIGIN_LAT, lon=ORIGIN_LON, alt_m=0.0),
        reconnect_min_s=0.05,
        reconnect_max_s=0.2,
        tlog_max_bytes=MAX_BYTES,
        tlog_keep_files=3,
    )


class AcceptingSink:
    """A swarm bus that takes every order and never answers: a sent command stays open."""

    name = "accepting"

    def send(self, order: Order) -> str | None:
        return None


@pytest.fixture(scope="module")
def peers() -> Iterator[dict[int, MavlinkPeer]]:
    with MavlinkPeer(7) as seven, MavlinkPeer(3) as three:
        yield {3: three, 7: seven}


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory, peers: dict[int, MavlinkPeer]) -> Iterator[ServedApp]:
    """Aircraft 3 and 7 streaming, 5 configured on a port nobody answers (no tlog ever)."""
    silent = free_socket()
    endpoints = [AircraftEndpoint(id=i, port=p.port) for i, p in peers.items()]
    endpoints.append(AircraftEndpoint(id=5, port=silent.getsockname()[1]))
    data_dir = tmp_path_factory.mktemp("gcs-logs")
    with ServedApp(create_app(make_settings(data_dir, endpoints), AcceptingSink(), TOKEN)) as app:
        tlogs = data_dir / "tlogs"
        wait_until(lambda: (tlogs / "aircraft-7.tlog.2").exists(), 30, "aircraft 7's tlog to rotate twice")
        wait_until(lambda: (tlogs / "aircraft-3.tlog.1").exists(), 30, "aircraft 3's tlog to rotate")
        yield app
    silent.close()


def parse_tlog(path: Path) -> list[Any]:
    """Every message pymavlink reads from a .tlog file (each with its `_timestamp`)."""
    log = mavutil.mavlink_connection(str(path))
    messages = []
    try:
        while (message := log.recv_match()) is not None:
            messages.append(message)
    finally:
        log.close()
    return messages


def download(served: ServedApp, path: str, tmp_path: Path, name: str, **params: float) -> list[Any]:
    response = httpx.get(f"{served.url}{path}", params=params or None, headers=AUTH, timeout=30)
    assert response.status_code == 200, response.text
    assert response.headers["content-type"] == "application/octet-stream"
    file = tmp_path / name
    file.write_bytes(response.content)
    stamps_of(response.content)  # whole records back to back
    return parse_tlog(file)


def check_as_sent(messages: list[Any], peer: MavlinkPeer) -> None:
    """What the peer sent: its system id, every type, positions along its track, stamps in order."""
    assert messages
    assert {m.get_type() for m in messages} >= TYPES
    assert {m.get_srcSystem() for m in messages} == {peer.aircraft_id}
    stamps = [m._timestamp for m in messages]
    assert stamps == sorted(stamps)
    for m in messages:
        if m.get_type() == "GLOBAL_POSITION_INT":
            lat, lon = peer.position(m.time_boot_ms / 1000)
            assert abs(m.lat * 1e-7 - lat) < 2e-6 and abs(m.lon * 1e-7 - lon) < 2e-6
            assert (m.vx, m.vy) == (0, int(peer.speed_mps * 100))  # east


def test_tlog_download_is_the_rotated_files_as_one_tlog(
    served: ServedApp, peers: dict[int, MavlinkPeer], tmp_path: Path
) -> None:
    response = httpx.get(f"{served.url}/api/aircraft/7/tlog", headers=AUTH, timeout=30)
    assert response.status_code == 200
    assert response.headers["content-disposition"] == 'attachment; filename="aircraft-7.tlog"'
    assert len(response.content) > 1.5 * MAX_BYTES  # the rotated files too, not the current one alone
    messages = download(served, "/api/aircraft/7/tlog", tmp_path, "aircraft-7.tlog")
    check_as_sent(messages, peers[7])
    span_s = messages[-1]._timestamp - messages[0]._timestamp
    assert span_s > 1.0
    check_as_sent(download(served, "/api/aircraft/3/tlog", tmp_path, "aircraft-3.tlog"), peers[3])


def test_tlog_cut_to_an_interval(served: ServedApp, peers: dict[int, MavlinkPeer], tmp_path: Path) -> None:
    whole = download(served, "/api/aircraft/7/tlog", tmp_path, "whole.tlog")
    stamps = [m._timestamp for m in whole]
    start_s, end_s = stamps[len(stamps) // 2], stamps[-1] - 0.3
    assert start_s < end_s
    part = download(served, "/api/aircraft/7/tlog", tmp_path, "part.tlog", start_s=start_s, end_s=end_s)
    check_as_sent(part, peers[7])
    got = [m._timestamp for m in part]
    assert all(start_s - 1e-6 <= t <= end_s + 1e-6 for t in got)
    assert len(got) == sum(start_s - 1e-6 <= t <= end_s + 1e-6 for t in stamps)  # every one of them
    since = download(served, "/api/aircraft/7/tlog", tmp_path, "since.tlog", start_s=end_s)
    assert since and all(m._timestamp >= end_s - 1e-6 for m in since)
    empty = httpx.get(f"{served.url}/api/aircraft/7/tlog", params={"end_s": 1.0}, headers=AUTH)
    assert empty.status_code == 200 and empty.content == b""


def test_mavlogdump_reads_a_download(served: ServedApp, tmp_path: Path) -> None:
    response = httpx.get(f"{served.url}/api/aircraft/7/tlog", headers=AUTH, timeout=30)
    file = tmp_path / "aircraft-7.tlog"
    file.write_bytes(response.content)
    assert MAVLOGDUMP.exists()
    done = subprocess.run(
        [sys.executable, str(MAVLOGDUMP), str(file)], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr[-2000:]
    lines = done.stdout.splitlines()
    for kind in TYPES:
        assert any(f"{kind} {{" in line for line in lines), kind
    assert len(lines) > 100


def test_zip_holds_one_parsable_member_per_aircraft_with_a_tlog(
    served: ServedApp, peers: dict[int, MavlinkPeer], tmp_path: Path
) -> None:
    response = httpx.get(f"{served.url}/api/tlogs.zip", headers=AUTH, timeout=30)
    assert response.status_code == 200
    assert response.headers["content-type"] == "application/zip"
    assert response.headers["content-disposition"] == 'attachment; filename="tlogs.zip"'
    with zipfile.ZipFile(io.BytesIO(response.content)) as archive:
        assert archive.testzip() is None
        assert archive.namelist() == ["aircraft-3.tlog", "aircraft-7.tlog"]  # 5 never wrote one
        for ident in (3, 7):
            file = tmp_path / f"zip-{ident}.tlog"
            file.write_bytes(archive.read(f"aircraft-{ident}.tlog"))
            check_as_sent(parse_tlog(file), peers[ident])
    whole = [m._timestamp for m in parse_tlog(tmp_path / "zip-7.tlog")]
    start_s, end_s = whole[len(whole) // 2], whole[-1]
    cut_zip = httpx.get(
        f"{served.url}/api/tlogs.zip", params={"start_s": start_s, "end_s": end_s}, headers=AUTH, timeout=30
    )
    assert cut_zip.status_code == 200
    with zipfile.ZipFile(io.BytesIO(cut_zip.content)) as archive:
        for ident in (3, 7):
            file = tmp_path / f"cut-{ident}.tlog"
            file.write_bytes(archive.read(f"aircraft-{ident}.tlog"))
            messages = parse_tlog(file)
            assert messages and all(start_s - 1e-6 <= m._timestamp <= end_s + 1e-6 for m in messages)


@pytest.mark.parametrize("path", ["/api/aircraft/7/tlog", "/api/tlogs.zip"])
def test_logs_need_the_token(served: ServedApp, path: str) -> None:
    for headers in ({}, {"Authorization": "Bearer wrong"}, {"Authorization": f"Basic {TOKEN}"}):
        response = httpx.get(f"{served.url}{path}", headers=headers)
        assert response.status_code == 401, headers
        assert response.headers["www-authenticate"] == "Bearer"
    bad_query = httpx.get(f"{served.url}{path}", params={"start_s": "nan"})
    assert bad_query.status_code == 401  # the token first: a bad query tells a stranger nothing


def test_unknown_aircraft_and_no_tlog_are_404(served: ServedApp) -> None:
    unknown = httpx.get(f"{served.url}/api/aircraft/9/tlog", headers=AUTH)
    assert unknown.status_code == 404 and unknown.json() == {"detail": "aircraft 9 is not configured"}
    silent = httpx.get(f"{served.url}/api/aircraft/5/tlog", headers=AUTH)
    assert silent.status_code == 404 and silent.json() == {"detail": "aircraft 5 has no tlog yet"}


@pytest.mark.parametrize("path", ["/api/aircraft/7/tlog", "/api/tlogs.zip"])
@pytest.mark.parametrize(
    ("params", "field"),
    [
        ({"start_s": "nan"}, "start_s"),
        ({"start_s": "inf"}, "start_s"),
        ({"end_s": "-Infinity"}, "end_s"),
        ({"start_s": "-1"}, "start_s"),
        ({"end_s": "1e300"}, "end_s"),
        ({"start_s": "soon"}, "start_s"),
        ({"start_s": "20", "end_s": "10"}, "end_s"),
    ],
)
def test_bad_interval_values_are_422_naming_the_field(
    served: ServedApp, path: str, params: dict[str, str], field: str
) -> None:
    response = httpx.get(f"{served.url}{path}", params=params, headers=AUTH)
    assert response.status_code == 422, response.text
    assert [e["loc"] for e in response.json()["detail"]] == [["query", field]]


def test_bad_aircraft_id_is_422(served: ServedApp) -> None:
    for ident in ("0", "251", "seven"):
        response = httpx.get(f"{served.url}/api/aircraft/{ident}/tlog", headers=AUTH)
        assert response.status_code in (404, 422), ident  # "seven" matches no :int route at all
    assert httpx.get(f"{served.url}/api/aircraft/0/tlog", headers=AUTH).status_code == 422


def test_zip_is_404_when_no_aircraft_has_a_tlog(tmp_path: Path) -> None:
    silent = free_socket()
    settings = make_settings(tmp_path, [AircraftEndpoint(id=1, port=silent.getsockname()[1])])
    with ServedApp(create_app(settings, token=TOKEN)) as app:
        response = httpx.get(f"{app.url}/api/tlogs.zip", headers=AUTH)
        assert response.status_code == 404 and response.json() == {"detail": "no aircraft has a tlog yet"}
    silent.close()


def test_a_command_links_its_members_tlogs_of_its_interval(
    served: ServedApp, peers: dict[int, MavlinkPeer], tmp_path: Path
) -> None:
    posted = httpx.post(f"{served.url}/api/commands/hold", headers=AUTH)
    assert posted.status_code == 202, posted.text
    ident = posted.json()["id"]
    listed = next(c for c in httpx.get(f"{served.url}/api/commands").json() if c["id"] == ident)
    detail = httpx.get(f"{served.url}/api/commands/{ident}").json()
    assert set(detail) == set(listed) | {"interval", "tlogs"}  # every field as before, two added
    same = set(listed) - {"separation", "updated_unix_s"}  # the one route's own, and the clock
    assert {k: detail[k] for k in same} == {k: listed[k] for k in same}
    assert detail["status"] == "sent"  # on the bus, no member has answered: not final
    assert detail["interval"] == {"start_s": detail["created_unix_s"], "end_s": None}
    assert set(detail["tlogs"]) == {"3", "5", "7"}  # every swarm member
    link = urlsplit(detail["tlogs"]["7"])
    assert link.path == "/api/aircraft/7/tlog"
    assert parse_qs(link.query) == {"start_s": [repr(detail["created_unix_s"])]}
    wait_until(lambda: httpx.get(f"{served.url}{detail['tlogs']['7']}", headers=AUTH).content, what="records")
    since = download(served, detail["tlogs"]["7"], tmp_path, "since-command.tlog")
    assert all(m._timestamp >= detail["created_unix_s"] - 1e-6 for m in since)

    assert httpx.post(f"{served.url}/api/commands/rtl", headers=AUTH).status_code == 202  # preempts it
    ended = httpx.get(f"{served.url}/api/commands/{ident}").json()
    assert ended["status"] == "superseded"
    assert set(httpx.get(f"{served.url}/api/commands").json()[0]) == set(listed)  # the list as it was
    assert ended["interval"] == {"start_s": ended["created_unix_s"], "end_s": ended["updated_unix_s"]}
    query = parse_qs(urlsplit(ended["tlogs"]["3"]).query)
    assert query == {"start_s": [repr(ended["created_unix_s"])], "end_s": [repr(ended["updated_unix_s"])]}
    part = httpx.get(f"{served.url}{ended['tlogs']['3']}", headers=AUTH)
    assert part.status_code == 200
    file = tmp_path / "command-3.tlog"
    file.write_bytes(part.content)
    lo, hi = ended["created_unix_s"], ended["updated_unix_s"]
    assert all(lo - 1e-6 <= m._timestamp <= hi + 1e-6 for m in parse_tlog(file))
    assert httpx.get(f"{served.url}/api/commands/999999").status_code == 404


@LOG_ROUTES.parametrize()
@settings(max_examples=examples(25), deadline=None, suppress_health_check=list(HealthCheck))
def test_log_routes_keep_to_their_schema_with_tlogs(case: schemathesis.Case, served: ServedApp) -> None:
    """No 500s, documented status codes and content types, also when a download is served."""
    not_applicable = [schemathesis.checks.positive_data_acceptance]  # an end before the start is a 422
    case.call_and_validate(base_url=served.url, headers=AUTH, excluded_checks=not_applicable)


@pytest.mark.parametrize("query", [{}, {"start_s": 1.0}, {"start_s": 0, "end_s": MAX_STAMP_S}])
def test_a_served_tlog_keeps_to_the_schema(served: ServedApp, query: dict[str, float]) -> None:
    """The fuzzing rarely picks a configured id: a 200 download checked against the schema too."""
    operation = LOG_ROUTES["/api/aircraft/{aircraft_id}/tlog"]["GET"]
    case = operation.Case(path_parameters={"aircraft_id": 7}, query=query)
    response = case.call_and_validate(base_url=served.url, headers=AUTH)
    assert response.status_code == 200 and response.content
