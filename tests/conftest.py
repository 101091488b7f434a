"""Shared test helpers and fixtures (test modules never import each other; they import these).

`paper_run(name)` flies a shipped paper scenario once per session with `swarm run` (real
JSBSim, real bus, a subprocess as a user runs it) and hands every test its report and output
folder, so the targets test and the preview-is-the-flight test share one flight. The live
tests share a free bus port, the live speedup, and positions and formation checks read through
independent pymavlink connections to the vehicles (support modules: `gcs_support`,
`mavlink_support`, `bus_attacker`, `docker_engine`).
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
from hypothesis import settings
from pymavlink import mavutil

from companion.net.udp import LOOPBACK_BROADCAST
from companion.planning.formations import FormationSpec
from station.figures import formation_errors
from vehicle.geo import LocalFrame
from vehicle.ports import tcp_port
from vehicle.strict import STRICT_ENV

# Strict mode (vehicle.strict): a handler exception the flight code would count and swallow
# fails the test instead; the live tests' subprocesses inherit it.
os.environ.setdefault(STRICT_ENV, "1")

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper"
PaperRun = Callable[[str], tuple[dict[str, Any], Path]]
SPEEDUP = float(os.environ.get("SWARM_TEST_SPEEDUP", "10"))  # the live tests' swarm clock rate
FRAME = LocalFrame(47.0, 8.0)  # the default scenario's origin

# Property tests draw the same examples on every run, so a failure in the suite replays from the
# code alone; `HYPOTHESIS_PROFILE=explore` draws fresh random ones, for searching offline.
settings.register_profile("suite", derandomize=True, database=None)
settings.register_profile("explore", derandomize=False, database=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "suite"))

# The fuzz campaigns' size: a test draws `examples(n)`; the campaign behind the figures in
# docs/security.md runs the same tests with SWARM_FUZZ_SCALE=20 (and HYPOTHESIS_PROFILE=explore).
FUZZ_SCALE = max(1, int(os.environ.get("SWARM_FUZZ_SCALE", "1")))


def examples(n: int) -> int:
    """`n` examples in the suite, `n` x SWARM_FUZZ_SCALE in a campaign."""
    return n * FUZZ_SCALE


def free_udp_port() -> int:
    """A UDP port free on the loopback broadcast address (each live test its own swarm bus)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((LOOPBACK_BROADCAST, 0))
        return int(sock.getsockname()[1])


def stop_process(proc: subprocess.Popen[Any], timeout_s: float = 30.0) -> None:
    """SIGTERM, then SIGKILL if it has not exited within `timeout_s`; reaped either way."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def positions_over_mavlink(ids: tuple[int, ...], frame: LocalFrame, window_s: float = 1.0) -> np.ndarray:
    """Positions at one instant, read over each aircraft's own MAVLink TCP port by independent
    pymavlink clients polled together for `window_s`; each fix is carried with its own velocity
    to the newest fix's instant (at 10x a tenth of a wall second is 30 m of flight).

    When a fix was sent is not when it was read: a loaded machine can leave frames in a socket
    for a second. So each aircraft's simulated clock (time_boot_ms) is tied to the wall clock by
    its promptest frame in the window (the least read-minus-sent delay), and every fix is dated
    by that tie rather than by when it was read."""
    conns = [mavutil.mavlink_connection(f"tcp:127.0.0.1:{tcp_port(i)}", source_system=254) for i in ids]
    seen: dict[int, list[tuple[float, float, float, float, float, float]]] = {i: [] for i in ids}
    try:
        for conn in conns:  # discard whatever was queued before now
            while conn.recv_match(type="GLOBAL_POSITION_INT", blocking=False) is not None:
                pass
        deadline = time.monotonic() + 10.0
        window_end = time.monotonic() + window_s
        while time.monotonic() < deadline and (time.monotonic() < window_end or not all(seen.values())):
            for i, conn in zip(ids, conns, strict=True):
                while (msg := conn.recv_match(type="GLOBAL_POSITION_INT", blocking=False)) is not None:
                    x, y = frame.to_local(msg.lat * 1e-7, msg.lon * 1e-7)
                    sim_wall_s = msg.time_boot_ms * 1e-3 / SPEEDUP
                    seen[i].append((time.monotonic(), sim_wall_s, x, y, msg.vy * 0.01, msg.vx * 0.01))
            time.sleep(0.002)
        missing = {i for i, fixes in seen.items() if not fixes}
        assert not missing, f"no position from {missing}"
    finally:
        for conn in conns:
            conn.close()
    dated = []
    for fixes in seen.values():
        offset = min(read - sim for read, sim, *_ in fixes)  # the promptest frame's delay
        _, sim, x, y, ve, vn = fixes[-1]
        dated.append((sim + offset, x, y, ve, vn))
    t_common = max(d[0] for d in dated)
    ahead = [(t_common - t) * SPEEDUP for t, *_ in dated]
    return np.array([[x + ve * a, y + vn * a] for a, (_, x, y, ve, vn) in zip(ahead, dated, strict=True)])


def check_formation(client: httpx.Client, ids: list[int], shape: str) -> None:
    """Positions through independent pymavlink connections; the shape on the mean heading."""
    rows = [r for r in client.get("/api/aircraft").json() if r["id"] in ids]
    headings = np.radians([r["heading_deg"] for r in rows])
    heading = float(np.degrees(np.arctan2(np.sin(headings).mean(), np.cos(headings).mean())) % 360.0)
    xy = positions_over_mavlink(tuple(ids), FRAME)
    errors = formation_errors(xy, FormationSpec(shape, 100.0, 45.0), heading)
    assert float(errors.max()) <= 10.0, (ids, heading, xy, errors)


def swarm_run(scenario: Path, out: Path, *extra: str) -> dict[str, Any]:
    """`swarm run SCENARIO --out OUT --hold 60 EXTRA...` as a user runs it; its report."""
    proc = subprocess.run(
        [sys.executable, "-m", "swarm", "run", str(scenario), "--out", str(out), "--hold", "60", *extra],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode in (0, 1), proc.stderr[-2000:]
    report: dict[str, Any] = json.loads((out / "report.json").read_text())
    return report


@pytest.fixture(scope="session")
def paper_run(tmp_path_factory: pytest.TempPathFactory) -> PaperRun:
    """name -> (report, output folder) of `swarm run` of scenarios/paper/<name>.yaml, flown once."""
    flown: dict[str, tuple[dict[str, Any], Path]] = {}

    def run(name: str) -> tuple[dict[str, Any], Path]:
        if name not in flown:
            out = tmp_path_factory.mktemp(name)
            flown[name] = (swarm_run(PAPER / f"{name}.yaml", out), out)
        return flown[name]

    return run
