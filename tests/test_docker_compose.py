"""`docker-compose up` of a 4-aircraft swarm on a real Docker engine, driven from the host.

The image is built from the repository's Dockerfile on a debootstrapped Debian base with
wheels built on the host (tests/docker_engine.py says why), the compose file is `swarm compose
-n 4 --mavlink-signing` (the generator of the committed 12-aircraft file), and the swarm runs at 10x on
its own compose network: every container must turn healthy, the ground station must start
the assembly by itself, a formation switch posted over REST must complete with the V held
(positions read over each vehicle's MAVLink TCP port published on the host, with pymavlink),
and `GET /api/aircraft` must agree with MAVLink. A console listening on the host's UDP 14550,
as QGroundControl does, must hear every aircraft and, as every vehicle requires MAVLink signing
(companions and the ground station sign), get an answer only when signed, from the aircraft it
addresses.
Afterwards the project is taken down, the images removed and our dockerd stopped; nothing of
it may be left.
"""

from __future__ import annotations

import os
import socket
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from conftest import FRAME, SPEEDUP, check_formation
from consoles import UdpConsole, answers, mavproxy
from docker_engine import (
    REPO,
    Engine,
    build_wheels,
    debootstrap_base,
    missing_tools,
    private_engine,
    served,
)
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from swarm.up_plan import vehicle_ports
from vehicle.mavlink.signing import key_from_passphrase
from vehicle.params import PARAM_SPECS
from vehicle.ports import GCS_HTTP_PORT

pytestmark = pytest.mark.docker
TOKEN = "compose-test-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
PROJECT = "fwswarmtest"
BASE_TAG = "fixedwing-swarm-test-base:bookworm"
IMAGE_TAG = "fixedwing-swarm:compose-test"
GCS_URL = f"http://127.0.0.1:{GCS_HTTP_PORT}"
N = int(os.environ.get("SWARM_COMPOSE_TEST_AIRCRAFT", "4"))  # 12: the default swarm (docs/docker.md)
SLOWER = max(1.0, N / 4) * max(1.0, 10.0 / SPEEDUP)  # waits grow with the swarm, and at a slower clock
MAVLINK_PASSPHRASE = "compose-test-mavlink-passphrase"


def _need_tools() -> None:
    missing = missing_tools()
    if missing:
        message = f"the compose test needs {', '.join(missing)} (.ci/run installs them)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)


@pytest.fixture(scope="module")
def engine(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Engine]:
    _need_tools()
    root = tmp_path_factory.mktemp("docker")
    with private_engine(root) as running:
        yield running


@pytest.fixture(scope="module")
def image(engine: Engine, tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    work = tmp_path_factory.mktemp("image")
    debootstrap_base(engine, BASE_TAG, work)
    wheels = work / "wheels"
    build_wheels(sys.executable, wheels)
    with served(wheels) as url:
        engine.run(
            [
                "docker",
                "build",
                "-q",
                "--network",
                "host",
                "--build-arg",
                f"BASE_IMAGE={BASE_TAG}",
                "--build-arg",
                "PIP_NO_INDEX=1",
                "--build-arg",
                f"PIP_FIND_LINKS={url}",
                "-t",
                IMAGE_TAG,
                str(REPO),
            ],
            timeout_s=900,
        )
    yield IMAGE_TAG
    engine.run(["docker", "rmi", "-f", IMAGE_TAG, BASE_TAG])
    engine.run(["docker", "image", "prune", "-f"])
    assert engine.run(["docker", "images", "-q"]).split() == [], "images left behind"


@pytest.fixture
def qgc_socket() -> Iterator[socket.socket]:
    """UDP 14550 on every interface, bound before the swarm starts, as QGroundControl does."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind(("0.0.0.0", 14550))
    except OSError:
        sock.close()
        pytest.fail("udp 14550 is taken: a console is running on this machine")
    sock.settimeout(0.2)
    yield sock
    sock.close()


@pytest.fixture
def compose(
    engine: Engine, image: str, tmp_path: Path, qgc_socket: socket.socket
) -> Iterator[dict[str, Any]]:
    compose_file = tmp_path / "docker-compose.yml"
    key = tmp_path / "swarm.key"
    key.write_text("compose-test-swarm-key-0123456789\n")
    key.chmod(0o644)  # the containers' user (uid 10001) reads the bind-mounted secret
    passphrase = tmp_path / "mavlink-signing.key"
    passphrase.write_text(MAVLINK_PASSPHRASE + "\n")
    passphrase.chmod(0o644)
    compose_args = ["-n", str(N), "--mavlink-signing", "-o", str(compose_file)]
    made = engine.run([sys.executable, "-m", "swarm", "compose", *compose_args])
    assert f"{2 * N + 1} services" in made
    env = {
        "SWARM_IMAGE": image,
        "SWARM_SPEEDUP": str(SPEEDUP),  # SWARM_EPOCH left at the file's default, 0, as a user would
        "SWARM_KEY_FILE": str(key),
        "SWARM_MAVLINK_KEY_FILE": str(passphrase),
        "SWARM_GCS_TOKEN": TOKEN,
    }
    base = ["docker-compose", "-p", PROJECT, "-f", str(compose_file), "--project-directory", str(REPO)]
    run_env = Engine(engine.root, {**engine.env, **env})
    ctx = {"engine": run_env, "compose": base, "qgc": qgc_socket, "tmp": tmp_path, "t0": time.monotonic()}
    try:
        run_env.run([*base, "up", "-d", "--no-build"], timeout_s=600)
        yield ctx
    finally:
        ctx["logs"] = run_env.run([*base, "logs", "--no-color", "--tail", "40"], check=False)
        run_env.run([*base, "down", "--volumes", "--remove-orphans", "--timeout", "20"], timeout_s=180)
        left = run_env.run(["docker", "ps", "-aq", "--filter", f"label=com.docker.compose.project={PROJECT}"])
        assert left.split() == [], f"containers left behind: {left}"
        networks = run_env.run(["docker", "network", "ls", "-q", "--filter", f"name={PROJECT}"])
        assert networks.split() == [], f"networks left behind: {networks}"
        volumes = run_env.run(["docker", "volume", "ls", "-q", "--filter", f"name={PROJECT}"])
        assert volumes.split() == [], f"volumes left behind: {volumes}"


def wait_for(predicate: Callable[[], Any], timeout_s: float, what: str) -> Any:
    deadline = time.monotonic() + timeout_s
    while not (value := predicate()):
        assert time.monotonic() < deadline, f"timed out after {timeout_s} s waiting for {what}"
        time.sleep(0.5)
    return value


def health(ctx: dict[str, Any]) -> dict[str, str]:
    """Container name -> health status, for every container of the project."""
    engine: Engine = ctx["engine"]
    ids = engine.run(["docker", "ps", "-aq", "--filter", f"label=com.docker.compose.project={PROJECT}"])
    out = engine.run(["docker", "inspect", "--format", "{{.Name}} {{.State.Health.Status}}", *ids.split()])
    return dict(line.strip("/").split() for line in out.splitlines())


def command(client: httpx.Client, kind: str) -> dict[str, Any] | None:
    rows = client.get("/api/commands").json()
    assert all(c["status"] != "failed" for c in rows), rows
    return next((c for c in rows if c["kind"] == kind and c["status"] == "done"), None)


@pytest.mark.slow
def test_compose_swarm_switches_formation_over_rest_and_mavlink(compose: dict[str, Any]) -> None:
    try:
        fly(compose)
    except AssertionError as exc:
        logs = compose["engine"].run([*compose["compose"], "logs", "--no-color", "--tail", "30"], check=False)
        raise AssertionError(f"{exc}\n--- docker-compose logs\n{logs[-8000:]}") from None


def fly(ctx: dict[str, Any]) -> None:
    timings: dict[str, float] = {}

    def mark(what: str) -> None:
        timings[what] = round(time.monotonic() - ctx["t0"], 1)

    statuses = wait_for(
        lambda: (h := health(ctx)) and all(s == "healthy" for s in h.values()) and h,
        240 * SLOWER,
        "every container healthy",
    )
    assert len(statuses) == 2 * N + 1, statuses
    mark("healthy")
    console_on_the_host(ctx["qgc"])
    mark("console")
    with httpx.Client(base_url=GCS_URL, headers=AUTH, timeout=10) as client:
        assembly = wait_for(lambda: command(client, "assemble"), 240 * SLOWER, "the startup assembly")
        mark("assembled")
        scenarios = client.get("/api/scenarios").json()  # nobody posted one: the gcs autostarted it
        assert [s["name"] for s in scenarios] == [f"swarm-up-default-{N}"], scenarios
        assert assembly["scenario_id"] == scenarios[0]["id"], assembly

        switch = client.post("/api/commands/formation", json={"formation": {"shape": "v", "spacing_m": 100}})
        assert switch.status_code == 202, switch.text
        switch_id = switch.json()["id"]

        def switched() -> dict[str, Any] | None:
            record: dict[str, Any] = client.get(f"/api/commands/{switch_id}").json()
            assert record["status"] != "failed", record
            return record if record["status"] == "done" else None

        record = wait_for(switched, 180 * SLOWER, "the formation switch")
        mark("switched")
        assert record["comm_rounds"] >= 1 and record["metrics"]["reporting_aircraft"] == N, record
        check_formation(client, list(range(1, N + 1)), "v")  # pymavlink TCP to every host port

        rows = {r["id"]: r for r in client.get("/api/aircraft").json()}
        assert sorted(rows) == list(range(1, N + 1))
        assert all(r["mode"] == "AUTO" and r["armed"] and r["last_seen_s"] < 3 for r in rows.values()), rows
        mav = mavutil.mavlink_connection(f"tcp:127.0.0.1:{vehicle_ports(2)[0]}", source_system=254)
        try:
            heartbeat = mav.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
            position = mav.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=10)
        finally:
            mav.close()
        assert heartbeat is not None and heartbeat.get_srcSystem() == 2 and heartbeat.type == 1  # fixed wing
        assert position is not None
        x, y = FRAME.to_local(position.lat * 1e-7, position.lon * 1e-7)
        api = client.get("/api/aircraft/2").json()
        # both within a wall second or so of each other: at 10x and 30 m/s, under 600 m apart
        assert abs(api["x_m"] - x) < 600 and abs(api["y_m"] - y) < 600, (api, x, y)
        assert abs(api["alt_m"] - position.relative_alt / 1000) < 5
    mavproxy_on_the_host(ctx["tmp"])
    mark("mavproxy")
    print(f"compose timings, {N} aircraft, wall s from up: {timings}")


def mavproxy_on_the_host(state_dir: Path) -> None:
    """MAVProxy from the host, given the passphrase, loads aircraft 2's parameters."""
    console = mavproxy(f"tcp:127.0.0.1:{vehicle_ports(2)[0]}", state_dir, "log,param,signing,misc")
    try:
        console.expect(r"online system 2", 60.0)
        console.send(f"signing key {MAVLINK_PASSPHRASE}")
        console.expect(rf"Received {len(PARAM_SPECS)} parameters", 60.0)
    finally:
        console.close()


def console_on_the_host(sock: socket.socket) -> None:
    """Every aircraft pushes to the host's UDP 14550; over that link, a request without the
    signing key gets nothing, a signed one an answer from the aircraft it addresses only."""
    unsigned = UdpConsole(sock, system_id=254)
    heard: set[int] = set()
    deadline = time.monotonic() + 30.0
    while heard != set(range(1, N + 1)):
        assert time.monotonic() < deadline, f"heartbeats on the host's udp 14550 only from {sorted(heard)}"
        heard |= answers(unsigned.receive(1.0), "HEARTBEAT")
    request = mavlink2.MAVLink_command_long_message(  # the MAVLink 2 dialect: v1 frames cannot be signed
        3, 1, mavlink2.MAV_CMD_REQUEST_MESSAGE, 0, mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0
    )
    unsigned.send(request)
    assert answers(unsigned.receive(3.0), "AUTOPILOT_VERSION") == set(), "served without the key"
    signed = UdpConsole(sock, system_id=254, key=key_from_passphrase(MAVLINK_PASSPHRASE))
    signed.peers = unsigned.peers
    assert answers(signed.command(request), "AUTOPILOT_VERSION") == {3}
