"""The paper's experiments flown end to end by `swarm run` (real JSBSim, real MAVLink bytes, the
signed bus with the scenario's faults), checked against the targets, and the figures recomputed
independently from the tlogs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import PaperRun, swarm_run
from pymavlink import mavutil

from companion.swarm_plan import formation_spec
from station.figures import formation_errors, mean_track_deg
from swarm.metrics import min_pair_distance
from vehicle.geo import LocalFrame

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper"


def _check_targets(report: dict) -> list[str]:
    bad = []
    if report["collisions"]:
        bad.append(f"{report['collisions']} collisions")
    if report["obstacle_violations"]:
        bad.append(f"{report['obstacle_violations']} obstacle violations")
    if report["min_separation_m"] < 30.0:
        bad.append(f"min separation {report['min_separation_m']:.1f} m")
    for c in report["commands"]:
        name = c["command"]
        if c["status"] != "done":
            bad.append(f"{name} {c['status']}")
            continue
        assert c["comm_rounds"] >= 1
        for key, limit in (
            ("formation_error_rms_m", 5.0),
            ("formation_error_max_m", 10.0),
            ("hold_formation_error_rms_m", 5.0),
            ("hold_formation_error_max_m", 10.0),
            ("arrival_spread_s", 0.3),
        ):
            if c[key] is None:
                bad.append(f"{name} {key} missing")
            elif c[key] > limit:
                bad.append(f"{name} {key} {c[key]:.2f} > {limit}")
    return bad


SCENARIOS = sorted(p.stem for p in PAPER.glob("paper-6.[123]*.yaml"))


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIOS)
def test_paper_scenario_meets_the_targets(name: str, paper_run: PaperRun) -> None:
    report, out = paper_run(name)
    assert report["scenario"]
    assert len(report["commands"]) >= 1
    assert (out / "trajectories.png").stat().st_size > 10_000
    assert report["companion_errors"] == {}
    bad = _check_targets(report)
    assert not bad, bad


@pytest.mark.slow
def test_side_wind_is_absorbed_by_the_time_of_arrival_loop(tmp_path: Path) -> None:
    """5 m/s across the track (JSBSim atmosphere): assembly and switch still meet the targets."""
    report = swarm_run(PAPER / "paper-6.1-scene1.yaml", tmp_path, "--wind-north", "5")
    assert report["options"]["wind_ned_mps"] == [5.0, 0.0, 0.0]
    assert not _check_targets(report), _check_targets(report)


def _tlog_tracks(path: Path, frame: LocalFrame) -> tuple[np.ndarray, np.ndarray]:
    """(times, n x 4 [x, y, alt, ...] ) from GLOBAL_POSITION_INT in a tlog, read with pymavlink."""
    log = mavutil.mavlink_connection(str(path))
    rows = []
    try:
        while (msg := log.recv_match(type="GLOBAL_POSITION_INT")) is not None:
            x, y = frame.to_local(msg.lat * 1e-7, msg.lon * 1e-7)
            rows.append((msg._timestamp, x, y, msg.alt * 1e-3, msg.vy * 0.01, msg.vx * 0.01))
    finally:
        log.close()
    a = np.array(rows)
    return a[:, 0], a[:, 1:]


@pytest.mark.slow
def test_tlogs_reproduce_the_report(tmp_path: Path) -> None:
    """Recompute formation error at completion and separation from the tlogs alone."""
    scenario = PAPER / "paper-6.3.2-link-loss.yaml"
    report = swarm_run(scenario, tmp_path)
    from station.scenario import load_scenario

    scn = load_scenario(scenario)
    frame = LocalFrame(scn.origin.lat, scn.origin.lon)
    tracks = [
        _tlog_tracks(tmp_path / "tlogs" / f"aircraft-{i}.tlog", frame)
        for i in range(1, scn.aircraft.count + 1)
    ]
    cmd = report["commands"][0]
    t_done = report["epoch_unix_s"] + cmd["completed_at_s"]
    at = np.array([[np.interp(t_done, t, d[:, k]) for k in range(5)] for t, d in tracks])
    formation = scn.timeline[0].formation
    spec, heading = formation_spec(formation), formation.heading_deg
    errors = formation_errors(at[:, :2], spec, heading if heading is not None else mean_track_deg(at[:, 3:5]))
    rms = float(np.sqrt(np.mean(errors**2)))
    assert rms == pytest.approx(cmd["formation_error_rms_m"], abs=0.5)
    assert float(errors.max()) == pytest.approx(cmd["formation_error_max_m"], abs=1.0)
    assert float(errors.max()) <= 10.0
    # separation over the whole flight, sampled once a second on the common simulated clock
    grid = np.arange(max(t[0] for t, _ in tracks), min(t[-1] for t, _ in tracks), 1.0)
    sep = min(
        min_pair_distance(np.array([[np.interp(g, t, d[:, k]) for k in range(3)] for t, d in tracks]))
        for g in grid
    )
    assert sep >= 30.0
    assert sep == pytest.approx(report["min_separation_m"], abs=10.0)
