"""Test support for the replay tests (no tests here): a `swarm run` folder flown in the test and
an independent reading of its tlogs.

`make_run_folder` flies a small scenario in the lockstep runtime on the kinematic airframe (a
few seconds) and writes its folder with `swarm.report.write_run_folder`, the writer `swarm run`
uses, so the folder is exactly what `swarm run` produces. `tlog_positions` reads a tlog with
pymavlink's own tlog reader (not the replay's), each GLOBAL_POSITION_INT with its record stamp.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from pymavlink import mavutil

from station.scenario import parse_scenario
from swarm.lockstep import LockstepRun, RunOptions
from swarm.report import build_report, write_run_folder

# Four aircraft flying north in a column switch to a V, then to a line abreast (kinematic: ~220 s).
RUN_SCENARIO: dict[str, Any] = {
    "name": "replay-test",
    "origin": {"lat": 47.0, "lon": 8.0, "alt_m": 0.0},
    "aircraft": {"count": 4, "initial": {"positions": [[0, 0], [0, 150], [0, 300], [0, 450]]}},
    "timeline": [
        {"command": "switch", "formation": {"shape": "v", "spacing_m": 100}},
        {"command": "switch", "formation": {"shape": "line_abreast", "spacing_m": 120}},
    ],
}


def make_run_folder(
    out: Path, scenario: dict[str, Any] | None = None, hold_s: float = 10.0
) -> dict[str, Any]:
    """Fly the scenario into `out` as `swarm run --out out` would; its report."""
    parsed = parse_scenario(scenario or RUN_SCENARIO)
    out.mkdir(parents=True, exist_ok=True)
    began = time.perf_counter()
    run = LockstepRun(parsed, RunOptions(airframe="kinematic", hold_s=hold_s, out_dir=out))
    run.run()
    report = build_report(run, parsed.name, time.perf_counter() - began)
    write_run_folder(run, report, out)
    loaded: dict[str, Any] = json.loads((out / "report.json").read_text())
    return loaded


def tlog_positions(path: Path) -> list[tuple[float, float, float, float]]:
    """(record stamp Unix s, lat, lon, alt MSL m) of every GLOBAL_POSITION_INT in a tlog, in order."""
    log = mavutil.mavlink_connection(str(path))
    out = []
    try:
        while (msg := log.recv_match(type="GLOBAL_POSITION_INT")) is not None:
            out.append((float(msg._timestamp), msg.lat * 1e-7, msg.lon * 1e-7, msg.alt / 1000.0))
    finally:
        log.close()
    return out


def position_at(
    positions: list[tuple[float, float, float, float]], unix_s: float
) -> tuple[float, float, float]:
    """The last position recorded at or before `unix_s` (lat, lon, alt)."""
    before = [p for p in positions if p[0] <= unix_s + 1e-6]
    assert before, f"no position recorded by {unix_s}"
    return before[-1][1:]
