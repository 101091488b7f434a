"""A swarm over four namespace hosts (tests/netns_hosts.py): three hosts with four aircraft
each and the ground station on a fourth, started by one `swarm up --host-file` per host, with
the kernel dropping a share of each host's bus packets. Used by tests/test_multihost.py and
benchmarks/multihost.py.

The flight: twelve aircraft airborne in line abreast switch to an inverted V, then to a V.
What is measured: each switch's time (first seen under way to done, in swarm seconds), the
formation error the ground station measures over the hold after the last switch (its
WebSocket frames' `figures`), the CPU share of each companion, the packets the kernel dropped.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import httpx
from netns_hosts import BROADCAST, NamespaceHosts
from websockets.sync.client import connect

REPO = Path(__file__).resolve().parents[1]
TOKEN = "multihost-test-token"
KEY = "multihost-test-swarm-key-0123456789"
HOSTS = ("alpha", "bravo", "charlie", "gcs")
PER_HOST = 4
SHAPES = ("inverted_v", "v")
GCS_PORT = 8400
HOLD_WALL_S = 15.0
CLOCK_TICKS = os.sysconf("SC_CLK_TCK")
# the bus's packets as each host receives them: UDP broadcast on the bus port, or Zenoh's TCP
# between peers (their fixed ports, vehicle/ports.py) but never the host's own loopback traffic
BUS_MATCH = {
    "udp": ("-p", "udp", "--dport", "47474"),
    "zenoh": ("-i", "eth0", "-p", "tcp", "-m", "multiport", "--ports", "17447:17697"),
}


@dataclass
class Flight:
    transport: str
    loss: float
    switch_s: list[float] = field(default_factory=list)  # swarm s, per switch
    error_rms_m: list[float] = field(default_factory=list)  # hold frames after the last switch
    error_max_m: list[float] = field(default_factory=list)
    companion_cpu: list[float] = field(default_factory=list)  # share of one core, per companion
    dropped: dict[str, int] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        median = statistics.median
        return {
            "transport": self.transport,
            "loss": self.loss,
            "switch_s": [round(s, 1) for s in self.switch_s],
            "hold_error_rms_m_median": round(median(self.error_rms_m), 2) if self.error_rms_m else None,
            "hold_error_max_m_median": round(median(self.error_max_m), 2) if self.error_max_m else None,
            "companion_cpu_pct_mean": round(100 * statistics.mean(self.companion_cpu), 2)
            if self.companion_cpu
            else None,
            "dropped_packets": self.dropped,
        }


def scenario() -> dict[str, Any]:
    count = PER_HOST * (len(HOSTS) - 1)
    return {
        "name": "multihost-line-to-inverted-v-to-v",
        "origin": {"lat": 47.0, "lon": 8.0, "alt_m": 0},
        "aircraft": {
            "count": count,
            "speed_mps": 30,
            "turn_radius_m": 300,
            "altitude_m": 300,
            "initial": {"positions": [[0, 150 * k] for k in range(count)], "heading_deg": 90},
        },
        "timeline": [{"command": "switch", "formation": {"shape": s, "spacing_m": 100}} for s in SHAPES],
    }


def host_file(hosts: NamespaceHosts, transport: str) -> dict[str, Any]:
    bus: dict[str, Any] = {"transport": transport}
    if transport == "udp":
        bus["broadcast"] = BROADCAST
    entries = []
    for k, name in enumerate(HOSTS):
        ids = [] if name == "gcs" else list(range(PER_HOST * k + 1, PER_HOST * (k + 1) + 1))
        entries.append({"name": name, "address": hosts.address[name], "aircraft": ids, "gcs": name == "gcs"})
    return {"epoch_s": time.time(), "bus": bus, "hosts": entries}


def cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS


def fly(transport: str, loss: float, work: Path, speedup: float = 3.0, timeout_s: float = 420.0) -> Flight:
    """One flight; AssertionError (with the logs' tails) when it does not complete."""
    flight = Flight(transport, loss)
    (work / "scenario.json").write_text(json.dumps(scenario()))
    env = {**os.environ, "SWARM_KEY": KEY, "SWARM_GCS_TOKEN": TOKEN, "PYTHONUNBUFFERED": "1"}
    with NamespaceHosts(HOSTS) as hosts:
        (work / "hosts.json").write_text(json.dumps(host_file(hosts, transport)))
        ups: dict[str, subprocess.Popen[bytes]] = {}
        outs: list[IO[bytes]] = []
        try:
            for name in HOSTS:
                hosts.drop(name, loss, *BUS_MATCH[transport])
                argv = [sys.executable, "-m", "swarm", "up", "--host-file", str(work / "hosts.json")]
                argv += ["--host", name, "--scenario", str(work / "scenario.json"), "--speedup", str(speedup)]
                argv += ["--data-dir", str(work / name), "--no-gcs-udp", "--gcs-port", str(GCS_PORT)]
                outs.append(out := (work / f"{name}.out").open("wb"))
                ups[name] = hosts.popen(name, argv, cwd=REPO, env=env, stdout=out, stderr=subprocess.STDOUT)
            url = f"http://{hosts.address['gcs']}:{GCS_PORT}"
            started = time.monotonic()
            _fly_switches(flight, url, ups, speedup, started + timeout_s)
            flight.companion_cpu = _companion_cpu(work, started)
            flight.dropped = {name: hosts.dropped(name) for name in HOSTS}
        except AssertionError as exc:
            raise AssertionError(f"{exc}\n{_logs(work)}") from None
        finally:
            for up in ups.values():
                up.terminate()
            for up in ups.values():
                try:
                    up.wait(timeout=40)
                except subprocess.TimeoutExpired:
                    up.kill()
            for out in outs:
                out.close()
    return flight


def _fly_switches(
    flight: Flight, url: str, ups: dict[str, subprocess.Popen[bytes]], speedup: float, deadline: float
) -> None:
    """Until every switch is done: when each was first seen under way and first seen done."""
    under_way: dict[int, float] = {}
    done: dict[int, float] = {}
    with httpx.Client(base_url=url, headers={"Authorization": f"Bearer {TOKEN}"}, timeout=5) as client:
        while len(done) < len(SHAPES):
            for name, up in ups.items():
                assert up.poll() is None, f"swarm up on {name} exited with {up.returncode}"
            assert time.monotonic() < deadline, f"the switches were not done in time: {under_way} {done}"
            time.sleep(0.5)
            try:
                switches = [c for c in client.get("/api/commands").json() if c["kind"] == "switch"]
            except httpx.TransportError:
                continue  # the ground station is still starting
            failed = [c for c in switches if c["status"] == "failed"]
            assert not failed, failed
            now = time.monotonic()
            for c in switches:
                if c["status"] != "queued":
                    under_way.setdefault(c["id"], now)
                if c["status"] == "done":
                    done.setdefault(c["id"], now)
    flight.switch_s = [(done[i] - under_way[i]) * speedup for i in sorted(done)]
    _hold_figures(flight, url)


def _hold_figures(flight: Flight, url: str) -> None:
    ws_url = url.replace("http", "ws") + f"/api/telemetry?token={TOKEN}"
    with connect(ws_url, open_timeout=10) as ws:
        end = time.monotonic() + HOLD_WALL_S
        while time.monotonic() < end:
            figures = json.loads(ws.recv(timeout=10)).get("figures") or {}
            if figures.get("formation_error_rms_m") is not None:
                flight.error_rms_m.append(figures["formation_error_rms_m"])
                flight.error_max_m.append(figures["formation_error_max_m"])


def _companion_cpu(work: Path, started: float) -> list[float]:
    wall = time.monotonic() - started
    shares = []
    for name in HOSTS:
        state = work / name / "swarm.json"
        if not state.exists():
            continue
        for role, pid in json.loads(state.read_text())["pids"].items():
            if role.startswith("companion-"):
                shares.append(cpu_s(pid) / wall)
    return shares


def _logs(work: Path) -> str:
    tails = []
    for path in sorted([*work.glob("*.out"), *work.glob("*/logs/*.log")]):
        text = path.read_text(errors="replace")
        tails.append(f"--- {path.relative_to(work)}\n{text[-800:]}")
    return "\n".join(tails)
