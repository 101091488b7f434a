"""The largest live swarm this machine flies in real time: `swarm up -n N --speedup 1` for growing N.

For each N (`--counts`, ascending; it stops at the first N that does not hold) it starts
`python -m swarm up` on a scenario of N aircraft already airborne line abreast (100 m apart,
east at 30 m/s, 300 m) whose timeline switches them to a V, and listens where every vehicle
pushes its MAVLink (`--gcs-udp`, one UDP socket here, as QGroundControl would). It measures:

- each vehicle's clock: simulated seconds (GLOBAL_POSITION_INT.time_boot_ms, 5 Hz) per wall
  second from SETTLE_S after every vehicle has been heard (the start-up of 2N + 1 processes is
  over) until the switch ends or the window closes; N holds when no vehicle falls behind by
  more than 1 % (ratio >= 0.99; a vehicle catching up after the start-up runs above 1) and the
  switch ends `done`;
- the CPU of every process of the swarm (utime + stime from /proc), per vehicle, per companion
  and the ground station, as a share of one core;
- the switch: its state over REST and the wall seconds from its start to its end.

Prints one JSON line per N and a last line with the largest N that held (target >= 50).

    .venv/bin/python benchmarks/live_scale.py [--counts 12,24,36,50] [--window-s 420]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import httpx
from gcs_load import cpu_seconds
from pymavlink.dialects.v20 import ardupilotmega as mavlink2
from swarm_throughput import line_abreast_switch

from vehicle.ports import MAX_AIRCRAFT_ID

ROOT = Path(__file__).resolve().parents[1]
TOKEN = "live-scale-benchmark"
TARGET_N = 50
HOLDS_RATIO = 0.99
ROLES = ("vehicle", "companion", "gcs")
SETTLE_S = 10.0


def free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def swarm_processes(root_pid: int) -> dict[int, str]:
    """pid -> role of every descendant of `root_pid` that runs a vehicle, companion or gcs."""
    parents: dict[int, int] = {}
    commands: dict[int, list[str]] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            commands[int(entry.name)] = (entry / "cmdline").read_bytes().decode().split("\0")
        except OSError:
            continue
        parents[int(entry.name)] = int(stat[1])
    roles: dict[int, str] = {}
    for pid, argv in commands.items():
        ancestor = parents.get(pid)
        while ancestor not in (None, 0, 1, root_pid):
            ancestor = parents.get(ancestor)
        if ancestor != root_pid:
            continue
        module = argv[argv.index("-m") + 1] if "-m" in argv[:-1] else None
        if module in ROLES:
            roles[pid] = module
    return roles


@dataclass
class Clocks:
    """time_boot_ms against wall time per system id, from the pushed MAVLink."""

    parsers: dict[tuple[str, int], mavlink2.MAVLink] = field(default_factory=dict)
    first: dict[int, tuple[float, float]] = field(default_factory=dict)
    last: dict[int, tuple[float, float]] = field(default_factory=dict)
    heard: set[int] = field(default_factory=set)
    measuring: bool = False

    def feed(self, data: bytes, source: tuple[str, int], wall_s: float) -> None:
        parser = self.parsers.get(source)
        if parser is None:
            parser = self.parsers[source] = mavlink2.MAVLink(None, 255, 190)
            parser.robust_parsing = True
        for message in parser.parse_buffer(data) or []:
            if message.get_type() != "GLOBAL_POSITION_INT":
                continue
            system = message.get_srcSystem()
            self.heard.add(system)
            if self.measuring:
                sample = (wall_s, message.time_boot_ms / 1000.0)
                self.first.setdefault(system, sample)
                self.last[system] = sample

    def ratios(self) -> dict[int, float]:
        out = {}
        for system, (wall0, sim0) in self.first.items():
            wall1, sim1 = self.last[system]
            if wall1 - wall0 > 1.0:
                out[system] = (sim1 - sim0) / (wall1 - wall0)
        return out


def fly(count: int, window_s: float, work: Path) -> dict[str, object]:
    """Start the swarm of `count`, measure it for up to `window_s` after all are heard, stop it."""
    scenario_file = work / f"live-scale-{count}.json"
    scenario_file.write_text(json.dumps(line_abreast_switch(count)))
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    udp.bind(("127.0.0.1", 0))
    udp.settimeout(0.05)
    gcs_port = free_port(socket.SOCK_STREAM)
    args = [
        sys.executable,
        "-m",
        "swarm",
        "up",
        "--scenario",
        str(scenario_file),
        "--speedup",
        "1",
        "--gcs-port",
        str(gcs_port),
        "--bus-port",
        str(free_port(socket.SOCK_DGRAM)),
        "--data-dir",
        str(work / f"data-{count}"),
        "--gcs-udp",
        f"127.0.0.1:{udp.getsockname()[1]}",
    ]
    env = {**os.environ, "SWARM_KEY": "live-scale-benchmark-key-0123456789", "SWARM_GCS_TOKEN": TOKEN}
    log = (work / f"up-{count}.log").open("wb")
    up = subprocess.Popen(args, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, env=env)
    clocks = Clocks()
    started = time.monotonic()
    result: dict[str, object] = {"aircraft": count}
    try:
        while len(clocks.heard) < count and time.monotonic() - started < 60 + 3 * count:
            receive(udp, clocks)
            if up.poll() is not None:
                raise RuntimeError(f"swarm up exited {up.returncode}: see {log.name}")
        result["startup_wall_s"] = round(time.monotonic() - started, 1)
        result["heard"] = len(clocks.heard)
        settled = time.monotonic() + SETTLE_S
        while time.monotonic() < settled:
            receive(udp, clocks)
        roles = swarm_processes(up.pid)
        cpu0 = {pid: cpu_seconds(pid) for pid in roles}
        clocks.measuring = True
        t0 = time.monotonic()
        switch: dict[str, object] = {}
        with httpx.Client(base_url=f"http://127.0.0.1:{gcs_port}", timeout=10) as client:
            while time.monotonic() - t0 < window_s:
                deadline = time.monotonic() + 1.0
                while time.monotonic() < deadline:
                    receive(udp, clocks)
                switch = switch_state(client) or switch
                if switch.get("status") in ("done", "failed"):
                    break
        wall_s = time.monotonic() - t0
        cpu = {
            role: [100.0 * (cpu_seconds(p) - cpu0[p]) / wall_s for p, r in roles.items() if r == role]
            for role in ROLES
        }
        ratios = clocks.ratios()
        result |= {
            "window_wall_s": round(wall_s, 1),
            "clock_ratio_min": round(min(ratios.values(), default=0.0), 4),
            "clock_ratio_median": round(statistics.median(ratios.values()), 4) if ratios else None,
            "vehicles_measured": len(ratios),
            "switch": switch.get("status", "not started"),
            "switch_wall_s": switch.get("wall_s"),
            "cpu_pct_per_vehicle": mean_or_none(cpu["vehicle"]),
            "cpu_pct_per_companion": mean_or_none(cpu["companion"]),
            "cpu_pct_gcs": round(sum(cpu["gcs"]), 2),
            "cpu_cores_total": round(sum(sum(v) for v in cpu.values()) / 100.0, 2),
            "load_average_1m": os.getloadavg()[0],
        }
        result["holds"] = (
            len(ratios) == count and min(ratios.values()) >= HOLDS_RATIO and result["switch"] == "done"
        )
    finally:
        up.send_signal(signal.SIGINT)
        try:
            up.wait(60)
        except subprocess.TimeoutExpired:
            up.kill()
            up.wait()
        log.close()
        udp.close()
    return result


def mean_or_none(values: list[float]) -> float | None:
    return round(statistics.fmean(values), 2) if values else None


def receive(udp: socket.socket, clocks: Clocks) -> None:
    try:
        data, source = udp.recvfrom(65536)
    except TimeoutError:
        return
    clocks.feed(data, source, time.monotonic())


def switch_state(client: httpx.Client) -> dict[str, object] | None:
    """The timeline's switch: its status and, once it ended, wall seconds from its start."""
    try:
        rows = client.get("/api/commands").json()
    except (httpx.HTTPError, ValueError):
        return None
    for row in rows:
        if row.get("kind") == "switch":
            ended = row["status"] in ("done", "failed", "superseded", "cancelled")
            return {"status": row["status"], "wall_s": command_wall_s(row) if ended else None}
    return None


def command_wall_s(row: dict[str, object]) -> float | None:
    started, ended = row.get("created_unix_s"), row.get("updated_unix_s")
    if isinstance(started, int | float) and isinstance(ended, int | float):
        return round(ended - started, 1)
    return None


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--counts", default="12,24,36,50", help=f"aircraft counts, ascending (at most {MAX_AIRCRAFT_ID})"
    )
    parser.add_argument("--window-s", type=float, default=420.0, help="most wall seconds measured per count")
    parser.add_argument("--keep", type=Path, help="keep every swarm's data directory and log here")
    args = parser.parse_args()
    counts = sorted(int(c) for c in args.counts.split(","))
    largest = 0
    with tempfile.TemporaryDirectory() as tmp:
        work = args.keep if args.keep is not None else Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        for count in counts:
            result = fly(count, args.window_s, work)
            print(json.dumps({"metric": "live_scale", **result}), flush=True)
            if not result.get("holds"):
                break
            largest = count
    print(
        json.dumps(
            {
                "metric": "live_scale_largest",
                "largest_holding": largest,
                "target": TARGET_N,
                "met": largest >= TARGET_N,
                "cores": os.cpu_count(),
            }
        )
    )


if __name__ == "__main__":
    main()
