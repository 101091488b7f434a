"""What `swarm up` starts, decided before anything starts (pure: no sockets, no processes).

`UpOptions` are the command line; `resolve_scenario` gives the scenario to fly (the default:
the paper's 12 aircraft on the catapult at (0, 0) heading 90, launched 5 s apart and
assembled into an inverted V at (0, 2000)); `process_specs` gives every child's command line:
N `python -m vehicle` (ids 1..N, docs/architecture.md ports; each also pushes its MAVLink to
the `--gcs-udp` addresses, udp:127.0.0.1:14550 by default, as ArduPilot SITL does for
QGroundControl), N `python -m companion` and one `python -m gcs`, all on one swarm clock
(`--epoch`, `--speedup`) and one swarm bus, and with `--mavlink-signing` one MAVLink signing
key file for all of them (vehicles require signing).
Any problem is an `UpError` whose message is one line.
"""

from __future__ import annotations

import json
import socket
from dataclasses import dataclass, replace
from pathlib import Path

from companion.net.bus_args import BusKind
from companion.net.udp import LOOPBACK_BROADCAST
from station.scenario import DEFAULT_COUNT, Scenario, ScenarioError, default_scenario, load_scenario
from swarm.hosts import HostFile, HostFileError, load_host_file
from vehicle.geo import LocalFrame
from vehicle.ports import (
    BUS_PORT,
    CONSOLE_PORTS,
    GCS_HTTP_PORT,
    MAX_AIRCRAFT_ID,
    ZENOH_ROUTER_PORT,
    tcp_port,
    udp_port,
    zenoh_peer_port,
)

HOST = "127.0.0.1"
MAX_PORT = 65535
GCS_UDP = ("127.0.0.1", CONSOLE_PORTS[0])  # where QGroundControl listens (ArduPilot SITL's push)
MAX_LOCAL_COUNT = 64  # aircraft of one machine's swarm (swarm up, swarm compose)


class UpError(RuntimeError):
    """swarm up cannot start; the message is one line for the user."""


@dataclass(frozen=True, slots=True)
class UpOptions:
    count: int | None = None
    scenario_path: Path | None = None
    speedup: float = 1.0
    gcs_port: int = GCS_HTTP_PORT
    bus_port: int = BUS_PORT
    data_dir: Path = Path("swarm-data")
    key_file: Path | None = None
    insecure: bool = False
    # every vehicle pushes its MAVLink to these; None: UDP 14550 (QGroundControl's) of the ground
    # station's host, 127.0.0.1 on one machine
    gcs_udp: tuple[tuple[str, int], ...] | None = None
    mavlink_signing: bool = False
    gcs_watch: tuple[tuple[int, str, int], ...] = ()  # (id, host, TCP port): shown and logged, not flown
    bus: BusKind = "udp"  # one host: UDP broadcast on loopback, or Zenoh through a router on loopback
    host_file: Path | None = None  # a swarm over several hosts: which aircraft run where
    host_name: str | None = None  # which of the host file's hosts this one is


@dataclass(frozen=True, slots=True)
class Placement:
    """Which of the swarm's processes start on this host and how they reach the others. One
    machine (no host file) is `loopback_placement`: everything here, on 127.0.0.1."""

    aircraft: tuple[int, ...]  # vehicles and companions started here
    gcs: bool = True  # the ground station starts here
    bind: str = HOST  # vehicles and the ground station serve on this address
    vehicle_hosts: tuple[tuple[int, str], ...] = ()  # (id, address) of every vehicle elsewhere
    transport: BusKind = "udp"
    broadcast: str = LOOPBACK_BROADCAST  # udp
    zenoh_mode: str = "peer"  # zenoh
    zenoh_connect: str | None = None  # zenoh: the router's endpoint, if the swarm has one
    router: str | None = None  # the Zenoh router started here: its listen endpoint
    bus_port: int | None = None  # the host file's bus port (None: the command line's)
    epoch_s: float | None = None  # the host file's swarm clock anchor (None: now, one machine)
    gcs_address: str = HOST  # the ground station's host

    def pushes(self, options: UpOptions) -> tuple[tuple[str, int], ...]:
        """Where every vehicle started here pushes its MAVLink (`--gcs-udp`, or the default)."""
        return ((self.gcs_address, GCS_UDP[1]),) if options.gcs_udp is None else options.gcs_udp

    def epoch(self, now_s: float) -> float:
        """The swarm clock's anchor: the host file's (every host the same), else now."""
        return now_s if self.epoch_s is None else self.epoch_s

    def vehicle_address(self, aircraft_id: int) -> str:
        return dict(self.vehicle_hosts).get(aircraft_id, self.bind)

    def bus_flags(self, broadcast_flag: str, node_id: int) -> list[str]:
        """What companion `node_id` (`--broadcast`) or the ground station (0,
        `--swarm-bus-broadcast`) adds to its bus port to join this swarm's bus. Across hosts a
        Zenoh peer listens on its own fixed port (vehicle/ports.py), so firewalls can name them."""
        if self.transport == "zenoh":
            connect = ["--zenoh-connect", self.zenoh_connect] if self.zenoh_connect else []
            across_hosts = self.bind != HOST and self.zenoh_mode == "peer"
            listen = ["--zenoh-listen", f"tcp/{self.bind}:{zenoh_peer_port(node_id)}"] if across_hosts else []
            return ["--bus", "zenoh", "--zenoh-mode", self.zenoh_mode, *connect, *listen]
        if self.broadcast == LOOPBACK_BROADCAST:
            return []
        return [broadcast_flag, self.broadcast] + (["--bind", ""] if broadcast_flag == "--broadcast" else [])

    def bus_description(self, port: int) -> str:
        if self.transport == "zenoh":
            return f"zenoh {self.zenoh_mode} {self.zenoh_connect or 'multicast scouting'}"
        return f"udp:{self.broadcast}:{self.bus_port or port}"


def loopback_placement(count: int, bus: BusKind) -> Placement:
    """The whole swarm on this machine; a Zenoh bus goes through a router on loopback (Linux's
    lo carries no multicast, so peers could not scout each other)."""
    aircraft = tuple(range(1, count + 1))
    if bus == "udp":
        return Placement(aircraft)
    router = f"tcp/{HOST}:{ZENOH_ROUTER_PORT}"
    return Placement(aircraft, transport="zenoh", zenoh_mode="client", zenoh_connect=router, router=router)


def host_placement(hosts: HostFile, name: str) -> Placement:
    """Host `name`'s part of the host file's swarm (HostFileError for an unknown name)."""
    here = hosts.host(name)
    bus = hosts.bus
    return Placement(
        tuple(here.aircraft),
        gcs=here.gcs,
        bind=here.address,
        vehicle_hosts=tuple((i, h.address) for h in hosts.hosts if h.name != name for i in h.aircraft),
        transport=bus.transport,
        broadcast=bus.broadcast or LOOPBACK_BROADCAST,
        zenoh_mode=bus.zenoh_mode,
        zenoh_connect=hosts.router_endpoint(),
        router=f"tcp/{here.address}:{bus.router_port}" if here.router else None,
        bus_port=bus.port,
        epoch_s=hosts.epoch_s,
        gcs_address=hosts.gcs_host.address,
    )


MAVLINK_KEY_NAME = "mavlink-signing.key"  # in the data dir, 0600, for the run's lifetime
SCENARIO_NAME = "scenario.json"  # in the data dir: what the ground station starts


@dataclass(frozen=True, slots=True)
class ProcessSpec:
    """One child: a name for messages and its log file, and its argv after `python`."""

    name: str
    args: tuple[str, ...]


def vehicle_ports(aircraft_id: int) -> tuple[int, int]:
    """(TCP, UDP) MAVLink ports of aircraft `aircraft_id` (docs/architecture.md)."""
    return tcp_port(aircraft_id), udp_port(aircraft_id)


def parse_udp_address(text: str) -> tuple[str, int]:
    """HOST:PORT of `--gcs-udp`; UpError names the bad value."""
    host, _, port_text = text.rpartition(":")
    if not host or not port_text.isdigit() or not 1 <= int(port_text) <= MAX_PORT:
        raise UpError(f"--gcs-udp {text!r}: expected HOST:PORT, e.g. 127.0.0.1:14550")
    return host, int(port_text)


def parse_watch(text: str) -> tuple[int, str, int]:
    """ID:HOST:PORT of `--gcs-watch`: a vehicle outside the swarm; UpError names the bad value."""
    fields = text.split(":")
    if len(fields) != 3 or not fields[0].isdigit() or not fields[1] or not fields[2].isdigit():
        raise UpError(f"--gcs-watch {text!r}: expected ID:HOST:PORT, e.g. 200:10.0.0.5:5760")
    ident, port = int(fields[0]), int(fields[2])
    if not 1 <= ident <= MAX_AIRCRAFT_ID or not 1 <= port <= MAX_PORT:
        raise UpError(f"--gcs-watch {text!r}: id 1..{MAX_AIRCRAFT_ID}, port 1..{MAX_PORT}")
    return ident, fields[1], port


def check_watch(scenario: Scenario, options: UpOptions) -> None:
    """A watched vehicle's id is not one of the swarm's."""
    for ident, host, port in options.gcs_watch:
        if ident <= scenario.aircraft.count:
            given = f"{ident}:{host}:{port}"
            raise UpError(f"--gcs-watch {given}: aircraft {ident} is in the swarm; pick an id above it")


def check_options(options: UpOptions, max_count: int = MAX_LOCAL_COUNT) -> None:
    """Ranges the command line cannot express; UpError names the option. `max_count`: a swarm
    on one machine stops at 64; a cluster's (swarm k8s) may use every aircraft id."""
    if not 0 < options.speedup <= 1000:
        raise UpError(f"--speedup {options.speedup:g}: must be in (0, 1000]")
    for flag, port in (("--gcs-port", options.gcs_port), ("--bus-port", options.bus_port)):
        if not 1 <= port <= MAX_PORT:
            raise UpError(f"{flag} {port}: not a port number (1..{MAX_PORT})")
    if options.count is not None and not 1 <= options.count <= max_count:
        raise UpError(f"-n {options.count}: the swarm has 1..{max_count} aircraft")


def resolve_placement(options: UpOptions) -> tuple[Placement | None, int | None]:
    """This host's part of a host file's swarm and the swarm's size, or (None, None) without one."""
    if options.host_file is None:
        if options.host_name is not None:
            raise UpError("--host names a host of --host-file; give the file")
        return None, None
    if options.bus != "udp":
        raise UpError("--bus: with --host-file the bus is the host file's (bus.transport)")
    try:
        hosts = load_host_file(options.host_file)
        name = options.host_name or this_host(hosts)
        return host_placement(hosts, name), hosts.aircraft_count
    except HostFileError as exc:
        raise UpError(str(exc)) from None


def this_host(hosts: HostFile) -> str:
    """The host file's host named as this machine (HostFileError when none is)."""
    name = socket.gethostname()
    if any(h.name == name for h in hosts.hosts):
        return name
    raise HostFileError(f"no host of the host file is named {name!r} (this machine); say which: --host NAME")


def resolve_scenario(options: UpOptions, swarm_count: int | None = None) -> Scenario:
    """The scenario file's (with -n matching its count or omitted), else the default for -n;
    `swarm_count`: the host file's aircraft, which the scenario must match."""
    if swarm_count is not None:
        scenario = resolve_scenario(replace(options, count=options.count or swarm_count))
        if scenario.aircraft.count != swarm_count:
            raise UpError(
                f"the host file places {swarm_count} aircraft and the scenario has {scenario.aircraft.count}"
            )
        return scenario
    if options.scenario_path is None:
        return default_scenario(options.count if options.count is not None else DEFAULT_COUNT)
    try:
        scenario = load_scenario(options.scenario_path)
    except ScenarioError as exc:
        raise UpError(str(exc)) from None
    if options.count is not None and options.count != scenario.aircraft.count:
        raise UpError(
            f"-n {options.count} does not match the {scenario.aircraft.count} aircraft of "
            f"{options.scenario_path} (omit -n)"
        )
    return scenario


def ports_in_use_plan(
    scenario: Scenario, options: UpOptions, placement: Placement | None = None
) -> list[tuple[str, str, int]]:
    """Every (what, protocol, port) this host's part of the swarm will bind, for the clash
    check before starting."""
    placement = placement or loopback_placement(scenario.aircraft.count, options.bus)
    wanted = [("the ground station", "tcp", options.gcs_port)] if placement.gcs else []
    if placement.transport == "udp":
        wanted.append(("the swarm bus", "udp", placement.bus_port or options.bus_port))
    if placement.router is not None:
        wanted.append(("the Zenoh router", "tcp", int(placement.router.rpartition(":")[2])))
    for i in placement.aircraft:
        tcp, udp = vehicle_ports(i)
        wanted += [(f"vehicle {i}", "tcp", tcp), (f"vehicle {i}", "udp", udp)]
    seen: dict[tuple[str, int], str] = {}
    local = {port for host, port in placement.pushes(options) if host in (HOST, "localhost", placement.bind)}
    for what, proto, port in wanted:
        if proto == "udp" and port in local:
            raise UpError(f"--gcs-udp {HOST}:{port} is the udp port of {what}; pick another port")
        if (proto, port) in seen:
            raise UpError(f"{what} and {seen[proto, port]} would both use {proto} port {port}")
        seen[proto, port] = what
    return wanted


def key_args(options: UpOptions) -> list[str]:
    if options.key_file is not None:
        return ["--key-file", str(options.key_file)]
    return ["--insecure"] if options.insecure else []


def vehicle_args(scenario: Scenario, aircraft_id: int) -> list[str]:
    """`python -m vehicle` arguments for one aircraft: its id and start (catapult or airborne)."""
    ac = scenario.aircraft
    origin = scenario.origin
    if ac.initial is not None:
        x, y = ac.initial.positions[aircraft_id - 1]
        h = ac.initial.heading_deg
        heading = h[aircraft_id - 1] if isinstance(h, list) else h
        airborne = ["--airborne-alt", repr(ac.altitude_m)]
    else:
        assert ac.launch is not None  # the schema demands launch or initial
        (x, y), heading, airborne = ac.launch.point, ac.launch.heading_deg, []
    lat, lon = LocalFrame(origin.lat, origin.lon).to_geodetic(x, y)
    args = ["-m", "vehicle", "--id", str(aircraft_id), "--lat", repr(lat), "--lon", repr(lon)]
    args += ["--alt", repr(origin.alt_m), "--heading", repr(heading), "--speed", repr(ac.speed_mps)]
    return [*args, *airborne, *environment_args(scenario, aircraft_id)]


def environment_args(scenario: Scenario, aircraft_id: int) -> list[str]:
    """The scenario's wind and turbulence as `python -m vehicle` flags; a live swarm has no run
    seed, so the gusts are seeded from the block's `seed` (0 when absent) and the id."""
    environment = scenario.environment
    north, east, _ = environment.wind_ned_mps()
    args = ["--wind-north", repr(north), "--wind-east", repr(east)] if north or east else []
    if environment.turbulence is not None:
        t = environment.turbulence.for_aircraft(aircraft_id, run_seed=0)
        args += ["--turbulence", t.model, "--turbulence-severity", str(t.severity)]
        args += ["--turbulence-wind20", repr(t.wind_20ft_mps), "--turbulence-seed", str(t.seed)]
    return args


def companion_args(scenario: Scenario, aircraft_id: int, bus_port: int) -> list[str]:
    """`python -m companion` arguments: the scenario's frame and flight envelope, the bus port."""
    ac, origin = scenario.aircraft, scenario.origin
    args = ["-m", "companion", "--id", str(aircraft_id), "--origin", f"{origin.lat!r},{origin.lon!r}"]
    args += ["--altitude", repr(ac.altitude_m), "--speed", repr(ac.speed_mps)]
    args += ["--turn-radius", repr(ac.turn_radius_m), "--max-turn", repr(ac.max_turn_deg)]
    return [*args, "--bus-port", str(bus_port)]


def gcs_args(scenario: Scenario, aircraft: str, data_dir: str, port: int, bus_port: int) -> list[str]:
    """`python -m gcs` arguments; `aircraft` is its --aircraft list (ids or id:host:port)."""
    origin = scenario.origin
    args = ["-m", "gcs", "--port", str(port), "--aircraft", aircraft, "--data-dir", data_dir]
    args += ["--origin", f"{origin.lat!r},{origin.lon!r},{origin.alt_m!r}"]
    return [*args, "--swarm-bus-port", str(bus_port)]


def scenario_path(options: UpOptions) -> Path:
    """Where the run's scenario is written for the ground station to start (`--autostart`)."""
    return options.data_dir / SCENARIO_NAME


def write_scenario(scenario: Scenario, options: UpOptions) -> None:
    scenario_path(options).write_text(json.dumps(scenario.model_dump(mode="json")))


def mavlink_key_path(options: UpOptions) -> Path | None:
    """Where the run's MAVLink signing passphrase is written, if the run signs."""
    return options.data_dir / MAVLINK_KEY_NAME if options.mavlink_signing else None


def process_specs(
    scenario: Scenario, options: UpOptions, epoch_s: float, placement: Placement | None = None
) -> list[ProcessSpec]:
    """This host's children: the Zenoh router if it runs here, vehicles, companions, then the
    ground station; one machine's swarm (no placement) all on loopback."""
    n = scenario.aircraft.count
    placement = placement or loopback_placement(n, options.bus)
    bus_port = placement.bus_port or options.bus_port
    clock = ["--speedup", repr(options.speedup)]
    shared = [*clock, "--epoch", repr(epoch_s), *key_args(options)]
    key_path = mavlink_key_path(options)
    signs = [] if key_path is None else ["--mavlink-signing-key-file", str(key_path)]
    vehicle_signs = [] if key_path is None else ["--signing-key-file", str(key_path), "--signing", "required"]
    push = [arg for host, port in placement.pushes(options) for arg in ("--out", f"udp:{host}:{port}")]
    serve = [] if placement.bind == HOST else ["--bind", placement.bind]
    specs = []
    if placement.router is not None:
        specs.append(
            ProcessSpec("zenoh-router", ("-m", "companion.net", "router", "--listen", placement.router))
        )
    specs += [
        ProcessSpec(f"vehicle-{i}", (*vehicle_args(scenario, i), *serve, *clock, *push, *vehicle_signs))
        for i in placement.aircraft
    ]
    for i in placement.aircraft:
        companion = [*companion_args(scenario, i, bus_port), *placement.bus_flags("--broadcast", i)]
        if placement.bind != HOST:
            companion += ["--vehicle", f"{placement.bind}:{vehicle_ports(i)[0]}"]
        specs.append(ProcessSpec(f"companion-{i}", (*companion, *shared, *signs)))
    if not placement.gcs:
        return specs
    ids = ",".join(
        str(i)
        if placement.vehicle_address(i) == HOST
        else f"{i}:{placement.vehicle_address(i)}:{vehicle_ports(i)[0]}"
        for i in range(1, n + 1)
    )
    gcs = gcs_args(scenario, ids, str(options.data_dir / "gcs"), options.gcs_port, bus_port)
    if options.gcs_watch:
        gcs += ["--watch", ",".join(f"{i}:{host}:{port}" for i, host, port in options.gcs_watch)]
    autostart = ["--autostart", str(scenario_path(options)), "--autostart-again"]
    where = ["--host", placement.bind, *placement.bus_flags("--swarm-bus-broadcast", 0)]
    specs.append(ProcessSpec("gcs", (*gcs, *where, *autostart, *shared, *signs)))
    return specs
