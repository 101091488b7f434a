"""Bus monitor: `python -m companion.net listen` prints every verified message as a JSON line.

A listen-only node (id 0) on the shared broadcast port: it verifies signatures and replay
state like any node, prints {"sender", "counter", "sent_s", "type", "message"} per message,
`{"ready": true}` once bound, and the counters ({"stats": {...}}) when it stops (after
--count messages, --timeout seconds, or Ctrl-C). Needs the swarm key like every node.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import json
import sys
import time

from companion.net.bus import SwarmBus
from companion.net.keys import MissingKeyError, resolve_key
from companion.net.udp import DEFAULT_PORT, LOOPBACK_BROADCAST, UdpBusConfig


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m companion.net", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    listen = sub.add_parser("listen", help="print verified bus messages as JSON lines")
    listen.add_argument("--port", type=int, default=DEFAULT_PORT)
    listen.add_argument("--broadcast", default=LOOPBACK_BROADCAST, help="broadcast address of the bus")
    listen.add_argument("--bind", default=None, help="bind address (default: the broadcast address)")
    listen.add_argument("--key-file", default=None, help="file holding the swarm key (else SWARM_KEY)")
    listen.add_argument("--insecure", action="store_true", help="demo only: the public demo key")
    listen.add_argument("--count", type=int, default=0, help="stop after this many messages (0: never)")
    listen.add_argument("--timeout", type=float, default=0.0, help="stop after this many seconds (0: never)")
    return parser.parse_args(argv)


async def listen(args: argparse.Namespace, key: bytes) -> dict[str, object]:
    """Print messages until --count or --timeout; return the counters."""
    config = UdpBusConfig(port=args.port, broadcast_addr=args.broadcast, bind_addr=args.bind)
    bus = await SwarmBus.udp(node_id=0, key=key, config=config)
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


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        key = resolve_key(args.key_file, insecure=args.insecure)
    except MissingKeyError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    with contextlib.suppress(KeyboardInterrupt):
        stats = asyncio.run(listen(args, key))
        print(json.dumps({"stats": stats}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
