"""The separation rule (DESIGN.md: safe_distance_m horizontally OR vertical_separation_m
vertically) measured on flown positions: the pure monitor, the lockstep report, and the
scenario and bus fields that carry the vertical minimum to the planner."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.net.commands import Setup
from companion.planning.separation import altitude_layers
from gcs.fleet import Fleet
from gcs.settings import Origin
from station.scenario import ScenarioError, parse_scenario
from station.separation import SeparationMonitor
from swarm.lockstep import LockstepRun, RunOptions
from swarm.report import build_report
from vehicle.geo import LocalFrame


def _two(h_m: float, v_m: float) -> np.ndarray:
    return np.array([[0.0, 0.0, 300.0], [h_m, 0.0, 300.0 + v_m]])


def test_a_pair_closer_than_both_minimums_is_one_violation_episode_per_run_of_instants() -> None:
    mon = SeparationMonitor(50.0, 30.0)
    for t, (h, v) in enumerate([(80, 0), (40, 10), (40, 10), (40, 35), (45, 0), (60, 0)]):
        mon.observe(float(t), [3, 7], _two(h, v))
    # in violation at t = 1, 2 (one episode) and t = 4 (a second one); t = 3 is vertically apart
    assert mon.violations == 2
    fig = mon.overall.report()
    assert fig["violations"] == 2 and fig["violation_pair_s"] == pytest.approx(3.0)
    # the closest by the rule's ratio max(h / 50, v / 30): (40, 10) -> 0.8 at t = 1, before t = 2
    assert fig["closest_pair"] == [3, 7] and fig["at_s"] == 1.0
    assert fig["horizontal_m"] == pytest.approx(40.0) and fig["vertical_m"] == pytest.approx(10.0)
    assert fig["ratio"] == pytest.approx(0.8)


def test_either_minimum_alone_separates_negative_controls() -> None:
    mon = SeparationMonitor(50.0, 30.0)
    for t, (h, v) in enumerate([(50, 0), (0, 30), (10, 31), (200, 0)]):
        mon.observe(float(t), [1, 2], _two(h, v))
    assert mon.violations == 0 and mon.overall.report()["violation_pair_s"] == 0.0
    assert mon.overall.ratio == pytest.approx(1.0)  # exactly on a minimum is separated
    zero = SeparationMonitor(0.0, 30.0)  # no horizontal minimum: every pair is separated
    zero.observe(0.0, [1, 2], _two(0.0, 0.0))
    assert zero.violations == 0 and zero.overall.closest_pair is None


def test_the_closest_pair_is_the_least_ratio_not_the_least_distance() -> None:
    mon = SeparationMonitor(60.0, 30.0)
    # 1-2: 20 m apart but 60 m vertically (ratio 2); 2-3: 70 m apart at one altitude (ratio 1.17)
    p = np.array([[0.0, 0.0, 300.0], [20.0, 0.0, 360.0], [90.0, 0.0, 360.0]])
    mon.observe(0.0, [1, 2, 3], p)
    assert mon.overall.closest_pair == (2, 3) and mon.overall.ratio == pytest.approx(70.0 / 60.0)


def test_an_episode_counts_once_overall_and_in_every_command_it_spans() -> None:
    mon = SeparationMonitor(50.0, 30.0)
    mon.observe(0.0, [1, 2], _two(40, 0), command_id=1)
    mon.observe(1.0, [1, 2], _two(40, 0), command_id=2)  # the same episode, the next command
    mon.observe(2.0, [1, 2], _two(90, 0), command_id=2)
    mon.observe(3.0, [1, 2, 3], np.vstack([_two(90, 0), [[0, 30, 310]]]), command_id=3)
    assert mon.violations == 2
    assert [mon.command(c).report()["violations"] for c in (1, 2, 3)] == [1, 1, 1]
    assert mon.command(3).closest_pair == (1, 3)
    # an aircraft gone (landed, lost) ends its episodes: back in violation is a new one
    mon.observe(4.0, [1], _two(0, 0)[:1], command_id=3)
    mon.observe(5.0, [1, 3], np.array([[0, 0, 300], [0, 30, 310]]), command_id=3)
    assert mon.violations == 3


def _pair_scenario(gap_m: float, safe_m: float = 50.0, vertical_m: float = 30.0) -> dict:
    """Aircraft 1 and 2 side by side gap_m apart at one altitude, flying on; aircraft 3 far off is
    dropped at 8 s (a timeline that keeps the run going 10 s without planning anything)."""
    return {
        "name": "pair",
        "aircraft": {
            "count": 3,
            "safe_distance_m": safe_m,
            "vertical_separation_m": vertical_m,
            "initial": {"positions": [[0, 0], [0, gap_m], [0, 5000]], "heading_deg": 90},
        },
        "timeline": [{"command": "drop", "aircraft": [3], "at_s": 8.0}],
    }


@pytest.mark.parametrize(
    ("gap_m", "safe_m", "vertical_m", "violations"),
    [(40.0, 50.0, 30.0, 1), (100.0, 50.0, 30.0, 0), (40.0, 30.0, 30.0, 0), (40.0, 50.0, 0.0, 0)],
)
def test_lockstep_reports_the_rule_from_the_scenario(
    gap_m: float, safe_m: float, vertical_m: float, violations: int
) -> None:
    scenario = parse_scenario(_pair_scenario(gap_m, safe_m, vertical_m))
    run = LockstepRun(scenario, RunOptions(airframe="kinematic", hold_s=2.0))
    run.run()
    report = build_report(run, scenario.name, 0.0)
    sep, drop = report["separation"], report["commands"][0]["separation"]
    assert run.now_s >= 10.0 and sep["violations"] == violations
    assert sep["closest_pair"] == ([1, 2] if vertical_m > 0 else None)
    if vertical_m > 0:
        assert sep["horizontal_m"] == pytest.approx(gap_m, abs=1.0) and sep["vertical_m"] < 1.0
        assert (sep["violation_pair_s"] > 9.0) == bool(violations)
    # the drop is in effect from its issue at 8 s: the episode under way then counts for it too
    assert drop["violations"] == violations
    assert drop["at_s"] is None if vertical_m == 0 else drop["at_s"] >= 8.0


def test_vertical_separation_is_a_finite_non_negative_field_defaulting_to_30() -> None:
    assert parse_scenario(_pair_scenario(100.0)).aircraft.vertical_separation_m == 30.0
    plain = _pair_scenario(100.0)
    del plain["aircraft"]["vertical_separation_m"]
    assert parse_scenario(plain).setup().vertical_separation_m == 30.0
    for bad in (-1.0, math.inf, math.nan):
        with pytest.raises(ScenarioError, match="vertical_separation_m"):
            parse_scenario(_pair_scenario(100.0, vertical_m=bad))
    assert parse_scenario(_pair_scenario(100.0, vertical_m=50.0)).setup().vertical_separation_m == 50.0
    # a Setup sent before the field existed decodes with the default
    assert Setup.model_validate({"speed_mps": 30.0, "safe_distance_m": 50.0}).vertical_separation_m == 30.0


def test_the_layers_keep_the_scenarios_vertical_minimum() -> None:
    window = {(0, 1): (30.0, 32.0)}
    assert altitude_layers(2, window).layers == [0, 1]  # 45 m apart meets 30 m
    wide = altitude_layers(2, window, vertical_min_m=50.0)  # 45 m does not meet 50 m: +45 / -45
    assert wide.layers == [1, 2] and wide.margins_m[(0, 1)] >= 50.0 and not wide.short
    far = altitude_layers(2, window, vertical_min_m=100.0)
    assert far.short and "closer than 100 m vertically" in far.notes([1, 2])[0]


def _fleet_at(offsets_m: dict[int, tuple[float, float, float]], armed: set[int]) -> Fleet:
    """A ground station's fleet with aircraft at (east, north, altitude MSL) around (47, 8)."""
    fleet = Fleet(list(offsets_m), Origin(lat=47.0, lon=8.0), link_timeout_s=3.0)
    frame = LocalFrame(47.0, 8.0)
    for ident, (x, y, alt) in offsets_m.items():
        s = fleet.aircraft[ident].state
        s.lat, s.lon = frame.to_geodetic(x, y)
        s.alt_msl_m, s.armed = alt, ident in armed
    return fleet


@pytest.mark.parametrize(("second_alt_m", "violations"), [(300.0, 1), (335.0, 0)])
def test_the_ground_station_measures_the_running_command_from_the_telemetry(
    second_alt_m: float, violations: int
) -> None:
    """gcs.runner feeds `Fleet.airborne_positions` to its monitor each tick with the running
    command; aircraft 3, disarmed on the catapult under aircraft 1, is not airborne."""
    fleet = _fleet_at({1: (0, 0, 300), 2: (40, 0, second_alt_m), 3: (0, 0, 300)}, armed={1, 2})
    ids, positions = fleet.airborne_positions()
    assert ids == [1, 2] and positions[1] == pytest.approx([40.0, 0.0, second_alt_m], abs=0.01)
    mon = SeparationMonitor(50.0, 30.0)
    for t in (0.0, 0.5):
        mon.observe(t, *fleet.airborne_positions(), command_id=7)
    got = mon.command(7).report()
    assert got["violations"] == violations and got["closest_pair"] == [1, 2]
    assert got["horizontal_m"] == pytest.approx(40.0, abs=0.01)
    assert Fleet([1], None, 3.0).airborne_positions()[1].shape == (0, 3)  # no origin: nothing
