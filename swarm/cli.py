"""The `swarm` command line. Each subcommand is a thin shell over a module that does the work."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from vehicle.ports import BUS_PORT, GCS_HTTP_PORT


class BusChoice(StrEnum):
    """`swarm up --bus`: the transports of companion/net (companion.net.bus_args.BusKind)."""

    udp = "udp"
    zenoh = "zenoh"


app = typer.Typer(
    name="swarm",
    help="Fixed-wing UAV swarm formation flight: plan, run and fly swarms.",
    no_args_is_help=True,
    add_completion=False,
    rich_markup_mode=None,  # plain click output: a usage error is "Error: ..." lines, not a box
)


# Options `swarm up` and `swarm compose` share.
CountOption = Annotated[
    int | None, typer.Option("-n", "--count", help="aircraft (default 12; with --scenario: its count)")
]
GcsPortOption = Annotated[int, typer.Option("--gcs-port", help="ground station HTTP port")]
BusPortOption = Annotated[int, typer.Option("--bus-port", help="swarm bus UDP port")]


@app.callback()
def _root() -> None:
    """Fixed-wing UAV swarm formation flight."""


@app.command("plan")
def plan(
    scenario: Annotated[str, typer.Argument(help="scenario file (YAML or JSON)")],
    as_json: Annotated[
        bool, typer.Option("--json", help="print the plan JSON (docs/architecture.md) instead of a table")
    ] = False,
    command: Annotated[
        int, typer.Option("--command", "-k", help="which timeline command, 1 = the first (default)", min=1)
    ] = 1,
) -> None:
    """Plan one timeline command (no flight): from the initial state, or from the end of the one before."""
    from rich.console import Console

    from swarm.plan_cmd import run_plan

    raise typer.Exit(run_plan(scenario, as_json, command, Console(stderr=False)))


@app.command("run")
def run(
    scenario: Annotated[str, typer.Argument(help="scenario file (YAML or JSON)")],
    out: Annotated[Path, typer.Option("--out", "-o", help="output directory")] = Path("out"),
    seed: Annotated[int, typer.Option("--seed", "-s", help="seed of the network fault injection")] = 0,
    wind_east: Annotated[
        float, typer.Option("--wind-east", help="steady wind blowing toward east, m/s")
    ] = 0.0,
    wind_north: Annotated[
        float, typer.Option("--wind-north", help="steady wind blowing toward north, m/s")
    ] = 0.0,
    no_toa: Annotated[
        bool, typer.Option("--no-toa", help="fly open loop: no time-of-arrival airspeed loop")
    ] = False,
    hold: Annotated[
        float, typer.Option("--hold", help="formation hold measured after each command, s")
    ] = 60.0,
    max_time: Annotated[
        float, typer.Option("--max-time", help="stop after this much simulated time, s")
    ] = 3600.0,
    mavlink_signing: Annotated[
        bool, typer.Option("--mavlink-signing", help="every vehicle requires signed MAVLink; companions sign")
    ] = False,
) -> None:
    """Fly a scenario headless in the lockstep runtime: DIR/report.json, trajectories.png, tlogs/."""
    from rich.console import Console

    from swarm.run_cmd import run_scenario

    code = run_scenario(
        scenario,
        out,
        seed,
        Console(),
        wind_east_mps=wind_east,
        wind_north_mps=wind_north,
        toa_loop=not no_toa,
        hold_s=hold,
        max_time_s=max_time,
        mavlink_signing=mavlink_signing,
    )
    raise typer.Exit(code)


@app.command("replay")
def replay(
    directory: Annotated[Path, typer.Argument(help="a `swarm run` output folder (report.json, tlogs/)")],
    port: Annotated[int, typer.Option("--port", help="HTTP port of the replay page")] = GCS_HTTP_PORT,
    host: Annotated[str, typer.Option("--host", help="bind address")] = "127.0.0.1",
) -> None:
    """Replay a run on the ground station's map page (python -m gcs --replay DIR); Ctrl-C stops it."""
    from swarm.replay_cmd import run_replay

    raise typer.Exit(run_replay(directory, host, port, typer.echo))


@app.command("sweep")
def sweep(
    spec: Annotated[str, typer.Argument(help="sweep SPEC (YAML; docs/sweep.md)")],
    out: Annotated[Path, typer.Option("--out", "-o", help="output directory")] = Path("sweep-out"),
    workers: Annotated[
        int | None, typer.Option("--workers", "-w", help="runs in parallel (default: every CPU)", min=1)
    ] = None,
    address: Annotated[
        str | None, typer.Option("--address", help="join a Ray cluster: auto, HOST:PORT or ray://HOST:PORT")
    ] = None,
    resume: Annotated[bool, typer.Option("--resume", help="keep DIR's rows and fly only the rest")] = False,
    keep_runs: Annotated[
        bool, typer.Option("--keep-runs", help="keep each run's report.json, trajectories.png, tlogs/")
    ] = False,
) -> None:
    """Monte Carlo study on Ray: every point of SPEC flown as `swarm run` does; DIR/runs.parquet, summary."""
    from rich.console import Console

    from swarm.sweep_run import SweepOptions, run_sweep

    options = SweepOptions(out, workers, address, resume, keep_runs)
    raise typer.Exit(run_sweep(spec, options, Console()))


@app.command("up")
def up(
    count: CountOption = None,
    scenario: Annotated[
        Path | None, typer.Option("--scenario", help="scenario file to fly (YAML or JSON)")
    ] = None,
    speedup: Annotated[float, typer.Option("--speedup", help="simulated seconds per wall second")] = 1.0,
    gcs_port: GcsPortOption = GCS_HTTP_PORT,
    bus_port: BusPortOption = BUS_PORT,
    data_dir: Annotated[
        Path, typer.Option("--data-dir", help="logs/, the ground station's store, swarm.json")
    ] = Path("swarm-data"),
    key_file: Annotated[
        Path | None, typer.Option("--key-file", help="swarm key file (default: SWARM_KEY)")
    ] = None,
    insecure: Annotated[
        bool, typer.Option("--insecure", help="demo only: the public swarm key anyone can forge")
    ] = False,
    gcs_udp: Annotated[
        list[str] | None,
        typer.Option(
            "--gcs-udp",
            metavar="HOST:PORT",
            help="push every aircraft's MAVLink here (repeatable; default 127.0.0.1:14550, QGroundControl's)",
        ),
    ] = None,
    no_gcs_udp: Annotated[bool, typer.Option("--no-gcs-udp", help="push MAVLink nowhere")] = False,
    gcs_watch: Annotated[
        list[str] | None,
        typer.Option(
            "--gcs-watch",
            metavar="ID:HOST:PORT",
            help="the ground station also shows and logs this vehicle (MAVLink TCP); not flown (repeatable)",
        ),
    ] = None,
    mavlink_signing: Annotated[
        bool,
        typer.Option(
            "--mavlink-signing", help="require MAVLink 2 signing on every vehicle (key file in --data-dir)"
        ),
    ] = False,
    bus: Annotated[
        BusChoice,
        typer.Option(
            "--bus", help="swarm bus: udp broadcast on loopback, or zenoh through a router on loopback"
        ),
    ] = BusChoice.udp,
    host_file: Annotated[
        Path | None,
        typer.Option(
            "--host-file",
            help="a swarm over several hosts (docs/multihost.md): start this host's part of it",
        ),
    ] = None,
    host_name: Annotated[
        str | None,
        typer.Option("--host", help="which host of --host-file this is (default: this machine's hostname)"),
    ] = None,
) -> None:
    """Start the whole swarm as local processes (vehicles, companions, ground station); Ctrl-C stops it.
    With --host-file, this host's part of a swarm spread over several hosts."""
    from swarm.up import run_up
    from swarm.up_plan import UpError, UpOptions, parse_udp_address, parse_watch

    try:
        pushes = () if no_gcs_udp else tuple(parse_udp_address(a) for a in gcs_udp or []) or None
        watched = tuple(parse_watch(a) for a in gcs_watch or [])
        if no_gcs_udp and gcs_udp:
            raise UpError("--gcs-udp and --no-gcs-udp exclude each other")
    except UpError as exc:
        typer.echo(f"swarm up: error: {exc}", err=True)
        raise typer.Exit(2) from None

    options = UpOptions(
        count=count,
        scenario_path=scenario,
        speedup=speedup,
        gcs_port=gcs_port,
        bus_port=bus_port,
        data_dir=data_dir,
        key_file=key_file.absolute() if key_file is not None else None,
        insecure=insecure,
        gcs_udp=pushes,
        mavlink_signing=mavlink_signing,
        gcs_watch=watched,
        bus="zenoh" if bus is BusChoice.zenoh else "udp",
        host_file=host_file,
        host_name=host_name,
    )
    raise typer.Exit(run_up(options))


@app.command("compose")
def compose(
    count: CountOption = None,
    scenario: Annotated[
        Path | None, typer.Option("--scenario", help="scenario file the ground station starts (YAML or JSON)")
    ] = None,
    out: Annotated[
        str, typer.Option("--out", "-o", help="file to write, '-' for stdout")
    ] = "docker-compose.yml",
    gcs_port: GcsPortOption = GCS_HTTP_PORT,
    bus_port: BusPortOption = BUS_PORT,
    no_gcs_udp: Annotated[
        bool, typer.Option("--no-gcs-udp", help="vehicles push no MAVLink to the host's UDP 14550")
    ] = False,
    mavlink_signing: Annotated[
        bool,
        typer.Option(
            "--mavlink-signing",
            help="every vehicle requires MAVLink signing (passphrase: SWARM_MAVLINK_KEY_FILE)",
        ),
    ] = False,
    bus: Annotated[
        BusChoice,
        typer.Option(
            "--bus", help="swarm bus: udp broadcast on the compose network, or zenoh via a router service"
        ),
    ] = BusChoice.udp,
) -> None:
    """Write a docker-compose.yml for N aircraft (or a scenario): vehicles, companions, ground station."""
    from swarm.compose import ComposeOptions
    from swarm.compose_cmd import write_compose

    options = ComposeOptions(
        gcs_port,
        bus_port,
        gcs_udp=not no_gcs_udp,
        mavlink_signing=mavlink_signing,
        bus="zenoh" if bus is BusChoice.zenoh else "udp",
    )
    raise typer.Exit(write_compose(count, scenario, out, options))


@app.command("k8s")
def k8s(
    count: Annotated[
        int | None,
        typer.Option("-n", "--count", help="aircraft, 1..250 (default 12; with --scenario: its count)"),
    ] = None,
    scenario: Annotated[
        Path | None, typer.Option("--scenario", help="scenario file the ground station starts (YAML or JSON)")
    ] = None,
    out: Annotated[str, typer.Option("--out", "-o", help="file to write, '-' for stdout")] = "swarm-k8s.yaml",
    image: Annotated[
        str, typer.Option("--image", help="the image every container runs (built from the Dockerfile)")
    ] = "fixedwing-swarm:latest",
    namespace: Annotated[
        str | None, typer.Option("--namespace", help="namespace of every object (default: kubectl's)")
    ] = None,
    speedup: Annotated[float, typer.Option("--speedup", help="simulated seconds per wall second")] = 1.0,
    mavlink_signing: Annotated[
        bool,
        typer.Option(
            "--mavlink-signing",
            help="every vehicle requires MAVLink signing (passphrase: the Secret's mavlink-signing)",
        ),
    ] = False,
) -> None:
    """Write Kubernetes manifests for N aircraft (or a scenario): aircraft, Zenoh router, ground station."""
    from swarm.k8s import K8sOptions
    from swarm.k8s_cmd import write_k8s

    options = K8sOptions(image, namespace, speedup, mavlink_signing)
    raise typer.Exit(write_k8s(count, scenario, out, options))


def main() -> None:
    app()
