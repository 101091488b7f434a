"""Same initial state and commands on the lockstep clock -> the same trajectory, to 1e-9."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from vehicle.aircraft import Aircraft
from vehicle.autopilot.track import waypoint_mission
from vehicle.model import InitialState, Mode


def trajectory(airborne: bool, heading_deg: float = 30.0) -> list[tuple[float, ...]]:
    init = InitialState(heading_deg=heading_deg, airborne_alt_rel_m=250.0 if airborne else None)
    ac = Aircraft(init)
    ac.set_wind_ned(1.0, 4.0, 0.0)
    pts = [(1200.0, 1500.0), (2500.0, 200.0), (500.0, -800.0)]
    ac.set_mission(waypoint_mission(ac.frame.to_geodetic, init.lat_deg, init.lon_deg, pts, 250.0))
    if not airborne:
        ac.arm(True)
        ac.set_mode(Mode.AUTO)
        ac.takeoff(250.0)
    else:
        ac.set_mode(Mode.AUTO)
    out = []
    t = 0.0
    for i in range(1500):  # 150 s, uneven steps as a runtime might take them
        t += 0.05 if i % 3 else 0.2
        ac.step(t)
        if i == 700:
            ac.set_airspeed(27.0)
        s = ac.state()
        out.append((s.time_s, s.lat_deg, s.lon_deg, s.alt_msl_m, s.vn_mps, s.ve_mps, s.roll_rad, s.throttle))
    return out


def assert_same(a: list[tuple[float, ...]], b: list[tuple[float, ...]]) -> None:
    assert len(a) == len(b)
    for ra, rb in zip(a, b, strict=True):
        for va, vb in zip(ra, rb, strict=True):
            assert abs(va - vb) <= 1e-9, (ra, rb)


def test_airborne_runs_repeat_exactly() -> None:
    assert_same(trajectory(True), trajectory(True))


def test_catapult_runs_repeat_exactly() -> None:
    first = trajectory(False)
    assert first[-1][3] > 200.0  # it really flew
    assert_same(first, trajectory(False))


def test_a_different_start_gives_a_different_trajectory() -> None:
    """The comparison above can fail: a 0.01 deg change of heading shows up."""
    a, b = trajectory(True), trajectory(True, heading_deg=30.01)
    assert max(abs(ra[1] - rb[1]) + abs(ra[2] - rb[2]) for ra, rb in zip(a, b, strict=True)) > 1e-7


def test_a_separate_process_flies_the_same_trajectory() -> None:
    """Nothing process-specific (addresses, hash seeds, import order) leaks into the physics."""
    code = (
        "import importlib.util, json, sys\n"
        f"spec = importlib.util.spec_from_file_location('det', {str(Path(__file__))!r})\n"
        "mod = importlib.util.module_from_spec(spec); spec.loader.exec_module(mod)\n"
        "json.dump(mod.trajectory(True), sys.stdout)\n"
    )
    env = dict(os.environ, PYTHONHASHSEED="12345")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    other = [tuple(row) for row in json.loads(out.stdout)]
    assert_same(trajectory(True), other)
