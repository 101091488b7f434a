"""The live swarm across hosts, measured: the figures of docs/multihost.md.

Network namespaces as hosts (tests/netns_hosts.py): three hosts with four aircraft each and
the ground station on a fourth, one `swarm up --host-file` per host, the kernel dropping a
share of every host's bus packets (iptables `statistic`). For each transport and loss level
one flight of two switches (line abreast -> inverted V -> V, tests/multihost_support.py):
each switch's time in swarm seconds, the ground station's formation error over 15 s of hold,
each companion's CPU share, the packets dropped. Root only.

Prints one JSON line per flight. Run:
    .venv/bin/python benchmarks/multihost.py [--transports udp,zenoh] [--loss 0,0.1,0.2] [--speedup 3]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from multihost_support import fly  # noqa: E402  (the test support, on the path above)
from netns_hosts import usable  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--transports", default="udp,zenoh")
    parser.add_argument("--loss", default="0,0.1,0.2", help="shares of bus packets dropped, comma separated")
    parser.add_argument("--speedup", type=float, default=3.0)
    args = parser.parse_args()
    if (why := usable()) is not None:
        print(f"multihost: network namespaces {why}", file=sys.stderr)
        return 2
    for transport in args.transports.split(","):
        for loss in (float(p) for p in args.loss.split(",")):
            with tempfile.TemporaryDirectory(prefix="multihost-") as work:
                try:
                    summary = fly(transport, loss, Path(work), speedup=args.speedup).summary()
                except AssertionError as exc:
                    summary = {"transport": transport, "loss": loss, "failed": str(exc).splitlines()[0]}
            print(json.dumps(summary), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
