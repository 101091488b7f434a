"""The sweep SPEC (pure): grid order, seeds, sampling, overrides applied and validated up front,
one-line errors naming the bad path, the published schema, the shipped SPECs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from swarm.sweep_spec import SweepError, SweepSpec, load_sweep, schema_json

ROOT = Path(__file__).resolve().parents[1]
FOUR = {
    "name": "four",
    "aircraft": {"count": 4, "initial": {"positions": [[0, 0], [0, 250], [0, 500], [0, 750]]}},
    "timeline": [{"command": "switch", "formation": {"shape": "v", "spacing_m": 100}}],
}
LAUNCHED = {
    "name": "launched",
    "aircraft": {"count": 6, "launch": {"point": [0, 0], "interval_s": 5, "heading_deg": 90}},
    "timeline": [{"command": "assemble", "point": [0, 2000], "formation": {"shape": "inverted_v"}}],
}


def _spec(tmp_path: Path, spec: dict, **scenarios: dict) -> Path:
    for name, data in (scenarios or {"four": FOUR}).items():
        (tmp_path / f"{name}.yaml").write_text(json.dumps(data))
    path = tmp_path / "spec.yaml"
    path.write_text(json.dumps(spec))
    return path


def test_grid_in_order_with_every_override_applied(tmp_path: Path) -> None:
    spec = {
        "scenarios": ["four.yaml", "launched.yaml"],
        "seeds": 2,
        "axes": {"network.loss": [0, 0.3], "run.wind_north_mps": [0.0, 5.0], "aircraft.speed_mps": [28]},
        "run": {"hold_s": 12},
    }
    plan = load_sweep(_spec(tmp_path, spec, four=FOUR, launched=LAUNCHED))
    assert len(plan.points) == 2 * 2 * 2 * 1 * 2
    first, last = plan.points[0], plan.points[-1]
    assert (first.point.scenario, first.point.seed, last.point.scenario, last.point.seed) == (
        "four.yaml",
        1,
        "launched.yaml",
        2,
    )
    assert [p.point.seed for p in plan.points[:4]] == [1, 2, 1, 2]  # seeds vary fastest
    assert last.scenario.network.loss == 0.3 and last.scenario.aircraft.speed_mps == 28
    assert last.settings.wind_north_mps == 5.0 and last.settings.hold_s == 12
    assert first.scenario.network.loss == 0 and first.settings.wind_north_mps == 0
    assert len({p.point.key for p in plan.points}) == len(plan.points)
    assert len({p.point.folder for p in plan.points}) == len(plan.points)


def test_list_paths_and_whole_blocks(tmp_path: Path) -> None:
    spec = {
        "scenarios": ["four.yaml"],
        "seeds": [7],
        "axes": {
            "timeline.0.formation.spacing_m": [80, 120],
            "network": [{"loss": 0.1}, {"loss_by_round": [0.18, 0.09], "topology": "random"}],
        },
    }
    plan = load_sweep(_spec(tmp_path, spec))
    spacings = [p.scenario.timeline[0].final_formation.spacing_m for p in plan.points]  # type: ignore[union-attr]
    assert spacings == [80, 80, 120, 120]
    assert plan.points[1].scenario.network.loss_by_round == [0.18, 0.09]


def test_sampling_is_a_seeded_subset_of_the_grid(tmp_path: Path) -> None:
    spec = {"scenarios": ["four.yaml"], "seeds": 10, "axes": {"network.loss": [0, 0.1, 0.2]}}
    full = [p.point.key for p in load_sweep(_spec(tmp_path, spec)).points]
    a = [p.point.key for p in load_sweep(_spec(tmp_path, {**spec, "samples": 7, "sample_seed": 3})).points]
    b = [p.point.key for p in load_sweep(_spec(tmp_path, {**spec, "samples": 7, "sample_seed": 3})).points]
    c = [p.point.key for p in load_sweep(_spec(tmp_path, {**spec, "samples": 7, "sample_seed": 4})).points]
    assert a == b and a != c and len(a) == 7
    assert a == [k for k in full if k in a]  # grid order kept


@pytest.mark.parametrize(
    ("axes", "extra", "message"),
    [
        ({"network.los": [0.1]}, {}, r"spec\.yaml: four\.yaml: network\.los: Extra inputs are not permitted"),
        (
            {"network.loss": [0.1, 2]},
            {},
            r"network\.loss: .*less than or equal to 1 \(with network\.loss=2\)",
        ),
        (
            {"timeline.3.formation.spacing_m": [50]},
            {},
            r"axes\.timeline\.3\.formation\.spacing_m: timeline has no entry 3 \(it has 1\)",
        ),
        ({"aircraft.count.x": [1]}, {}, r"axes\.aircraft\.count\.x: aircraft\.count is a value"),
        ({"aircraft.count": [5]}, {}, r"initial\.positions has 4 entries for count 5"),
        ({"run.wind": [1]}, {}, r"axes\.run\.wind: not a run option \(wind_east_mps, "),
        ({"run.hold_s": [-1]}, {}, r"axes\.run\.hold_s: Input should be greater than or equal to 0"),
        ({"network.loss": []}, {}, r"spec\.yaml: axes: network\.loss: give at least one value"),
        ({}, {"samples": 2}, r"samples: 2 is more than the 1 grid points"),
        ({}, {"seeds": 0}, r"seeds: .*at least 1"),
        ({}, {"sedes": 1}, r"sedes: Extra inputs are not permitted"),
        ({}, {"scenarios": ["missing.yaml"]}, r"missing\.yaml: cannot read scenario"),
    ],
)
def test_a_bad_spec_is_one_line_naming_it(tmp_path: Path, axes: dict, extra: dict, message: str) -> None:
    spec = {"scenarios": ["four.yaml"], "seeds": 1, "axes": axes, **extra}
    with pytest.raises(SweepError, match=message) as info:
        load_sweep(_spec(tmp_path, spec))
    assert "\n" not in str(info.value)


def test_published_schema_is_current() -> None:
    published = (ROOT / "docs" / "sweep.schema.json").read_text()
    assert published == schema_json(), "regenerate: python -m swarm.sweep_spec > docs/sweep.schema.json"
    assert set(json.loads(published)["properties"]) == set(SweepSpec.model_fields)


def test_shipped_specs_plan() -> None:
    specs = sorted((ROOT / "scenarios" / "sweeps").glob("*.yaml"))
    assert specs
    for path in specs:
        assert load_sweep(path).points
