"""A process without the swarm key attacking the bus: `python tests/bus_attacker.py PORT SECONDS`.

It sniffs genuine frames (anyone on the host can), then keeps sending forged frames (signed
with a wrong key), exact replays of genuine frames, and genuine frames with one byte flipped.
Prints the number of frames it sent.
"""

from __future__ import annotations

import random
import sys
import time

from companion.net.messages import Command
from companion.net.udp import UdpBusConfig, open_broadcast_socket
from companion.net.wire import encode


def main(port: int, seconds: float) -> int:
    config = UdpBusConfig(port)
    sock = open_broadcast_socket(config)
    target = (config.broadcast_addr, port)
    rng = random.Random(3)
    captured: list[bytes] = []
    sent = counter = 0
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            while True:
                captured.append(sock.recvfrom(65536)[0])
                captured = captured[-20:]
        except BlockingIOError:
            pass
        counter += 1
        forged = encode(
            Command(99, "switch", {"formation": {"shape": "column"}}),
            key=b"not-the-swarm-key-at-all",
            sender_id=255,
            epoch=int(time.time() * 1000) + 10**6,
            counter=counter,
            sent_s=time.time(),
        )
        sock.sendto(forged, target)
        sent += 1
        for frame in captured[-3:]:
            sock.sendto(frame, target)
            mutated = bytearray(frame)
            mutated[rng.randrange(len(mutated))] ^= 0x5A
            sock.sendto(bytes(mutated), target)
            sent += 2
        time.sleep(0.05)
    print(sent, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(int(sys.argv[1]), float(sys.argv[2])))
