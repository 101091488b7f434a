"""`swarm plan`: the plan JSON contract checked from the waypoints alone, for every shipped scenario."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from companion.planning.geometry import flown_length, turn_angles_deg
from station.scenario import load_scenario
from swarm.plan_cmd import PlanError, initial_state, plan_command, planning_instant_s

ROOT = Path(__file__).resolve().parents[1]
PAPER = sorted((ROOT / "scenarios" / "paper").glob("*.yaml"))


def _heading(v: np.ndarray) -> float:
    return float(np.degrees(np.arctan2(v[0], v[1])) % 360.0)


def _check_contract(doc: dict, scn_path: Path, number: int) -> None:
    scn = load_scenario(scn_path)
    a = scn.aircraft
    assert set(doc) >= {"planning_ms", "aircraft", "subformations"}
    arrivals = {round(x["arrival_s"], 2) for x in doc["aircraft"]}
    assert len(arrivals) == 1, "synchronised arrival"
    for x in doc["aircraft"]:
        w = np.array(x["waypoints"])
        length = flown_length(w, a.turn_radius_m)
        assert length == pytest.approx(x["route_length_m"], abs=0.01)
        assert np.all(turn_angles_deg(w) <= a.max_turn_deg + 1e-6)
        delay = x.get("start_delay_s", 0.0)
        assert delay + length / a.speed_mps == pytest.approx(x["arrival_s"], abs=0.01)
    if number == 1:  # planned where the companions plan it: flown straight on to the planning instant
        start = initial_state(scn)
        planned_s = planning_instant_s(0.0)
        assert doc["start_s"] == pytest.approx(planned_s)
        for x in doc["aircraft"]:
            pose = start.poses[start.ids.index(x["id"])]
            ahead = 0.0 if a.launch is not None else a.speed_mps * planned_s
            w = np.array(x["waypoints"])
            heading = np.radians(pose.heading_deg)
            assert w[0] == pytest.approx(
                pose.xy + ahead * np.array([np.sin(heading), np.cos(heading)]), abs=1e-3
            )
            assert abs((_heading(w[1] - w[0]) - pose.heading_deg + 180) % 360 - 180) < 1e-3


@pytest.mark.parametrize("path", PAPER, ids=[p.stem for p in PAPER])
def test_every_paper_scenario_plans_every_command(path: Path) -> None:
    scn = load_scenario(path)
    for k in range(1, len(scn.timeline) + 1):
        doc = plan_command(scn, k)
        _check_contract(doc, path, k)
        if scn.timeline[k - 1].command == "avoid":  # planned by companion.planning.obstacles
            members = sorted(m for s in doc["subformations"] for m in s["members"])
            assert members == list(range(1, scn.aircraft.count + 1))
            assert doc["obstacle_violations"] == 0


def test_last_leg_arrives_on_the_formation_heading_and_drop_replans_the_rest() -> None:
    path = ROOT / "scenarios" / "paper" / "paper-6.3.1-dropout.yaml"
    doc = plan_command(load_scenario(path), 2)
    assert doc["dropped"] == [3, 6, 8, 11]
    assert sorted(x["id"] for x in doc["aircraft"]) == [1, 2, 4, 5, 7, 9, 10, 12]
    for x in doc["aircraft"]:
        w = np.array(x["waypoints"])
        assert _heading(w[-1] - w[-2]) == pytest.approx(90.0, abs=1e-6)
    ends = np.array([x["waypoints"][-1] for x in doc["aircraft"]])
    assert np.ptp(ends[:, 0]) < 1e-6  # line abreast: all level
    assert sorted(np.round(np.diff(np.sort(ends[:, 1])), 6)) == [100.0] * 7


def test_lossy_switch_needs_more_than_one_round() -> None:
    doc = plan_command(load_scenario(ROOT / "scenarios" / "paper" / "paper-6.3.2-link-loss.yaml"), 1)
    assert doc["comm_rounds"] > 1 and doc["formation_error_max_m"] <= 1.0


def test_command_out_of_range() -> None:
    with pytest.raises(PlanError, match=r"commands 1\.\.1"):
        plan_command(load_scenario(ROOT / "scenarios" / "paper" / "paper-6.3.2-link-loss.yaml"), 2)


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "swarm", "plan", *args], capture_output=True, text=True, cwd=ROOT
    )


def test_cli_json_table_and_errors(tmp_path: Path) -> None:
    path = str(ROOT / "scenarios" / "paper" / "paper-6.4.1-table6.yaml")
    out = _cli(path, "--json")
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert len(doc["aircraft"]) == 6 and doc["planning_ms"] > 0
    table = _cli(path)
    assert table.returncode == 0 and "switch" in table.stdout and "common length" in table.stdout
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\naircraft: {count: 0, launch: {}}\n")
    err = _cli(str(bad))
    assert err.returncode == 1
    lines = (err.stdout + err.stderr).strip().splitlines()
    assert len(lines) == 1 and "aircraft.count" in lines[0] and "Traceback" not in err.stderr
    assert _cli(path, "--command", "5").returncode == 2


def test_a_single_aircraft_left_gives_strict_json(tmp_path: Path) -> None:
    path = tmp_path / "one.yaml"
    path.write_text(
        "name: one\naircraft:\n  count: 2\n  initial: {positions: [[0, 0], [0, 300]], heading_deg: 90}\n"
        "timeline:\n  - {command: switch, formation: {shape: line_abreast}}\n"
        "  - {command: drop, aircraft: [2], at_s: 10}\n"
    )
    out = _cli(str(path), "--json", "--command", "2")
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    assert doc["min_separation_m"] is None and [a["id"] for a in doc["aircraft"]] == [1]
    assert doc["start_s"] > 0 and doc["dropped"] == [2]
