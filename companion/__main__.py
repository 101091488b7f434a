"""`python -m companion --id I ...`: one live companion beside vehicle I."""

from __future__ import annotations

import argparse
import asyncio
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from companion.agent import CompanionAgent
from companion.agent_config import AgentConfig
from companion.flight import FlightTuning
from companion.live import LiveCompanion, install_signal_handlers
from companion.net.bus_args import add_bus_arguments, bus_config_of
from companion.net.clock import SwarmClock
from companion.net.keys import MissingKeyError, resolve_key
from companion.net.schedule import Schedule
from companion.net.udp import LOOPBACK_BROADCAST, UdpBusConfig
from companion.net.zenoh_bus import ZenohBusError
from companion.planning.types import Kinematics
from vehicle.mavlink.signing import LinkSigning, SigningKeyError, SigningMode, read_key_file
from vehicle.ports import BUS_PORT, MAX_AIRCRAFT_ID, tcp_port


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m companion",
        description="The formation companion of one aircraft: MAVLink to its vehicle, bus to its peers.",
    )
    p.add_argument("--id", type=int, required=True, help="aircraft id (its vehicle's MAVLink system id)")
    p.add_argument(
        "--vehicle",
        default=None,
        metavar="HOST:PORT",
        help="the vehicle's MAVLink TCP address (default 127.0.0.1 and the id's TCP port, vehicle/ports.py)",
    )
    p.add_argument(
        "--origin", default="47.0,8.0", metavar="LAT,LON", help="scenario origin of the local plane"
    )
    p.add_argument("--altitude", type=float, default=300.0, help="formation altitude above home, m")
    p.add_argument("--speed", type=float, default=30.0, help="formation speed V, m/s")
    p.add_argument("--turn-radius", type=float, default=300.0, help="turn radius R, m")
    p.add_argument("--max-turn", type=float, default=90.0, help="largest turn per waypoint, degrees")
    p.add_argument("--bus-port", type=int, default=BUS_PORT, help="swarm bus UDP port")
    p.add_argument("--broadcast", default=LOOPBACK_BROADCAST, help="swarm bus broadcast address")
    p.add_argument("--bind", default=None, help="swarm bus bind address (default: the broadcast address)")
    add_bus_arguments(p)
    p.add_argument("--key-file", default=None, help="file holding the swarm key (else SWARM_KEY)")
    p.add_argument("--insecure", action="store_true", help="demo only: use the public demo key")
    p.add_argument("--speedup", type=float, default=1.0, help="swarm clock rate, simulated s per wall s")
    p.add_argument(
        "--epoch", type=float, default=None, help="swarm clock anchor, Unix s (same for every node)"
    )
    p.add_argument("--no-toa", action="store_true", help="no time-of-arrival airspeed loop")
    p.add_argument(
        "--mavlink-signing-key-file",
        type=Path,
        default=None,
        metavar="FILE",
        help="MAVLink 2 signing passphrase file: sign to the vehicle, drop what it sends unsigned",
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if not 1 <= args.id <= MAX_AIRCRAFT_ID:
            raise ValueError(f"--id {args.id}: aircraft ids are 1..{MAX_AIRCRAFT_ID}")
        lat, lon = (float(v) for v in args.origin.split(","))
        host, _, port = (args.vehicle or f"127.0.0.1:{tcp_port(args.id)}").rpartition(":")
        vehicle_port = int(port)
        if args.speedup <= 0:
            raise ValueError("--speedup must be positive")
        key = resolve_key(args.key_file, insecure=args.insecure)
        signing_file = args.mavlink_signing_key_file
        mavlink_key = None if signing_file is None else read_key_file(signing_file)
        bus = bus_config_of(args, UdpBusConfig(args.bus_port, args.broadcast, args.bind))
    except (MissingKeyError, SigningKeyError) as exc:
        print(f"companion: {exc}", file=sys.stderr)
        return 2
    except ValueError as exc:
        print(f"companion: bad argument: {exc}", file=sys.stderr)
        return 2
    config = AgentConfig(
        aircraft_id=args.id,
        origin_lat_deg=lat,
        origin_lon_deg=lon,
        kin=Kinematics(args.speed, args.turn_radius, args.max_turn),
        altitude_m=args.altitude,
        tuning=FlightTuning(toa_loop=not args.no_toa),
        schedule=Schedule().live(args.speedup),
    )
    clock = SwarmClock(time.time() if args.epoch is None else args.epoch, args.speedup)
    signing = None
    if mavlink_key is not None:
        signing = LinkSigning(mavlink_key, SigningMode.REQUIRED, time.time())
    live = LiveCompanion(
        CompanionAgent(config, mavlink_signing=signing),
        key,
        clock,
        vehicle_host=host or "127.0.0.1",
        vehicle_port=vehicle_port,
        bus_config=bus,
    )

    async def _main() -> None:
        install_signal_handlers(live)
        await live.run()

    try:
        asyncio.run(_main())
    except (OSError, ZenohBusError) as exc:
        print(f"companion {args.id}: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
