"""`swarm up` refuses bad input before starting anything: one line on stderr, exit 2, no processes.

Each case runs the real command line (`python -m swarm up`) in a subprocess; "nothing started"
is checked by the log directory not existing (it is made only once every check has passed).
The command lines it would start are checked on the pure plan (`swarm.up_plan`).
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import free_udp_port
from gcs_support import free_socket, wait_until

from companion.net.udp import LOOPBACK_BROADCAST
from station.scenario import load_scenario
from swarm import up
from swarm.up_plan import UpError, UpOptions, default_scenario, process_specs, vehicle_ports

KEY_ENV = {"SWARM_KEY": "swarm-up-args-test-key-0123"}
PAPER = Path(__file__).parent.parent / "scenarios" / "paper"


def swarm_up(
    tmp_path: Path, *args: str, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    base = {k: v for k, v in os.environ.items() if k != "SWARM_KEY"}
    with free_socket() as sock:
        gcs_port = str(sock.getsockname()[1])
    argv = [sys.executable, "-m", "swarm", "up", "--data-dir", str(tmp_path / "data")]
    if "--gcs-port" not in args:
        argv += ["--gcs-port", gcs_port]
    if "--bus-port" not in args:
        argv += ["--bus-port", str(free_udp_port())]
    return subprocess.run(
        [*argv, *args], capture_output=True, text=True, timeout=60, env={**base, **(env or {})}
    )


def assert_refused(result: subprocess.CompletedProcess[str], tmp_path: Path, *words: str) -> None:
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2, result
    assert len(lines) == 1 and lines[0].startswith("swarm up: error: "), result.stderr
    for word in words:
        assert word in lines[0], lines[0]
    assert not (tmp_path / "data" / "logs").exists()


def test_missing_key_is_refused(tmp_path: Path) -> None:
    assert_refused(swarm_up(tmp_path, "-n", "2"), tmp_path, "SWARM_KEY", "--key-file")


def test_short_key_file_is_refused(tmp_path: Path) -> None:
    key = tmp_path / "key"
    key.write_text("short\n")
    assert_refused(swarm_up(tmp_path, "--key-file", str(key)), tmp_path, "key file", "at least 16")


@pytest.mark.parametrize(
    ("content", "words"),
    [
        ("name: x\naircraft: {count: 2}\n", ["aircraft", "launch or initial"]),
        ("[unclosed\n", ["not valid YAML"]),
    ],
)
def test_bad_scenario_file_is_refused(tmp_path: Path, content: str, words: list[str]) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(content)
    assert_refused(swarm_up(tmp_path, "--scenario", str(path), env=KEY_ENV), tmp_path, str(path), *words)


def test_missing_scenario_file_and_count_mismatch_are_refused(tmp_path: Path) -> None:
    assert_refused(swarm_up(tmp_path, "--scenario", "nope.yaml", env=KEY_ENV), tmp_path, "cannot read")
    paper = str(PAPER / "paper-6.1-scene1.yaml")
    assert_refused(swarm_up(tmp_path, "-n", "3", "--scenario", paper, env=KEY_ENV), tmp_path, "-n 3", "12")


def test_bad_numbers_are_refused(tmp_path: Path) -> None:
    assert_refused(swarm_up(tmp_path, "--speedup", "0", env=KEY_ENV), tmp_path, "--speedup")
    assert_refused(swarm_up(tmp_path, "-n", "65", env=KEY_ENV), tmp_path, "-n 65")
    assert_refused(swarm_up(tmp_path, "--gcs-port", "70000", env=KEY_ENV), tmp_path, "--gcs-port")


def test_bad_gcs_udp_is_refused(tmp_path: Path) -> None:
    assert_refused(swarm_up(tmp_path, "--gcs-udp", "14550", env=KEY_ENV), tmp_path, "--gcs-udp", "HOST:PORT")
    assert_refused(swarm_up(tmp_path, "--gcs-udp", "h:0", env=KEY_ENV), tmp_path, "--gcs-udp")
    clash = swarm_up(tmp_path, "-n", "3", "--gcs-udp", f"127.0.0.1:{vehicle_ports(2)[1]}", env=KEY_ENV)
    assert_refused(clash, tmp_path, "--gcs-udp", "vehicle 2")
    both = swarm_up(tmp_path, "--gcs-udp", "127.0.0.1:14551", "--no-gcs-udp", env=KEY_ENV)
    assert_refused(both, tmp_path, "exclude")


def test_every_vehicle_pushes_to_the_ground_station_udp_addresses() -> None:
    """By default to QGroundControl's 127.0.0.1:14550, else to each --gcs-udp, or nowhere."""

    def pushes(options: UpOptions) -> list[list[str]]:
        specs = [s for s in process_specs(default_scenario(3), options, 0.0) if s.name.startswith("vehicle")]
        assert len(specs) == 3
        return [[s.args[i + 1] for i, a in enumerate(s.args) if a == "--out"] for s in specs]

    assert pushes(UpOptions(insecure=True)) == [["udp:127.0.0.1:14550"]] * 3
    two = UpOptions(insecure=True, gcs_udp=(("10.0.0.2", 14550), ("127.0.0.1", 14551)))
    assert pushes(two) == [["udp:10.0.0.2:14550", "udp:127.0.0.1:14551"]] * 3
    assert pushes(UpOptions(insecure=True, gcs_udp=())) == [[]] * 3


def test_gcs_port_in_use_is_refused(tmp_path: Path) -> None:
    with free_socket() as sock:
        sock.listen()
        port = str(sock.getsockname()[1])
        assert_refused(
            swarm_up(tmp_path, "-n", "1", "--gcs-port", port, env=KEY_ENV), tmp_path, f"tcp port {port}"
        )


def test_bus_port_in_use_is_refused(tmp_path: Path) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:  # as a running swarm's bus node
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((LOOPBACK_BROADCAST, 0))
        port = str(sock.getsockname()[1])
        result = swarm_up(tmp_path, "-n", "1", "--bus-port", port, env=KEY_ENV)
        assert_refused(result, tmp_path, f"udp port {port}", "swarm bus")


def test_vehicle_port_in_use_is_refused(tmp_path: Path) -> None:
    tcp, _udp = vehicle_ports(2)
    with socket.socket() as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind(("127.0.0.1", tcp))
        except OSError:
            pytest.skip(f"tcp port {tcp} is taken by something else already")
        sock.listen()
        assert_refused(swarm_up(tmp_path, "-n", "2", env=KEY_ENV), tmp_path, f"tcp port {tcp}", "vehicle 2")


def test_default_scenario_is_the_papers_catapult_assembly() -> None:
    scenario = default_scenario()
    assert scenario.aircraft.count == 12 and scenario.aircraft.launch is not None
    launch = scenario.aircraft.launch
    assert (launch.point, launch.interval_s, launch.heading_deg) == ((0.0, 0.0), 5.0, 90.0)
    (assemble,) = scenario.timeline
    assert assemble.command == "assemble" and assemble.point == (0.0, 2000.0)
    assert (assemble.formation.shape, assemble.formation.spacing_m, assemble.formation.half_angle_deg) == (
        "inverted_v",
        100.0,
        45.0,
    )


def test_processes_share_one_clock_and_start_where_the_scenario_says() -> None:
    scenario = load_scenario(PAPER / "paper-6.2-scene1.yaml")
    assert scenario.aircraft.initial is not None
    options = UpOptions(speedup=5.0, gcs_port=8100, bus_port=47500, data_dir=Path("d"), insecure=True)
    specs = process_specs(scenario, options, epoch_s=1234.5)
    n = scenario.aircraft.count
    assert [s.name for s in specs] == [
        *(f"vehicle-{i}" for i in range(1, n + 1)),
        *(f"companion-{i}" for i in range(1, n + 1)),
        "gcs",
    ]
    for spec in specs:
        args = list(spec.args)
        assert args[args.index("--speedup") + 1] == "5.0"
        if not spec.name.startswith("vehicle"):
            assert args[args.index("--epoch") + 1] == "1234.5" and "--insecure" in args
    vehicle = list(specs[0].args)
    assert vehicle[vehicle.index("--airborne-alt") + 1] == repr(scenario.aircraft.altitude_m)
    gcs = list(specs[-1].args)
    assert gcs[gcs.index("--aircraft") + 1] == ",".join(map(str, range(1, n + 1)))
    assert gcs[gcs.index("--swarm-bus-port") + 1] == "47500" and gcs[gcs.index("--port") + 1] == "8100"
    on_catapult = process_specs(default_scenario(3), options, epoch_s=0.0)
    assert all("--airborne-alt" not in s.args for s in on_catapult)


def children_of(pid: int) -> list[int]:
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            found.append(int(stat.parent.name))
    return found


def gone(pids: list[int]) -> bool:
    return all(
        not Path(f"/proc/{p}").exists() or "zombie" in Path(f"/proc/{p}/status").read_text() for p in pids
    )


@pytest.mark.parametrize("how", ["sigterm-while-starting", "a-child-dies"])
def test_swarm_up_leaves_nothing_running(tmp_path: Path, how: str) -> None:
    """Stopped while starting: exit 0; a vehicle killed once running: one line naming it, exit 1.
    Either way every child is gone."""
    data = tmp_path / "data"
    with free_socket() as sock:
        gcs_port = str(sock.getsockname()[1])
    argv = [sys.executable, "-m", "swarm", "up", "-n", "1", "--insecure", "--data-dir", str(data)]
    argv += ["--gcs-port", gcs_port, "--bus-port", str(free_udp_port())]
    err = tmp_path / "stderr"
    with err.open("wb") as err_file:
        up = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=err_file)
    try:
        wait_until(lambda: len(children_of(up.pid)) == 3 or up.poll() is not None, 30, "three children")
        pids = children_of(up.pid)
        if how == "sigterm-while-starting":
            up.send_signal(signal.SIGTERM)
            assert up.wait(timeout=30) == 0
        else:
            started = data / "swarm.json"
            wait_until(lambda: started.exists() or up.poll() is not None, 60, "the swarm started")
            vehicle = json.loads(started.read_text())["pids"]["vehicle-1"]
            os.kill(vehicle, signal.SIGKILL)
            assert up.wait(timeout=30) == 1
            last = err.read_text().splitlines()[-1]
            assert last.startswith("swarm up: error: vehicle-1 exited with code -9"), last
        assert len(pids) == 3 and gone(pids), pids
        assert not (data / "swarm.json").exists()
    finally:
        if up.poll() is None:
            up.kill()
            up.wait()


def test_mavlink_signing_hands_one_key_file_to_every_child() -> None:
    options = UpOptions(data_dir=Path("d"), insecure=True, mavlink_signing=True)
    specs = process_specs(default_scenario(2), options, epoch_s=0.0)
    key = str(Path("d") / "mavlink-signing.key")
    for spec in specs:
        args = list(spec.args)
        if spec.name.startswith("vehicle"):
            assert args[args.index("--signing-key-file") + 1] == key
            assert args[args.index("--signing") + 1] == "required"
        else:
            assert args[args.index("--mavlink-signing-key-file") + 1] == key
    unsigned = process_specs(default_scenario(2), UpOptions(insecure=True), epoch_s=0.0)
    assert not any("signing" in arg for spec in unsigned for arg in spec.args)


def test_a_ground_station_that_does_not_answer_a_launch_post_is_one_error_line(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(up, "POST_TIMEOUT_S", 0.3)
    with socket.socket() as silent:  # accepts the connection (the backlog), never answers
        silent.bind(("127.0.0.1", 0))
        silent.listen()
        api = up.GcsApi(f"http://127.0.0.1:{silent.getsockname()[1]}", "token")
        with pytest.raises(UpError, match=r"did not answer POST /api/scenarios within 0.3 s"):
            api.post("/api/scenarios", {"name": "x"})


def test_bad_gcs_watch_is_refused(tmp_path: Path) -> None:
    assert_refused(
        swarm_up(tmp_path, "--gcs-watch", "9", env=KEY_ENV), tmp_path, "--gcs-watch", "ID:HOST:PORT"
    )
    assert_refused(swarm_up(tmp_path, "--gcs-watch", "0:h:5760", env=KEY_ENV), tmp_path, "--gcs-watch")
    member = swarm_up(tmp_path, "-n", "3", "--gcs-watch", "3:127.0.0.1:5900", env=KEY_ENV)
    assert_refused(member, tmp_path, "--gcs-watch", "aircraft 3 is in the swarm")


def test_watched_vehicles_are_handed_to_the_ground_station() -> None:
    options = UpOptions(insecure=True, gcs_watch=((9, "127.0.0.1", 5900), (12, "10.0.0.5", 5760)))
    (gcs,) = [s for s in process_specs(default_scenario(3), options, 0.0) if s.name == "gcs"]
    assert gcs.args[gcs.args.index("--watch") + 1] == "9:127.0.0.1:5900,12:10.0.0.5:5760"
    assert gcs.args[gcs.args.index("--aircraft") + 1] == "1,2,3"
    (plain,) = [
        s for s in process_specs(default_scenario(3), UpOptions(insecure=True), 0.0) if s.name == "gcs"
    ]
    assert "--watch" not in plain.args
