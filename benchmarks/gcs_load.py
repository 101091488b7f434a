"""Ground-station load: N aircraft of MAVLink telemetry in, M WebSocket clients out.

Runs `python -m gcs` as a subprocess (its CPU is measured from /proc), N pymavlink peers
(real TCP, real MAVLink 2 frames: HEARTBEAT, GLOBAL_POSITION_INT, ATTITUDE, VFR_HUD at
--rate-hz each) in this process and M WebSocket clients in a child process (so the clients'
JSON parsing does not delay the peers, nor the peers the clients), all on loopback, for
--seconds.

"arrival_to_ws_frame_ms" is the latency of new telemetry: for every aircraft row that a client
sees with a newer `last_seen_unix_s` (the ground station's wall-clock stamp of the newest
message it parsed from that aircraft) than in its previous frame, receive time minus that
stamp. Target: p99 < 100 ms. "row_age_ms" is the age of every row of every frame, new or not:
it includes how old the newest message was (up to one peer period), whatever the ground
station does. "frame_built_to_received_ms" is the ground station's own share: frame build
time (`unix_s`) to receipt. Prints JSON lines.

    .venv/bin/python benchmarks/gcs_load.py --aircraft 50 --rate-hz 10 --clients 20 --seconds 20
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import math
import multiprocessing
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from multiprocessing.connection import Connection
from pathlib import Path

import httpx
from pymavlink.dialects.v20 import ardupilotmega as mavlink2
from websockets.asyncio.client import connect

from gcs.settings import GcsSettings

ROOT = Path(__file__).resolve().parents[1]
CLOCK_TICKS_S = os.sysconf("SC_CLK_TCK")
LATENCIES = ("arrival_to_ws_frame_ms", "row_age_ms", "frame_built_to_received_ms")
TARGET_P99_MS = 100.0
DEFAULT_FRAME_RATE_HZ = float(GcsSettings.model_fields["telemetry_rate_hz"].default)


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process from /proc; 0 once it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS_S


async def serve_peer(
    aircraft_id: int, rate_hz: float, stop: asyncio.Event, streams: list[asyncio.Task[None]]
) -> tuple[asyncio.Server, int]:
    """One aircraft: a TCP server streaming telemetry to whoever connects (tasks kept in `streams`)."""

    async def stream(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        assert task is not None
        streams.append(task)  # type: ignore[arg-type]
        mav = mavlink2.MAVLink(None, aircraft_id, 1)
        t0 = time.monotonic()
        try:
            while not stop.is_set():
                t = time.monotonic() - t0
                lat = 47.0 + (500.0 + 50 * aircraft_id) / 111_132.0
                lon = 8.0 + (30.0 * t) / (111_320.0 * math.cos(math.radians(47.0)))
                for message in (
                    mav.heartbeat_encode(1, 3, 128, 15, 4),
                    mav.global_position_int_encode(
                        int(t * 1000), int(lat * 1e7), int(lon * 1e7), 300_000, 300_000, 0, 3000, 0, 9000
                    ),
                    mav.attitude_encode(int(t * 1000), 0.0, 0.05, 1.57, 0.0, 0.0, 0.0),
                    mav.vfr_hud_encode(30.0, 30.0, 90, 55, 300.0, 0.0),
                ):
                    writer.write(message.pack(mav))
                await writer.drain()
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(stop.wait(), 1.0 / rate_hz)
        except (ConnectionError, OSError):
            pass
        finally:
            writer.close()

    port = free_port()
    server = await asyncio.start_server(stream, "127.0.0.1", port)
    return server, port


async def ws_client(
    url: str, deflate: bool, deadline: float, samples: dict[str, list[float]], counts: list[int]
) -> None:
    frames = 0
    seen: dict[int, float] = {}  # aircraft id -> newest last_seen_unix_s this client has had
    async with connect(url, max_size=None, compression="deflate" if deflate else None) as ws:
        while time.time() < deadline:
            try:
                async with asyncio.timeout(max(0.1, deadline - time.time())):
                    raw = await ws.recv()
            except TimeoutError:
                break
            now = time.time()
            frames += 1
            frame = json.loads(raw)
            samples["frame_built_to_received_ms"].append((now - frame["unix_s"]) * 1000.0)
            for row in frame["aircraft"]:
                stamp = row["last_seen_unix_s"]
                if stamp is None:
                    continue
                samples["row_age_ms"].append((now - stamp) * 1000.0)
                if stamp != seen.get(row["id"]):
                    seen[row["id"]] = stamp
                    samples["arrival_to_ws_frame_ms"].append((now - stamp) * 1000.0)
    counts.append(frames)


async def all_clients(
    url: str, clients: int, deflate: bool, deadline: float
) -> tuple[dict[str, list[float]], list[int]]:
    samples: dict[str, list[float]] = {name: [] for name in LATENCIES}
    counts: list[int] = []
    await asyncio.gather(*(ws_client(url, deflate, deadline, samples, counts) for _ in range(clients)))
    return samples, counts


def clients_process(url: str, clients: int, deflate: bool, deadline: float, out: Connection) -> None:
    """The child process: every WebSocket client, their samples sent back through `out`."""
    out.send(asyncio.run(all_clients(url, clients, deflate, deadline)))
    out.close()


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


async def run(args: argparse.Namespace) -> None:
    stop = asyncio.Event()
    streams: list[asyncio.Task[None]] = []
    peers = [await serve_peer(i, args.rate_hz, stop, streams) for i in range(1, args.aircraft + 1)]
    aircraft = ",".join(f"{i}:127.0.0.1:{port}" for i, (_server, port) in enumerate(peers, start=1))
    http_port = free_port()
    base = f"http://127.0.0.1:{http_port}"
    with tempfile.TemporaryDirectory() as data_dir:
        gcs = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "gcs",
                "--port",
                str(http_port),
                "--data-dir",
                data_dir,
                "--aircraft",
                aircraft,
                "--telemetry-rate-hz",
                str(args.telemetry_rate_hz),
                "--origin",
                "47,8",
            ],
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env={**os.environ, "SWARM_GCS_TOKEN": "bench"},
        )
        try:
            async with httpx.AsyncClient(base_url=base) as client:
                async with asyncio.timeout(20):
                    while True:
                        try:
                            health = (await client.get("/healthz")).json()
                            if health["links_up"] == args.aircraft:
                                break
                        except httpx.TransportError:
                            pass
                        await asyncio.sleep(0.2)
                await asyncio.sleep(1.0)  # let every link deliver
                cpu0, wall0 = cpu_seconds(gcs.pid), time.monotonic()
                deadline = time.time() + args.seconds
                ws_url = f"ws://127.0.0.1:{http_port}/api/telemetry?token=bench"
                receive, send = multiprocessing.Pipe(duplex=False)
                child = multiprocessing.get_context("spawn").Process(
                    target=clients_process, args=(ws_url, args.clients, args.deflate, deadline, send)
                )
                child.start()
                samples, counts = await asyncio.to_thread(receive.recv)
                child.join(10)
                cpu_s, wall_s = cpu_seconds(gcs.pid) - cpu0, time.monotonic() - wall0
                metrics = (await client.get("/metrics")).text
        finally:
            stop.set()
            gcs.terminate()
            gcs.wait(10)
            for server, _port in peers:
                server.close()
            await asyncio.gather(*streams, return_exceptions=True)
    dropped = next(
        float(line.split()[1]) for line in metrics.splitlines() if line.startswith("gcs_ws_clients_dropped")
    )
    messages = sum(
        float(line.split()[1])
        for line in metrics.splitlines()
        if line.startswith("gcs_mavlink_messages_total{")
    )
    setup = {
        "aircraft": args.aircraft,
        "rate_hz": args.rate_hz,
        "clients": args.clients,
        "deflate": args.deflate,
        "telemetry_rate_hz": args.telemetry_rate_hz,
        "seconds": args.seconds,
    }
    for name in LATENCIES:
        values = samples[name]
        summary = {
            "p50": round(percentile(values, 0.5), 2),
            "p99": round(percentile(values, 0.99), 2),
            "mean": round(statistics.fmean(values), 2),
            "samples": len(values),
        }
        if name == "arrival_to_ws_frame_ms":
            summary |= {"target_p99": TARGET_P99_MS, "met": summary["p99"] < TARGET_P99_MS}
        print(json.dumps({"metric": name, **setup, **summary}))
    expected = args.telemetry_rate_hz * wall_s
    print(
        json.dumps(
            {
                "metric": "ws_frames_per_client",
                **setup,
                "min": min(counts),
                "max": max(counts),
                "at_most": round(expected, 1),
                "clients_dropped": dropped,
            }
        )
    )
    print(
        json.dumps(
            {
                "metric": "gcs_cpu_percent",
                **setup,
                "value": round(100.0 * cpu_s / wall_s, 1),
                "mavlink_messages_total": messages,
                "cores": os.cpu_count(),
            }
        )
    )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--aircraft", type=int, default=50)
    parser.add_argument("--rate-hz", type=float, default=10.0, help="telemetry sets per aircraft per second")
    parser.add_argument("--clients", type=int, default=20)
    parser.add_argument(
        "--telemetry-rate-hz",
        type=float,
        default=DEFAULT_FRAME_RATE_HZ,
        help=f"the most WS frames a second (the ground station's default: {DEFAULT_FRAME_RATE_HZ:g})",
    )
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument(
        "--deflate",
        action="store_true",
        help="clients offer permessage-deflate, as browsers do (the ground station declines it)",
    )
    asyncio.run(run(parser.parse_args()))


if __name__ == "__main__":
    main()
