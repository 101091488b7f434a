"""Subnet broadcast as in containers: two network namespaces joined by a veth pair we create.

Like two containers on one bridge: processes in both namespaces bind "" on the bus port and
broadcast to 10.77.0.255; every listener, in either namespace, hears every message. Needs
root and `ip netns` (skipped otherwise); the namespaces are removed afterwards.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
KEY = "netns-test-swarm-key-0123456789"
PORT = 47474
SUBNET_BROADCAST = "10.77.0.255"


def ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=10)


@pytest.fixture
def namespaces() -> Iterator[tuple[str, str]]:
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("needs root and iproute2 to create network namespaces")
    a, b = f"fws-{os.getpid()}-a", f"fws-{os.getpid()}-b"
    try:
        ip("netns", "add", a)
        ip("netns", "add", b)
    except (subprocess.CalledProcessError, OSError) as exc:
        for ns in (a, b):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=10)
        pytest.skip(f"cannot create network namespaces here: {exc}")
    try:
        ip("link", "add", "fwsbus-a", "netns", a, "type", "veth", "peer", "name", "fwsbus-b", "netns", b)
        for ns, dev, addr in ((a, "fwsbus-a", "10.77.0.1/24"), (b, "fwsbus-b", "10.77.0.2/24")):
            ip("-n", ns, "addr", "add", addr, "brd", "+", "dev", dev)
            ip("-n", ns, "link", "set", dev, "up")
            ip("-n", ns, "link", "set", "lo", "up")
        yield a, b
    finally:
        for ns in (a, b):  # deleting a namespace destroys its end of the veth pair too
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=10)


def bus_tool(ns: str, *args: str) -> subprocess.Popen[str]:
    command = ["ip", "netns", "exec", ns, sys.executable, "-m", "companion.net", *args]
    common = ["--port", str(PORT), "--broadcast", SUBNET_BROADCAST, "--bind", ""]
    return subprocess.Popen(
        command + common,
        cwd=REPO,
        env={**os.environ, "SWARM_KEY": KEY},
        stdout=subprocess.PIPE,
        text=True,
    )


@pytest.mark.timeout(60)
def test_subnet_broadcast_reaches_listeners_in_both_namespaces(namespaces: tuple[str, str]) -> None:
    a, b = namespaces
    listeners = [bus_tool(ns, "listen", "--count", "2", "--timeout", "20") for ns in (a, a, b)]
    try:
        for proc in listeners:
            assert proc.stdout is not None
            assert json.loads(proc.stdout.readline()) == {"ready": True}
        beacon = {"aircraft_id": 4, "time_s": 1.0, "x_m": 10.0, "y_m": 20.0, "alt_m": 300.0, "vx_mps": 30.0}
        beacon |= {"vy_mps": 0.0, "heading_deg": 90.0, "plan_id": 0, "round": 0}
        command = {"command_id": 9, "kind": "drop", "body": {"aircraft": [4]}}
        senders = [
            bus_tool(b, "send", "--id", "4", "--type", "Beacon", "--fields", json.dumps(beacon)),
            bus_tool(a, "send", "--id", "255", "--type", "Command", "--fields", json.dumps(command)),
        ]
        for proc in senders:
            out, _ = proc.communicate(timeout=20)
            assert proc.returncode == 0
            assert json.loads(out.splitlines()[-1])["stats"]["sent"] == 1
        for proc in listeners:
            out, _ = proc.communicate(timeout=20)
            lines = [json.loads(line) for line in out.splitlines()]
            assert sorted((m["sender"], m["type"]) for m in lines[:-1]) == [(4, "Beacon"), (255, "Command")]
            assert lines[-1]["stats"]["rejected"] == 0
    finally:
        for proc in listeners:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
