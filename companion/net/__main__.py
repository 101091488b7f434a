"""Bus tools: `python -m companion.net listen` (a monitor) and `send` (put one message on the bus).

listen: a listen-only node (id 0) on the shared broadcast port; it verifies signatures and
replay state like any node, prints `{"ready": true}` once bound, then one JSON line
{"sender", "counter", "sent_s", "type", "message"} per verified message, and the counters
({"stats": {...}}) when it stops (after --count messages, --timeout seconds, or Ctrl-C).

send: seals one message as node --id and broadcasts it --repeat times, e.g.
    python -m companion.net send --id 255 --type Command \\
        --fields '{"command_id": 1, "kind": "drop", "body": {"aircraft": [3]}}'
Both need the swarm key like every node (--key-file, SWARM_KEY, or --insecure for a demo), and
take the bus flags of every node (`--bus zenoh --zenoh-connect ...`).

router: a Zenoh router for a bus over Zenoh in client mode (routed networks, Kubernetes), e.g.
    python -m companion.net router --listen tcp/0.0.0.0:7447
It carries frames only (it holds no key and verifies nothing); prints `{"ready": true}` once
listening and runs until Ctrl-C or SIGTERM.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import json
import signal
import sys
import threading
import time

from companion.net.bus import SwarmBus
from companion.net.bus_args import BusConfig, add_bus_arguments, bus_config_of, flag_type, zenoh_endpoints
from companion.net.keys import MissingKeyError, resolve_key
from companion.net.messages import GCS_ID, MESSAGE_TYPES, Message
from companion.net.udp import LOOPBACK_BROADCAST, UdpBusConfig
from companion.net.zenoh_bus import ZenohBusConfig, ZenohBusError, close_session, open_session
from vehicle.ports import BUS_PORT, MAX_AIRCRAFT_ID, ZENOH_ROUTER_PORT

TYPES_BY_NAME = {cls.__name__: cls for cls in MESSAGE_TYPES.values()}


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m companion.net",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True)
    listen = sub.add_parser("listen", help="print verified bus messages as JSON lines")
    send = sub.add_parser("send", help="broadcast one message")
    for p in (listen, send):
        p.add_argument("--port", type=int, default=BUS_PORT)
        p.add_argument("--broadcast", default=LOOPBACK_BROADCAST, help="broadcast address of the bus")
        p.add_argument("--bind", default=None, help="bind address (default: the broadcast address)")
        p.add_argument("--key-file", default=None, help="file holding the swarm key (else SWARM_KEY)")
        p.add_argument("--insecure", action="store_true", help="demo only: the public demo key")
        add_bus_arguments(p)
    router = sub.add_parser("router", help="a Zenoh router for a bus over Zenoh")
    router.add_argument(
        "--listen",
        type=flag_type(zenoh_endpoints),
        default=(f"tcp/0.0.0.0:{ZENOH_ROUTER_PORT}",),
        metavar="ENDPOINT[,ENDPOINT...]",
        help=f"endpoints to listen on (default tcp/0.0.0.0:{ZENOH_ROUTER_PORT})",
    )
    listen.add_argument("--count", type=int, default=0, help="stop after this many messages (0: never)")
    listen.add_argument("--timeout", type=float, default=0.0, help="stop after this many seconds (0: never)")
    send.add_argument(
        "--id",
        type=int,
        required=True,
        help=f"sender id: 1..{MAX_AIRCRAFT_ID} aircraft, {GCS_ID} ground station",
    )
    send.add_argument("--type", choices=sorted(TYPES_BY_NAME), required=True)
    send.add_argument("--fields", required=True, help="the message's fields as a JSON object")
    send.add_argument("--repeat", type=int, default=1)
    send.add_argument("--interval", type=float, default=0.1, help="seconds between repeats")
    return parser.parse_args(argv)


def config_of(args: argparse.Namespace) -> BusConfig:
    return bus_config_of(
        args, UdpBusConfig(port=args.port, broadcast_addr=args.broadcast, bind_addr=args.bind)
    )


def run_router(listen: tuple[str, ...]) -> int:
    """Route until SIGINT or SIGTERM."""
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    try:
        session = open_session(ZenohBusConfig(mode="router", listen=listen, multicast_scouting=False))
    except ZenohBusError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(json.dumps({"ready": True, "listen": list(listen)}), flush=True)
    try:
        stop.wait()
    finally:
        close_session(session)
    return 0


async def listen(config: BusConfig, args: argparse.Namespace, key: bytes) -> dict[str, object]:
    """Print messages until --count or --timeout; return the counters."""
    bus = await SwarmBus.live(node_id=0, key=key, config=config)
    print(json.dumps({"ready": True}), flush=True)
    seen = 0
    try:
        async with asyncio.timeout(args.timeout or None):
            while not args.count or seen < args.count:
                env = await bus.recv(time.time)
                seen += 1
                line = {
                    "sender": env.sender_id,
                    "counter": env.counter,
                    "sent_s": env.sent_s,
                    "type": type(env.message).__name__,
                    "message": dataclasses.asdict(env.message),
                }
                print(json.dumps(line), flush=True)
    except TimeoutError:
        pass
    finally:
        bus.close()
    return bus.stats.detail()


async def send(
    config: BusConfig, args: argparse.Namespace, key: bytes, message: Message
) -> dict[str, object]:
    """Broadcast `message` --repeat times; return the counters."""
    with await SwarmBus.live(node_id=args.id, key=key, config=config) as bus:
        for i in range(args.repeat):
            if i:
                await asyncio.sleep(args.interval)
            bus.send(message, time.time())
        await asyncio.sleep(0)  # let the loop flush the last datagram
        return bus.stats.detail()


def build_message(type_name: str, fields_json: str) -> Message:
    """The message of `type_name` from a JSON object of its fields; ValueError if it does not fit."""
    try:
        fields = json.loads(fields_json)
        if not isinstance(fields, dict):
            raise ValueError("--fields must be a JSON object")
        return TYPES_BY_NAME[type_name](**fields)
    except (json.JSONDecodeError, TypeError) as exc:
        raise ValueError(f"bad --fields for {type_name}: {exc}") from exc


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.command == "router":
        return run_router(args.listen)
    try:
        key = resolve_key(args.key_file, insecure=args.insecure)
        message = build_message(args.type, args.fields) if args.command == "send" else None
        config = config_of(args)
    except (MissingKeyError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    with contextlib.suppress(KeyboardInterrupt):
        try:
            stats = asyncio.run(
                listen(config, args, key) if message is None else send(config, args, key, message)
            )
        except (OSError, ZenohBusError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 1
        print(json.dumps({"stats": stats}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
