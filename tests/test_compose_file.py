"""The generated compose file: the committed one is the generator's, and its wiring is right.

Checked on the parsed YAML (merge keys resolved) and, where Debian's docker-compose is
installed, by `docker-compose config` itself (no engine needed for that).
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from companion.__main__ import build_parser as companion_parser
from companion.net.bus_args import bus_config_of
from companion.net.udp import UdpBusConfig
from companion.net.zenoh_bus import ZenohBusConfig
from gcs.__main__ import build_parser as gcs_parser
from gcs.__main__ import settings_from_args
from swarm.compose import ComposeOptions, compose_text, scenario_mount
from swarm.compose_cmd import write_compose
from swarm.healthcheck import build_parser as healthcheck_parser
from swarm.up_plan import default_scenario, vehicle_ports
from vehicle.ports import GCS_HTTP_PORT, MAX_AIRCRAFT_ID

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper"


def swarm_compose(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "swarm", "compose", *args], capture_output=True, text=True, cwd=cwd, timeout=60
    )


def services(text: str) -> dict[str, Any]:
    data: dict[str, Any] = yaml.safe_load(text)
    return data["services"]


def with_defaults(command: list[str]) -> list[str]:
    """The command as compose runs it with no variables set: `${VAR:-default}` -> default."""
    return [re.sub(r"\$\{[A-Z_]+:-([^}]*)\}", r"\1", part) for part in command]


def arg(command: list[str], flag: str) -> str:
    return command[command.index(flag) + 1]


def test_the_committed_compose_file_is_the_generators_output_for_12_aircraft(tmp_path: Path) -> None:
    done = swarm_compose(cwd=tmp_path)  # writes ./docker-compose.yml, as a user regenerating it would
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "docker-compose.yml").read_text() == (REPO / "docker-compose.yml").read_text()


def test_every_aircraft_gets_its_vehicle_companion_ports_and_the_gcs_knows_them() -> None:
    n = 12
    text = compose_text(default_scenario(n), ComposeOptions(), "swarm compose")
    data = yaml.safe_load(text)
    svc = data["services"]
    assert sorted(svc) == sorted(
        [f"vehicle-{i}" for i in range(1, n + 1)] + [f"companion-{i}" for i in range(1, n + 1)] + ["gcs"]
    )
    assert {s["image"] for s in svc.values()} == {"${SWARM_IMAGE:-fixedwing-swarm:latest}"}
    assert all(
        s["restart"] == "unless-stopped" and s["healthcheck"]["test"][0] == "CMD" for s in svc.values()
    )
    for i in range(1, n + 1):
        tcp, udp = vehicle_ports(i)
        vehicle, companion = svc[f"vehicle-{i}"], svc[f"companion-{i}"]
        host = "${SWARM_PUBLISH_ADDR:-127.0.0.1}"  # published on the host's loopback unless told otherwise
        assert vehicle["ports"] == [f"{host}:{tcp}:{tcp}", f"{host}:{udp}:{udp}/udp"]
        assert arg(vehicle["command"], "--id") == str(i) and arg(vehicle["command"], "--bind") == "0.0.0.0"
        assert arg(vehicle["command"], "--out") == "udp:${SWARM_GCS_UDP:-host.docker.internal:14550}"
        assert vehicle["extra_hosts"] == ["host.docker.internal:host-gateway"]
        assert arg(companion["command"], "--vehicle") == f"vehicle-{i}:{tcp}"
        assert arg(companion["command"], "--key-file") == "/run/secrets/swarm_key"
        assert companion["secrets"] == ["swarm_key"]
        assert companion["depends_on"] == {f"vehicle-{i}": {"condition": "service_healthy"}}
        assert companion["healthcheck"]["test"][4:6] == ["companion", str(i)]
    gcs = svc["gcs"]["command"]
    aircraft = arg(gcs, "--aircraft").split(",")
    assert aircraft == [f"{i}:vehicle-{i}:{vehicle_ports(i)[0]}" for i in range(1, n + 1)]
    assert arg(gcs, "--autostart") == "default" and arg(gcs, "--host") == "0.0.0.0"
    assert svc["gcs"]["ports"] == [f"${{SWARM_PUBLISH_ADDR:-127.0.0.1}}:{GCS_HTTP_PORT}:{GCS_HTTP_PORT}"]
    assert svc["gcs"]["volumes"] == ["gcs-data:/data"]
    assert arg(gcs, "--swarm-bus-broadcast") == "255.255.255.255"
    every_clock = [arg(svc[name]["command"], "--speedup") for name in svc]
    assert set(every_clock) == {"${SWARM_SPEEDUP:-1}"}
    assert data["secrets"] == {"swarm_key": {"file": "${SWARM_KEY_FILE:-./.swarm/key}"}}
    assert "gcs-data" in data["volumes"]


def test_a_scenario_file_is_mounted_for_the_ground_station_and_places_the_vehicles(tmp_path: Path) -> None:
    out = tmp_path / "compose.yml"
    done = swarm_compose("--scenario", str(PAPER / "paper-6.2-scene1.yaml"), "-o", str(out))
    assert done.returncode == 0, done.stderr
    assert "17 services" in done.stdout
    svc = services(out.read_text())
    mount = svc["gcs"]["volumes"][1]
    assert mount.endswith(":/etc/swarm/scenario.yaml:ro")
    assert Path(mount.split(":")[0]).resolve() == (PAPER / "paper-6.2-scene1.yaml").resolve()
    assert arg(svc["gcs"]["command"], "--autostart") == "/etc/swarm/scenario.yaml"
    assert "--airborne-alt" in svc["vehicle-1"]["command"]  # the scenario starts in flight
    assert scenario_mount(PAPER / "x.yaml", REPO / "docker-compose.yml") == "./scenarios/paper/x.yaml"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["-n", "0"], "-n 0: the swarm has 1..64 aircraft"),
        (["-n", "65"], "-n 65: the swarm has 1..64 aircraft"),
        (["--scenario", "missing.yaml"], "missing.yaml: cannot read"),
        (["--gcs-port", "0"], "--gcs-port 0: not a port number"),
        (["-n", "3", "--scenario", str(PAPER / "paper-6.1-scene1.yaml")], "-n 3 does not match the 12"),
        (["-o", "/nonexistent/dir/compose.yml"], "cannot write /nonexistent/dir/compose.yml"),
    ],
)
def test_bad_options_are_one_line_and_exit_2(args: list[str], message: str) -> None:
    done = swarm_compose(*args)
    assert done.returncode == 2, done
    assert message in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "Traceback" not in done.stderr


def test_a_scenario_bigger_than_the_vehicle_id_range_is_refused_in_one_line(tmp_path: Path) -> None:
    big = tmp_path / "big.json"
    count = MAX_AIRCRAFT_ID + 1
    initial = {"positions": [[0.0, 100.0 * k] for k in range(count)]}
    scenario = {"name": "big", "aircraft": {"count": count, "initial": initial}, "timeline": []}
    big.write_text(json.dumps(scenario))
    done = swarm_compose("--scenario", str(big), "-o", str(tmp_path / "compose.yml"))
    assert done.returncode == 2, done
    assert f"{big}: aircraft.count: Input should be less than or equal to {MAX_AIRCRAFT_ID}" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and not (tmp_path / "compose.yml").exists()


def test_no_gcs_udp_leaves_the_push_out(tmp_path: Path) -> None:
    out = tmp_path / "compose.yml"
    done = swarm_compose("-n", "2", "--no-gcs-udp", "-o", str(out))
    assert done.returncode == 0, done.stderr
    text = out.read_text()
    assert "#   swarm compose -n 2 --no-gcs-udp -o" in text
    vehicle = services(text)["vehicle-1"]
    assert "--out" not in vehicle["command"] and "extra_hosts" not in vehicle


def test_mavlink_signing_is_required_by_every_vehicle_and_used_by_every_client(tmp_path: Path) -> None:
    out = tmp_path / "compose.yml"
    done = swarm_compose("-n", "2", "--mavlink-signing", "-o", str(out))
    assert done.returncode == 0, done.stderr
    data = yaml.safe_load(out.read_text())
    svc, key = data["services"], "/run/secrets/mavlink_signing"
    for i in (1, 2):
        vehicle, companion = svc[f"vehicle-{i}"]["command"], svc[f"companion-{i}"]["command"]
        assert arg(vehicle, "--signing-key-file") == key and arg(vehicle, "--signing") == "required"
        assert arg(companion, "--mavlink-signing-key-file") == key
        assert svc[f"vehicle-{i}"]["secrets"] == ["mavlink_signing"]
        assert svc[f"companion-{i}"]["secrets"] == ["swarm_key", "mavlink_signing"]
    assert arg(svc["gcs"]["command"], "--mavlink-signing-key-file") == key
    assert svc["gcs"]["secrets"] == ["swarm_key", "mavlink_signing"]
    passphrase = data["secrets"]["mavlink_signing"]["file"]
    assert passphrase == "${SWARM_MAVLINK_KEY_FILE:-./.swarm/mavlink-signing.key}"
    unsigned = services(compose_text(default_scenario(2), ComposeOptions(), "swarm compose"))
    assert not any("signing" in " ".join(s["command"]) for s in unsigned.values())


def test_bus_zenoh_runs_a_router_and_every_node_joins_it(tmp_path: Path) -> None:
    out = tmp_path / "compose.yml"
    done = swarm_compose("-n", "2", "--bus", "zenoh", "-o", str(out))
    assert done.returncode == 0, done.stderr
    assert "(2 aircraft, 6 services)" in done.stdout
    svc = services(out.read_text())
    assert svc["zenoh-router"]["command"][1:] == [
        "-m",
        "companion.net",
        "router",
        "--listen",
        "tcp/0.0.0.0:7447",
    ]
    router = ZenohBusConfig("client", ("tcp/zenoh-router:7447",))
    for i in (1, 2):
        companion = svc[f"companion-{i}"]
        args = companion_parser().parse_args(with_defaults(companion["command"][3:]))
        assert bus_config_of(args, UdpBusConfig()) == router
        assert companion["depends_on"]["zenoh-router"] == {"condition": "service_started"}
        check = healthcheck_parser().parse_args(companion["healthcheck"]["test"][4:])
        assert bus_config_of(check, UdpBusConfig()) == router  # the health check listens on Zenoh too
    gcs = settings_from_args(gcs_parser().parse_args(with_defaults(svc["gcs"]["command"][3:])))
    assert gcs.bus_config() == router


def test_writing_replaces_the_file_whole(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "docker-compose.yml"
    out.write_text("old\n")
    assert write_compose(2, None, str(out), ComposeOptions()) == 0
    assert "5 services" in capsys.readouterr().out
    assert sorted(services(out.read_text())) == [
        "companion-1",
        "companion-2",
        "gcs",
        "vehicle-1",
        "vehicle-2",
    ]
    assert [p.name for p in tmp_path.iterdir()] == ["docker-compose.yml"]


@pytest.mark.skipif(shutil.which("docker-compose") is None, reason="Debian's docker-compose not installed")
def test_docker_compose_itself_accepts_the_committed_file(tmp_path: Path) -> None:
    key = tmp_path / "key"
    key.write_text("a-key-of-at-least-16-bytes\n")
    done = subprocess.run(
        ["docker-compose", "-f", str(REPO / "docker-compose.yml"), "config"],
        capture_output=True,
        text=True,
        timeout=60,
        env={"PATH": "/usr/bin:/bin", "SWARM_KEY_FILE": str(key)},
    )
    assert done.returncode == 0, done.stderr
    resolved = yaml.safe_load(done.stdout)
    assert len(resolved["services"]) == 25
    assert resolved["secrets"]["swarm_key"]["file"] == str(key)


def test_a_value_the_command_line_cannot_parse_is_plain_text_not_a_box() -> None:
    done = swarm_compose("-n", "abc")
    assert done.returncode == 2, done
    assert "Error: Invalid value for '-n' / '--count'" in done.stderr, done.stderr
    assert "╭" not in done.stderr and "Traceback" not in done.stderr
