"""The scenario schema: loads the documented example, names the bad field, schema file is current."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from station.scenario import Scenario, ScenarioError, load_scenario, parse_scenario, schema_json

ROOT = Path(__file__).resolve().parents[1]

EXAMPLE = {
    "name": "design-example",
    "origin": {"lat": 47.0, "lon": 8.0, "alt_m": 0},
    "aircraft": {
        "count": 12,
        "speed_mps": 30,
        "turn_radius_m": 300,
        "max_turn_deg": 90,
        "altitude_m": 300,
        "launch": {"point": [0, 0], "interval_s": 5, "heading_deg": 90},
    },
    "network": {"topology": "full", "loss": 0.0, "delay_ms": 0, "loss_by_round": [0.18, 0.09]},
    "timeline": [
        {"command": "assemble", "point": [0, 2000], "formation": {"shape": "inverted_v", "spacing_m": 100}},
        {"command": "switch", "formation": {"shape": "v", "spacing_m": 100, "half_angle_deg": 45}},
        {
            "command": "avoid",
            "area": {"center": [7000, 5000], "length_m": 10000, "width_m": 10000},
            "obstacles": [{"center": [3000, 7000], "radius_m": 500}],
            "reform": {"shape": "v", "spacing_m": 100},
        },
        {"command": "drop", "aircraft": [3, 7], "at_s": 400},
    ],
}


def _with(path: str, value: object) -> dict:
    data = json.loads(json.dumps(EXAMPLE))
    node = data
    keys = path.split(".")
    for key in keys[:-1]:
        node = node[int(key)] if isinstance(node, list) else node[key]
    node[keys[-1]] = value
    return data


def test_design_example_loads_from_yaml_and_json(tmp_path: Path) -> None:
    import yaml

    (tmp_path / "s.yaml").write_text(yaml.safe_dump(EXAMPLE))
    (tmp_path / "s.json").write_text(json.dumps(EXAMPLE))
    a, b = load_scenario(tmp_path / "s.yaml"), load_scenario(tmp_path / "s.json")
    assert a == b
    assert [c.command for c in a.timeline] == ["assemble", "switch", "avoid", "drop"]
    assert a.aircraft.launch is not None and a.aircraft.launch.interval_s == 5


@pytest.mark.parametrize(
    ("path", "value", "field"),
    [
        ("aircraft.count", 0, "aircraft.count"),
        ("aircraft.speed_mps", "fast", "aircraft.speed_mps"),
        ("timeline.1.formation.shape", "w", "timeline.1.switch.formation.shape"),
        ("network.loss", 1.5, "network.loss"),
        ("timeline.3.aircraft", [3, 70], "timeline.3.aircraft"),
        ("aircraft.colour", "red", "aircraft.colour"),
    ],
)
def test_errors_name_the_bad_field_in_one_line(path: str, value: object, field: str) -> None:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(_with(path, value), "f.yaml")
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith("f.yaml: ")
    assert field in msg


def test_launch_and_initial_are_exclusive_and_counted() -> None:
    both = _with("aircraft.initial", {"positions": [[0, 0]] * 12})
    with pytest.raises(ScenarioError, match="exactly one of launch or initial"):
        parse_scenario(both)
    data = _with("aircraft.initial", {"positions": [[0, 0]] * 3})
    del data["aircraft"]["launch"]
    data["timeline"] = []
    with pytest.raises(ScenarioError, match="3 entries for count 12"):
        parse_scenario(data)


def test_unreadable_and_malformed_files_give_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\naircraft: {count: 2\n")
    with pytest.raises(ScenarioError, match="not valid YAML at line"):
        load_scenario(bad)
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "missing.yaml")
    (tmp_path / "list.json").write_text("[1, 2]")
    with pytest.raises(ScenarioError, match="mapping"):
        load_scenario(tmp_path / "list.json")


def test_published_schema_is_current() -> None:
    published = (ROOT / "docs" / "scenario.schema.json").read_text()
    assert published == schema_json(), "regenerate: python -m station.scenario > docs/scenario.schema.json"
    assert set(json.loads(published)["properties"]) == set(Scenario.model_fields)


def test_shipped_paper_scenarios_load() -> None:
    files = sorted((ROOT / "scenarios" / "paper").glob("*.yaml"))
    for f in files:
        load_scenario(f)


@pytest.mark.parametrize(
    ("path", "value", "field"),
    [
        ("timeline.3.at_s", 1e308, "timeline.3.drop.at_s"),
        ("network.delay_ms", 1e300, "network.delay_ms"),
        ("network.jitter_ms", 1e6, "network.jitter_ms"),
        ("timeline.0.point", [1e12, 0], "timeline.0.assemble.point.0"),
        ("timeline.2.area.length_m", 1e9, "timeline.2.avoid.area.length_m"),
        ("timeline.2.obstacles.0.radius_m", 1e7, "timeline.2.avoid.obstacles.0.radius_m"),
        ("timeline.1.formation.spacing_m", 1e6, "timeline.1.switch.formation.spacing_m"),
        ("aircraft.speed_mps", 1e5, "aircraft.speed_mps"),
        ("aircraft.launch.interval_s", 1e9, "aircraft.launch.interval_s"),
    ],
)
def test_numbers_beyond_their_documented_range_are_refused(path: str, value: object, field: str) -> None:
    """Every number has an upper bound the planner and the timers can honour (docs/scenario.md)."""
    with pytest.raises(ScenarioError, match="less than or equal") as info:
        parse_scenario(_with(path, value), "f.yaml")
    assert field in str(info.value)
