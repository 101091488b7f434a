"""Command line of `python -m vehicle`: parse and check the arguments, build and run one vehicle.

Bad arguments and unusable ports end the process with one clear line on stderr and a non-zero
exit (2 for bad arguments or an unusable signing key file, 1 for a port in use or an aircraft
that cannot be built).
"""

from __future__ import annotations

import argparse
import asyncio
import errno
import math
import socket
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import cast

from vehicle.air import TURBULENCE_MODELS, Turbulence
from vehicle.live import LiveAircraft, LiveConfig, LiveVehicle, install_signal_handlers
from vehicle.mavlink.signing import LinkSigning, SigningKeyError, SigningMode, read_key_file
from vehicle.model import InitialState
from vehicle.ports import MAX_AIRCRAFT_ID, tcp_port, udp_port


class ArgumentError(ValueError):
    """An argument is malformed or out of range; the message names it."""


def _out_address(text: str) -> tuple[str, int]:
    """(IPv4 address, port) of `udp:HOST:PORT`. The name is resolved once here: datagrams that
    come back from that peer carry its address, and must land on the same link as the push."""
    scheme, _, rest = text.partition(":")
    host, _, port_text = rest.rpartition(":")
    if scheme != "udp" or not host or not port_text.isdigit() or not 0 < int(port_text) < 65536:
        raise argparse.ArgumentTypeError(f"expected udp:HOST:PORT, got {text!r}")
    try:
        address = socket.getaddrinfo(host, int(port_text), socket.AF_INET, socket.SOCK_DGRAM)[0][4][0]
    except (OSError, UnicodeError) as exc:
        raise argparse.ArgumentTypeError(f"cannot resolve {host!r} in {text!r}: {exc}") from None
    return str(address), int(port_text)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m vehicle",
        description=(
            "One simulated fixed-wing aircraft (JSBSim + autopilot) served over MAVLink 2 on "
            "TCP 5760+10*(id-1) and UDP 14600+id."
        ),
    )
    parser.add_argument(
        "--id", type=int, required=True, help=f"aircraft id = MAVLink system id (1..{MAX_AIRCRAFT_ID})"
    )
    parser.add_argument("--speedup", type=float, default=1.0, help="simulated seconds per wall second")
    parser.add_argument("--bind", default="127.0.0.1", help="address to serve on (0.0.0.0 in containers)")
    parser.add_argument("--lat", type=float, default=47.0, help="home latitude, degrees")
    parser.add_argument("--lon", type=float, default=8.0, help="home longitude, degrees")
    parser.add_argument("--alt", type=float, default=0.0, help="home (ground) altitude MSL, metres")
    parser.add_argument("--heading", type=float, default=90.0, help="initial heading, degrees (0 = north)")
    parser.add_argument("--speed", type=float, default=30.0, help="initial airspeed when airborne, m/s")
    parser.add_argument(
        "--airborne-alt",
        type=float,
        default=None,
        metavar="M",
        help="start in flight this many metres above home (default: on the catapult, disarmed)",
    )
    parser.add_argument("--params-file", type=Path, default=None, help="JSON file the parameters persist in")
    parser.add_argument("--wind-north", type=float, default=0.0, metavar="M/S", help="wind toward north")
    parser.add_argument("--wind-east", type=float, default=0.0, metavar="M/S", help="wind toward east")
    parser.add_argument(
        "--turbulence",
        choices=sorted(TURBULENCE_MODELS),
        default=None,
        help="JSBSim turbulence model (default: none); docs/vehicle.md",
    )
    parser.add_argument(
        "--turbulence-severity", type=int, default=4, metavar="N", help="severity index 0..7 (4: moderate)"
    )
    parser.add_argument(
        "--turbulence-wind20", type=float, default=15.4, metavar="M/S", help="wind 20 ft above ground"
    )
    parser.add_argument("--turbulence-seed", type=int, default=0, metavar="S", help="seed of the gusts")
    parser.add_argument(
        "--out",
        type=_out_address,
        action="append",
        default=[],
        metavar="udp:HOST:PORT",
        help="also push MAVLink to this UDP address (repeatable)",
    )
    parser.add_argument(
        "--status-every",
        type=float,
        default=10.0,
        metavar="S",
        help="wall seconds between progress lines (0: none)",
    )
    parser.add_argument(
        "--signing-key-file",
        type=Path,
        default=None,
        metavar="FILE",
        help="MAVLink 2 signing: the passphrase file (one line); sign everything sent",
    )
    parser.add_argument(
        "--signing",
        choices=[m.value for m in SigningMode],
        default=None,
        help="with --signing-key-file: drop unsigned input (required, the default) or serve it too",
    )
    return parser


def check(args: argparse.Namespace) -> None:
    """Range checks argparse cannot express; raises ArgumentError naming the argument."""
    finite = {k: v for k, v in vars(args).items() if isinstance(v, float)}
    for name, value in finite.items():
        if not math.isfinite(value):
            raise ArgumentError(f"--{name.replace('_', '-')} must be a finite number")
    if not 1 <= args.id <= MAX_AIRCRAFT_ID:
        raise ArgumentError(f"--id must be 1..{MAX_AIRCRAFT_ID}, got {args.id}")
    if not 0.0 < args.speedup <= 1000.0:
        raise ArgumentError(f"--speedup must be in (0, 1000], got {args.speedup:g}")
    if not -90.0 <= args.lat <= 90.0:
        raise ArgumentError(f"--lat must be -90..90, got {args.lat:g}")
    if not -180.0 <= args.lon <= 180.0:
        raise ArgumentError(f"--lon must be -180..180, got {args.lon:g}")
    if not -500.0 <= args.alt <= 9000.0:
        raise ArgumentError(f"--alt must be -500..9000 m, got {args.alt:g}")
    if not 0.0 < args.speed <= 100.0:
        raise ArgumentError(f"--speed must be in (0, 100] m/s, got {args.speed:g}")
    if args.airborne_alt is not None and not 0.0 < args.airborne_alt <= 10_000.0:
        raise ArgumentError(f"--airborne-alt must be in (0, 10000] m, got {args.airborne_alt:g}")
    if args.status_every < 0:
        raise ArgumentError("--status-every must be >= 0")
    if args.params_file is not None and not args.params_file.parent.is_dir():
        raise ArgumentError(f"--params-file: directory {args.params_file.parent} does not exist")
    if args.signing is not None and args.signing_key_file is None:
        raise ArgumentError("--signing needs --signing-key-file")
    for name in ("wind_north", "wind_east"):
        if abs(getattr(args, name)) > 40.0:
            raise ArgumentError(f"--{name.replace('_', '-')} must be within +-40 m/s")
    try:
        turbulence(args)
    except ValueError as exc:
        raise ArgumentError(f"--turbulence: {exc}") from None


def turbulence(args: argparse.Namespace) -> Turbulence | None:
    """The turbulence the flags ask for; ValueError naming what is out of range."""
    if args.turbulence is None:
        return None
    return Turbulence(args.turbulence, args.turbulence_severity, args.turbulence_wind20, args.turbulence_seed)


def signing(args: argparse.Namespace) -> LinkSigning | None:
    """The endpoint's signing from --signing-key-file / --signing; ArgumentError if unusable."""
    if args.signing_key_file is None:
        return None
    try:
        key = read_key_file(args.signing_key_file)
    except SigningKeyError as exc:
        raise ArgumentError(f"--signing-key-file: {exc}") from None
    return LinkSigning(key, SigningMode(args.signing or SigningMode.REQUIRED.value), time.time())


def initial_state(args: argparse.Namespace) -> InitialState:
    return InitialState(
        lat_deg=args.lat,
        lon_deg=args.lon,
        alt_msl_m=args.alt,
        heading_deg=args.heading % 360.0,
        airborne_alt_rel_m=args.airborne_alt,
        speed_mps=args.speed,
    )


def _fail(text: str, code: int) -> int:
    print(f"python -m vehicle: error: {text}", file=sys.stderr, flush=True)
    return code


async def _serve(vehicle: LiveVehicle) -> None:
    stop = asyncio.Event()
    install_signal_handlers(stop)
    await vehicle.run(stop)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)  # exits 2 with a usage line on malformed arguments
    try:
        check(args)
        link_signing = signing(args)
    except ArgumentError as exc:
        return _fail(str(exc), 2)
    try:
        return _run(args, link_signing)
    except KeyboardInterrupt:  # Ctrl-C before the signal handlers were installed (while loading)
        return 130


def _run(args: argparse.Namespace, link_signing: LinkSigning | None) -> int:
    from vehicle.aircraft import Aircraft  # JSBSim loads here, after the arguments are known good
    from vehicle.mavlink import MavlinkEndpoint

    try:
        aircraft = Aircraft(initial_state(args), params_path=args.params_file)
    except (OSError, ValueError, RuntimeError) as exc:
        return _fail(f"cannot build the aircraft: {exc}", 1)
    if args.wind_north or args.wind_east:
        aircraft.set_wind_ned(args.wind_north, args.wind_east, 0.0)
    gusts = turbulence(args)
    if gusts is not None:
        aircraft.set_turbulence(gusts)
    # Aircraft.params is a Params (a ParamStore); the Protocol declares the attribute mutable, so
    # mypy holds it invariant. The cast states what is true at run time; see docs/vehicle.md.
    control = cast(LiveAircraft, aircraft)

    def notice(text: str) -> None:  # control changes and failsafes, in the vehicle's own log
        print(f"vehicle {args.id}: t={aircraft.sim_time_s:.1f}s {text}", flush=True)

    endpoint = MavlinkEndpoint(control, args.id, 1, signing=link_signing, notice=notice)
    config = LiveConfig(args.id, args.speedup, args.bind, list(args.out), args.status_every)
    vehicle = LiveVehicle(control, endpoint, config)
    try:
        asyncio.run(_serve(vehicle))
    except OSError as exc:
        if exc.errno == errno.EADDRINUSE:
            return _fail(
                f"port in use: tcp {tcp_port(args.id)} or udp {udp_port(args.id)} on {args.bind} "
                f"(is vehicle {args.id} already running?)",
                1,
            )
        return _fail(f"cannot serve on {args.bind}: {exc.strerror or exc}", 1)
    return 0
