"""Telemetry encode cost with and without MAVLink 2 signing: µs per message on the fast path.

Builds every default telemetry message of one vehicle (TelemetrySource.build -> Encoder.pack_fields
for fixed-size messages) from one state read, many times over, with an unsigned encoder and with a
signing one, and prints one JSON line per case:
{"benchmark": "mavlink_signing", "case": ..., "messages": n, "us_per_message": x}
Run: .venv/bin/python benchmarks/mavlink_signing.py [--rounds N] [--repeat K]
"""

from __future__ import annotations

import argparse
import json
import time

from tests.mavlink_support import KinematicAircraft
from vehicle.mavlink.codec import Encoder
from vehicle.mavlink.signing import LinkSigning, SigningMode, key_from_passphrase
from vehicle.mavlink.telemetry import TelemetrySource

UNIX_S = 1_767_225_600.0


def measure(case: str, source: TelemetrySource, rounds: int, repeat: int) -> float:
    """Best of `repeat` (the machine is shared; the minimum is the least disturbed)."""
    ids = source.message_ids()
    source.refresh()
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        for _ in range(rounds):
            for msg_id in ids:
                source.build(msg_id)
        best = min(best, time.perf_counter() - start)
    n = rounds * len(ids)
    us = best / n * 1e6
    print(
        json.dumps(
            {"benchmark": "mavlink_signing", "case": case, "messages": n, "us_per_message": round(us, 3)}
        )
    )
    return us


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rounds", type=int, default=5000)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    aircraft = KinematicAircraft()
    signing = LinkSigning(key_from_passphrase("benchmark-passphrase"), SigningMode.REQUIRED, UNIX_S)
    plain = measure("unsigned", TelemetrySource(aircraft, Encoder(3, 1), 0.0), args.rounds, args.repeat)
    signed = measure(
        "signed", TelemetrySource(aircraft, Encoder(3, 1, signing.signer), 0.0), args.rounds, args.repeat
    )
    print(
        json.dumps(
            {"benchmark": "mavlink_signing", "case": "overhead", "us_per_message": round(signed - plain, 3)}
        )
    )


if __name__ == "__main__":
    main()
