"""`swarm compose`: write the docker-compose.yml of a swarm (pure text out; the CLI writes it).

Every aircraft needs its own system id, MAVLink host ports and companion, and compose has no
per-replica index to derive them from, so the file is generated: one `vehicle-I` and one
`companion-I` service per aircraft, one `gcs`, all from the same argument builders as
`swarm up` (swarm.up_plan), so a container swarm and a process swarm of one scenario fly
alike. The repository's docker-compose.yml is this output for the default 12 aircraft (a
test keeps them equal).

Inside the compose network: vehicles serve on 0.0.0.0 and companions reach theirs by service
name; companions and the ground station share the swarm bus by UDP broadcast to
255.255.255.255 on the network (no subnet needs to be known); the ground station starts the
scenario by itself before its API opens (`--autostart`). With `--bus zenoh` the bus is Zenoh
instead, through a `zenoh-router` service (clients of it; the same signed frames). Every vehicle pushes its
MAVLink to the host's UDP 14550 (QGroundControl's port, as `swarm up` does), and every port is
published on the host's 127.0.0.1 only. Run-time knobs are compose variables: SWARM_SPEEDUP,
SWARM_EPOCH (a shared swarm-clock anchor; 0 is fine), SWARM_KEY_FILE, SWARM_GCS_TOKEN,
SWARM_IMAGE, SWARM_PUBLISH_ADDR (the host address ports are published on), SWARM_GCS_UDP
(where vehicles push MAVLink), and with `--mavlink-signing` SWARM_MAVLINK_KEY_FILE (the MAVLink
signing passphrase every vehicle requires and every companion and the ground station sign with).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from companion.net.bus_args import BusKind
from station.scenario import Scenario
from swarm.up_plan import companion_args, gcs_args, vehicle_args, vehicle_ports
from vehicle.ports import BUS_PORT, CONSOLE_PORTS, GCS_HTTP_PORT, ZENOH_ROUTER_PORT

BUS_BROADCAST = "255.255.255.255"
ROUTER_ENDPOINT = f"tcp/zenoh-router:{ZENOH_ROUTER_PORT}"
KEY_PATH = "/run/secrets/swarm_key"
MAVLINK_KEY_PATH = "/run/secrets/mavlink_signing"
SCENARIO_PATH = "/etc/swarm/scenario.yaml"
DATA_DIR = "/data"
SPEEDUP = "${SWARM_SPEEDUP:-1}"
EPOCH = "${SWARM_EPOCH:-0}"
CLOCK_AND_KEY = ("--speedup", SPEEDUP, "--epoch", EPOCH, "--key-file", KEY_PATH)  # companions and gcs
PUBLISH_ADDR = "${SWARM_PUBLISH_ADDR:-127.0.0.1}"
HOST_ALIAS = "host.docker.internal"  # the host, seen from a container (extra_hosts: host-gateway)
GCS_UDP = "${SWARM_GCS_UDP:-" + HOST_ALIAS + f":{CONSOLE_PORTS[0]}}}"


@dataclass(frozen=True, slots=True)
class ComposeOptions:
    gcs_port: int = GCS_HTTP_PORT
    bus_port: int = BUS_PORT
    scenario_mount: str | None = None  # host path of the scenario file (relative to the compose file)
    gcs_udp: bool = True  # vehicles push MAVLink to SWARM_GCS_UDP
    mavlink_signing: bool = False  # vehicles require MAVLink signing with SWARM_MAVLINK_KEY_FILE
    bus: BusKind = "udp"  # udp: broadcast on the compose network; zenoh: through the zenoh-router service

    def bus_flags(self) -> list[str]:
        """What a companion and the ground station add to join the bus, beyond its port."""
        if self.bus == "zenoh":
            return ["--bus", "zenoh", "--zenoh-mode", "client", "--zenoh-connect", ROUTER_ENDPOINT]
        return []

    def client_signing(self) -> list[str]:
        """What a companion or the ground station adds to sign its MAVLink."""
        return ["--mavlink-signing-key-file", MAVLINK_KEY_PATH] if self.mavlink_signing else []

    def secrets(self) -> str:
        """The `secrets:` line of a service that holds the swarm key (and the MAVLink key)."""
        names = "swarm_key, mavlink_signing" if self.mavlink_signing else "swarm_key"
        return f"    secrets: [{names}]"


def _comment(text: str) -> str:
    """Text for a comment line: escaped as in a JSON string, so a newline in a scenario's name
    or path cannot end the comment and write YAML of its own."""
    return json.dumps(text, ensure_ascii=False)[1:-1]


def _flow(items: list[str]) -> str:
    """A YAML flow sequence (JSON strings are YAML strings; compose interpolates `${...}` in them)."""
    return "[" + ", ".join(json.dumps(item) for item in items) + "]"


def _healthcheck(test: list[str], start_period_s: int) -> list[str]:
    return [
        "    healthcheck:",
        f"      test: {_flow(['CMD', 'python', '-m', 'swarm.healthcheck', *test])}",
        "      interval: 15s",
        "      timeout: 10s",
        "      retries: 3",
        f"      start_period: {start_period_s}s",
    ]


def _published(*ports: str) -> str:
    """`ports:` entries bound to SWARM_PUBLISH_ADDR on the host (127.0.0.1 unless told otherwise)."""
    return _flow([f"{PUBLISH_ADDR}:{port}" for port in ports])


def _vehicle(scenario: Scenario, i: int, options: ComposeOptions) -> list[str]:
    tcp, udp = vehicle_ports(i)
    command = ["python", *vehicle_args(scenario, i), "--bind", "0.0.0.0", "--speedup", SPEEDUP]
    extra = []
    if options.gcs_udp:
        command += ["--out", f"udp:{GCS_UDP}"]
        extra.append(f"    extra_hosts: {_flow([f'{HOST_ALIAS}:host-gateway'])}")
    if options.mavlink_signing:
        command += ["--signing-key-file", MAVLINK_KEY_PATH, "--signing", "required"]
        extra.append("    secrets: [mavlink_signing]")
    return [
        f"  vehicle-{i}:",
        "    <<: *swarm",
        f"    command: {_flow(command)}",
        f"    ports: {_published(f'{tcp}:{tcp}', f'{udp}:{udp}/udp')}",
        *extra,
        *_healthcheck(["vehicle", str(i)], 120),
    ]


def _companion(scenario: Scenario, i: int, options: ComposeOptions) -> list[str]:
    tcp, _ = vehicle_ports(i)
    command = ["python", *companion_args(scenario, i, options.bus_port)]
    command += ["--vehicle", f"vehicle-{i}:{tcp}", "--broadcast", BUS_BROADCAST, *options.bus_flags()]
    command += [*CLOCK_AND_KEY, *options.client_signing()]
    bus = ["--bus-port", str(options.bus_port), "--broadcast", BUS_BROADCAST, "--key-file", KEY_PATH]
    bus += options.bus_flags()
    return [
        f"  companion-{i}:",
        "    <<: *swarm",
        f"    command: {_flow(command)}",
        options.secrets(),
        "    depends_on:",
        f"      vehicle-{i}: {{condition: service_healthy}}",
        *(["      zenoh-router: {condition: service_started}"] if options.bus == "zenoh" else []),
        *_healthcheck(["companion", str(i), *bus], 60),
    ]


def _router() -> list[str]:
    """The Zenoh router every companion and the ground station connect to (`--bus zenoh`)."""
    command = ["python", "-m", "companion.net", "router", "--listen", f"tcp/0.0.0.0:{ZENOH_ROUTER_PORT}"]
    return ["  zenoh-router:", "    <<: *swarm", f"    command: {_flow(command)}"]


def _gcs(scenario: Scenario, options: ComposeOptions) -> list[str]:
    n = scenario.aircraft.count
    aircraft = ",".join(f"{i}:vehicle-{i}:{vehicle_ports(i)[0]}" for i in range(1, n + 1))
    command = ["python", *gcs_args(scenario, aircraft, DATA_DIR, options.gcs_port, options.bus_port)]
    command += ["--host", "0.0.0.0", "--swarm-bus-broadcast", BUS_BROADCAST, *options.bus_flags()]
    command += [*CLOCK_AND_KEY, *options.client_signing()]
    volumes = [f"gcs-data:{DATA_DIR}"]
    if options.scenario_mount is None:
        command += ["--autostart", "default"]
    else:
        command += ["--autostart", SCENARIO_PATH]
        volumes.append(f"{options.scenario_mount}:{SCENARIO_PATH}:ro")
    lines = [
        "  gcs:",
        "    <<: *swarm",
        f"    command: {_flow(command)}",
        f"    ports: {_published(f'{options.gcs_port}:{options.gcs_port}')}",
        '    environment: {SWARM_GCS_TOKEN: "${SWARM_GCS_TOKEN:-}"}',
        f"    volumes: {_flow(volumes)}",
        options.secrets(),
        "    depends_on:",
    ]
    lines += [f"      companion-{i}: {{condition: service_healthy}}" for i in range(1, n + 1)]
    return lines + _healthcheck(["gcs", "--port", str(options.gcs_port)], 30)


def compose_text(scenario: Scenario, options: ComposeOptions, generated_by: str) -> str:
    """The whole docker-compose.yml for `scenario`; `generated_by` is the command to regenerate it."""
    n = scenario.aircraft.count
    lines = [
        f"# fixedwing-swarm in containers: {n} aircraft ({_comment(scenario.name)}), one vehicle and one",
        "# companion container per aircraft, one ground station. Generated, do not edit:",
        f"#   {_comment(generated_by)}",
        "# Start: docker build -t fixedwing-swarm . && docker compose up (key file: README, Docker).",
        "# Aircraft I: MAVLink tcp:127.0.0.1:5760+10*(I-1) and udp 14600+I; ground station",
        f"# http://127.0.0.1:{options.gcs_port}/ (token: SWARM_GCS_TOKEN, else printed in its log).",
        "",
        "x-swarm: &swarm",
        "  image: ${SWARM_IMAGE:-fixedwing-swarm:latest}",
        "  build: .",
        "  restart: unless-stopped",
        "  init: true",
        "  networks: [swarm]",
        "",
        "services:",
    ]
    for i in range(1, n + 1):
        lines += _vehicle(scenario, i, options)
    if options.bus == "zenoh":
        lines += _router()
    for i in range(1, n + 1):
        lines += _companion(scenario, i, options)
    lines += _gcs(scenario, options)
    lines += [
        "",
        "secrets:",
        "  swarm_key:",
        "    file: ${SWARM_KEY_FILE:-./.swarm/key}",
        *(
            ["  mavlink_signing:", "    file: ${SWARM_MAVLINK_KEY_FILE:-./.swarm/mavlink-signing.key}"]
            if options.mavlink_signing
            else []
        ),
        "",
        "volumes:",
        "  gcs-data:",
        "",
        "networks:",
        "  swarm:",
    ]
    return "\n".join(lines) + "\n"


def scenario_mount(scenario_path: Path, compose_path: Path | None) -> str:
    """The scenario file as the compose file's bind mount: relative to the file's folder."""
    base = (compose_path.parent if compose_path is not None else Path.cwd()).resolve()
    target = scenario_path.resolve()
    try:
        relative = target.relative_to(base)
    except ValueError:
        return str(target)
    return f"./{relative.as_posix()}"
