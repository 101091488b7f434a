"""Full parameter download from one live vehicle: the FTP parameter file against the fallback.

Starts `python -m vehicle` (airborne, so telemetry streams alongside as it would in flight) and
connects one pymavlink client over TCP. Each round times two downloads of every parameter:

- ftp: OpenFileRO `@PARAM/param.pck?withdefaults=1`, BurstReadFile until the end, decode
  (MAVProxy's own decoder), TerminateSession - what MAVProxy and QGroundControl do first;
- fallback: what they do when FTP is refused: OpenFileRO of a file the vehicle does not serve,
  its NAK, then PARAM_REQUEST_LIST until every index has arrived.

The rounds alternate so load from other processes falls on both alike. Prints the median, the
minimum and the 90th percentile of each and the ratio of the medians; it asserts nothing.

    .venv/bin/python benchmarks/param_download.py [--id 210] [--rounds 30]
"""

from __future__ import annotations

import argparse
import socket
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

from MAVProxy.modules.lib.param_ftp import ftp_param_decode
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from vehicle.mavlink.ftp import FtpPayload
from vehicle.ports import tcp_port

M = mavlink2
ROOT = Path(__file__).resolve().parents[1]
TIMEOUT_S = 10.0


class FtpClient:
    """Just enough of a MAVLink FTP client for one download, on a pymavlink connection."""

    def __init__(self, conn: mavutil.mavfile, vehicle_id: int) -> None:
        self.conn, self.vehicle_id, self.seq = conn, vehicle_id, 0

    def request(self, opcode: int, data: bytes = b"", size: int | None = None, offset: int = 0) -> None:
        self.seq = (self.seq + 1) & 0xFFFF
        payload = FtpPayload(self.seq, 0, opcode, len(data) if size is None else size, 0, False, offset, data)
        self.conn.mav.file_transfer_protocol_send(0, self.vehicle_id, 1, payload.encode())

    def reply(self) -> FtpPayload:
        msg = self.conn.recv_match(type="FILE_TRANSFER_PROTOCOL", blocking=True, timeout=TIMEOUT_S)
        if msg is None:
            raise TimeoutError("no FTP reply")
        reply = FtpPayload.decode(msg.payload)
        self.seq = reply.seq
        return reply

    def get(self, path: str) -> bytes | None:
        """The file's bytes, or None when the vehicle refuses to open it."""
        self.request(M.MAV_FTP_OPCODE_OPENFILERO, path.encode())
        if self.reply().opcode != M.MAV_FTP_OPCODE_ACK:
            return None
        data = b""
        self.request(M.MAV_FTP_OPCODE_BURSTREADFILE, size=239)
        while True:
            packet = self.reply()
            if packet.opcode == M.MAV_FTP_OPCODE_NAK:  # EOF on a packet boundary
                break
            data += packet.data[: packet.size]
            if packet.burst_complete and packet.size < 239:
                break
            if packet.burst_complete:
                self.request(M.MAV_FTP_OPCODE_BURSTREADFILE, size=239, offset=len(data))
        self.request(M.MAV_FTP_OPCODE_TERMINATESESSION)
        self.reply()
        return data


def ftp_download(conn: mavutil.mavfile, vehicle_id: int) -> int:
    data = FtpClient(conn, vehicle_id).get("@PARAM/param.pck?withdefaults=1")
    decoded = ftp_param_decode(data) if data is not None else None
    if decoded is None:
        raise RuntimeError("the parameter file did not download or decode")
    return len(decoded.params)


def fallback_download(conn: mavutil.mavfile, vehicle_id: int) -> int:
    if FtpClient(conn, vehicle_id).get("@PARAM/absent.pck") is not None:
        raise RuntimeError("the vehicle served a file it should refuse")
    conn.mav.param_request_list_send(vehicle_id, 1)
    seen: set[int] = set()
    count = None
    while count is None or len(seen) < count:
        msg = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=TIMEOUT_S)
        if msg is None:
            raise TimeoutError(f"parameter list stalled after {len(seen)}")
        seen.add(msg.param_index)
        count = msg.param_count
    return count


def start_vehicle(vehicle_id: int) -> subprocess.Popen[bytes]:
    cmd = [
        sys.executable,
        "-m",
        "vehicle",
        "--id",
        str(vehicle_id),
        "--airborne-alt",
        "300",
        "--status-every",
        "0",
    ]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"vehicle exited: {proc.stderr.read().decode() if proc.stderr else ''}")
        try:
            with socket.create_connection(("127.0.0.1", tcp_port(vehicle_id)), timeout=0.5):
                return proc
        except OSError:
            time.sleep(0.05)  # bounded by the deadline
    proc.kill()
    raise TimeoutError("vehicle did not open its port")


def summary(name: str, times_s: list[float], count: int) -> str:
    ms = sorted(t * 1000 for t in times_s)
    p90 = ms[min(len(ms) - 1, int(0.9 * len(ms)))]
    median = statistics.median(ms)
    return f"{name:9s} {count} parameters: median {median:7.1f} ms  min {ms[0]:7.1f}  p90 {p90:7.1f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--id", type=int, default=210, help="vehicle id (its ports must be free)")
    parser.add_argument("--rounds", type=int, default=30)
    args = parser.parse_args()
    proc = start_vehicle(args.id)
    try:
        conn = mavutil.mavlink_connection(
            f"tcp:127.0.0.1:{tcp_port(args.id)}",
            source_system=255,
            source_component=190,
            dialect="ardupilotmega",
        )
        if conn.wait_heartbeat(timeout=15) is None:
            raise TimeoutError("no heartbeat")
        ways: dict[str, Callable[[mavutil.mavfile, int], int]] = {
            "ftp": ftp_download,
            "fallback": fallback_download,
        }
        times: dict[str, list[float]] = {name: [] for name in ways}
        counts: dict[str, int] = {}
        for _ in range(args.rounds):
            for name, download in ways.items():
                start = time.perf_counter()
                counts[name] = download(conn, args.id)
                times[name].append(time.perf_counter() - start)
        conn.close()
    finally:
        proc.terminate()
        proc.wait(15)
    for name in ways:
        print(summary(name, times[name], counts[name]))
    ratio = statistics.median(times["fallback"]) / statistics.median(times["ftp"])
    print(f"fallback / ftp (medians): {ratio:.2f}  ({args.rounds} rounds, TCP loopback, vehicle {args.id})")


if __name__ == "__main__":
    main()
