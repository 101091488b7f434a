"""`python -m gcs`: run the ground station with uvicorn (loopback by default).

Flags override SWARM_GCS_* variables. Without SWARM_GCS_TOKEN a token is generated and
printed once, with the map URL carrying it in the fragment (never sent to the server in logs).
`--replay DIR` serves only the map page and the replay of a `swarm run` output folder (no
vehicles, no bus, no store).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path
from typing import Any

import uvicorn
from fastapi import FastAPI
from pydantic import ValidationError

from companion.net.bus_args import BusConfig, add_bus_arguments
from companion.net.keys import MissingKeyError, resolve_key
from companion.net.udp import UdpBusConfig, open_broadcast_socket
from companion.net.zenoh_bus import ZenohBusError, check_listen
from gcs.app import SERVER_OPTIONS, create_app
from gcs.replay_app import create_replay_app
from gcs.replay_sources import RUN_FLIGHT, RunFolder, RunFolderError
from gcs.settings import GcsSettings, Origin, parse_aircraft_list, resolve_token
from station.scenario import ScenarioError
from vehicle.mavlink.signing import SigningKeyError, read_key_file
from vehicle.ports import GCS_HTTP_PORT


class NotHealthProbes(logging.Filter):
    """Keeps container health checks (`GET /healthz` every few seconds) out of the access log."""

    def filter(self, record: logging.LogRecord) -> bool:
        args = record.args
        return not (isinstance(args, tuple) and len(args) > 2 and args[2] == "/healthz")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m gcs",
        description="fixedwing-swarm ground station: REST API, telemetry WebSocket and live map.",
    )
    parser.add_argument("--host", help="bind address (default 127.0.0.1)")
    parser.add_argument("--port", type=int, help=f"HTTP port (default {GCS_HTTP_PORT})")
    parser.add_argument("--data-dir", type=Path, help="SQLite store and tlogs (default ./gcs-data)")
    parser.add_argument(
        "--aircraft",
        help="aircraft to connect to: ids, or id:host:port entries, comma separated (e.g. 1,2,3)",
    )
    parser.add_argument(
        "--watch",
        help="vehicles to show and log but not command (not in the swarm): ids or id:host:port entries",
    )
    parser.add_argument("--origin", help="local-plane origin LAT,LON[,ALT_M] (default: first aircraft home)")
    parser.add_argument(
        "--telemetry-rate-hz",
        type=float,
        help="most WebSocket frames a second (default 20)",
    )
    parser.add_argument("--max-body-bytes", type=int, help="request body limit (default 262144)")
    parser.add_argument("--tlog-max-bytes", type=int, help="size at which a tlog rotates")
    parser.add_argument("--tlog-keep-files", type=int, help="rotated tlogs kept per aircraft")
    parser.add_argument(
        "--swarm-bus-port",
        type=int,
        help="join the UDP swarm bus on this port (default: no bus, commands fail as undelivered)",
    )
    parser.add_argument("--swarm-bus-broadcast", help="swarm bus broadcast address (default 127.255.255.255)")
    add_bus_arguments(parser)
    parser.add_argument("--speedup", type=float, help="swarm clock rate, simulated s per wall s (default 1)")
    parser.add_argument("--epoch", type=float, help="swarm clock anchor, Unix s (as the companions)")
    parser.add_argument("--key-file", type=Path, help="swarm key file (default: SWARM_KEY)")
    parser.add_argument(
        "--mavlink-signing-key-file",
        type=Path,
        help="MAVLink 2 signing passphrase file: sign to the vehicles, drop their unsigned frames",
    )
    parser.add_argument(
        "--autostart",
        metavar="FILE|default",
        help="upload and start this scenario before the API opens ('default': swarm up's)",
    )
    parser.add_argument(
        "--autostart-again",
        action="store_true",
        default=None,
        help="start it even if a scenario of that name was started before (a fresh swarm)",
    )
    parser.add_argument(
        "--tile-url",
        help="basemap tile URL template for the live map, e.g. http://tiles.local/{z}/{x}/{y}.png"
        " (default: none, the local plane in metres)",
    )
    parser.add_argument(
        "--replay",
        type=Path,
        metavar="DIR",
        help="serve the map page replaying this swarm run output folder (report.json, tlogs/), nothing else",
    )
    parser.add_argument(
        "--insecure",
        dest="insecure_demo_key",
        action="store_true",
        default=None,
        help="demo only: use the public swarm key anyone can forge",
    )
    return parser


def settings_from_args(args: argparse.Namespace) -> GcsSettings:
    """Settings from the environment, overridden by every flag given."""
    overrides: dict[str, Any] = {
        key: value
        for key, value in vars(args).items()
        if value is not None and key not in ("aircraft", "watch", "origin", "replay")
    }
    for key in ("aircraft", "watch"):
        if getattr(args, key) is not None:
            overrides[key] = parse_aircraft_list(getattr(args, key))
    if args.origin is not None:
        parts = [float(p) for p in args.origin.split(",")]
        if len(parts) not in (2, 3):
            raise ValueError("--origin needs LAT,LON or LAT,LON,ALT_M")
        overrides["origin"] = Origin(lat=parts[0], lon=parts[1], alt_m=parts[2] if len(parts) == 3 else 0.0)
    return GcsSettings(**overrides)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        settings = settings_from_args(args)
    except (ValueError, ValidationError) as exc:
        print(f"python -m gcs: {exc}", file=sys.stderr)
        return 2
    if args.replay is not None:
        return serve_replay(args, settings)
    if (bus := settings.bus_config()) is not None:
        try:
            resolve_key(settings.key_file, insecure=settings.insecure_demo_key)
        except MissingKeyError as exc:
            print(f"python -m gcs: {exc}", file=sys.stderr)
            return 2
        try:
            probe_bus(bus)
        except (OSError, ZenohBusError) as exc:
            print(f"python -m gcs: {exc}", file=sys.stderr)
            return 1
    if settings.mavlink_signing_key_file is not None:
        try:
            read_key_file(settings.mavlink_signing_key_file)
        except SigningKeyError as exc:
            print(f"python -m gcs: {exc}", file=sys.stderr)
            return 2
    token, generated = resolve_token(settings)
    try:
        app = create_app(settings, token=token)
    except ScenarioError as exc:
        print(f"python -m gcs: {exc}", file=sys.stderr)
        return 2
    url = f"http://{settings.host}:{settings.port}/"
    if generated:
        print(f"ground station token (set SWARM_GCS_TOKEN to choose one): {token}", flush=True)
    print(f"ground station: {url}  (live map: {url}#token=<token>, API docs: {url}docs)", flush=True)
    return serve(app, settings)


def probe_bus(config: BusConfig) -> None:
    """Bind the bus's UDP socket (or Zenoh's listening ports) once, so an address or endpoint
    that cannot be used is one line here, not a traceback from the server's startup."""
    if isinstance(config, UdpBusConfig):
        open_broadcast_socket(config).close()
    else:
        check_listen(config)


def serve(app: FastAPI, settings: GcsSettings) -> int:
    """Serve until stopped (health probes kept out of the access log)."""
    logging.getLogger("uvicorn.access").addFilter(NotHealthProbes())
    uvicorn.run(app, host=settings.host, port=settings.port, log_level="info", **SERVER_OPTIONS)
    return 0


# flags that make no sense for a replay server (nothing to connect to, nothing to command)
LIVE_ONLY = (
    "aircraft",
    "watch",
    "swarm_bus_port",
    "bus",
    "autostart",
    "origin",
    "key_file",
    "mavlink_signing_key_file",
)


def serve_replay(args: argparse.Namespace, settings: GcsSettings) -> int:
    """`--replay DIR`: the page and the replay API of one run folder (see the module docstring)."""
    given = [f"--{name.replace('_', '-')}" for name in LIVE_ONLY if getattr(args, name) is not None]
    if given:
        print(
            f"python -m gcs: --replay serves a run folder; {', '.join(given)} not used with it",
            file=sys.stderr,
        )
        return 2
    try:
        folder = RunFolder(args.replay)
    except RunFolderError as exc:
        print(f"python -m gcs: {exc}", file=sys.stderr)
        return 2
    token, generated = resolve_token(settings)
    app = create_replay_app(folder, token, settings.tile_url)
    url = f"http://{settings.host}:{settings.port}/"
    if generated:
        print(f"replay token (set SWARM_GCS_TOKEN to choose one): {token}", flush=True)
    print(f"replay of {folder.entry.name}: {url}#replay={RUN_FLIGHT}&token=<token>", flush=True)
    return serve(app, settings)


if __name__ == "__main__":
    sys.exit(main())
