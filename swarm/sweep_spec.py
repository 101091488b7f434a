"""The sweep SPEC of `swarm sweep`: which scenarios, seeds and overrides to fly (pure, no Ray).

A SPEC names scenario files, seeds and axes: dotted paths into the scenario (`network.loss`,
`timeline.1.formation.spacing_m`) or into the run options (`run.wind_north_mps`), each with a
list of values. `load_sweep` turns it into a SweepPlan, every point already validated: each
override is applied to each scenario and the result checked by the scenario schema before
anything flies, so a bad path or value is one SweepError line naming it, never a failed run.
`schema_json` is the JSON Schema published as docs/sweep.schema.json.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, JsonValue, ValidationError, field_validator

from companion.net.commands import Model, describe
from station.documents import DocumentError, load_yaml
from station.scenario import Scenario, ScenarioError, parse_scenario, published_schema

RUN_PREFIX = "run."  # axes under this prefix set run options, the others scenario fields


class SweepError(ValueError):
    """A SPEC that cannot be used; the message is one line naming the file and what is wrong."""


class RunSettings(Model):
    """The options of `swarm run` (same defaults), plus the airframe the lockstep runtime offers."""

    wind_east_mps: float = Field(default=0.0, description="steady wind blowing toward east (--wind-east)")
    wind_north_mps: float = Field(default=0.0, description="steady wind blowing toward north (--wind-north)")
    toa_loop: bool = Field(default=True, description="time-of-arrival airspeed loop (false: --no-toa)")
    hold_s: float = Field(default=60.0, ge=0, description="formation hold measured after each command")
    max_time_s: float = Field(default=3600.0, gt=0, description="stop after this much simulated time")
    mavlink_signing: bool = Field(
        default=False,
        description="every vehicle requires signed MAVLink, companions sign (--mavlink-signing)",
    )
    airframe: Literal["jsbsim", "kinematic"] = Field(
        default="jsbsim", description="kinematic: the fast point-mass stand-in (not what `swarm run` flies)"
    )


class Success(Model):
    """What counts as a successful run: the judged commands done, 0 collisions, errors within tolerance."""

    formation_error_m: float = Field(
        default=10.0, gt=0, description="largest formation_error_max_m a judged command may have"
    )
    arrival_spread_s: float | None = Field(
        default=None, gt=0, description="largest arrival_spread_s a judged command may have (null: any)"
    )
    command: int | None = Field(
        default=None, ge=0, description="judge only this timeline command (0-based); null: every command"
    )


class SweepSpec(Model):
    """A whole SPEC file."""

    scenarios: list[str] = Field(min_length=1, description="scenario files, relative to the SPEC")
    seeds: list[int] | int = Field(description="a list of seeds, or a count K meaning seeds 1..K")
    axes: dict[str, list[JsonValue]] = Field(
        default_factory=dict,
        description="dotted path (scenario field, or run.<option>) -> the values it takes",
    )
    run: RunSettings = Field(default_factory=RunSettings, description="run options of every point")
    samples: int | None = Field(
        default=None, ge=1, description="fly this many points drawn from the grid (null: the full grid)"
    )
    sample_seed: int = Field(default=0, description="seed of the draw of `samples`")
    timeout_s: float = Field(default=900.0, gt=0, description="wall-time budget of one run")
    success: Success = Field(default_factory=Success)

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, v: list[int] | int) -> list[int] | int:
        if isinstance(v, int) and v < 1:
            raise ValueError("a seed count must be at least 1")
        if isinstance(v, list) and (not v or len(set(v)) != len(v)):
            raise ValueError("give at least one seed, each once")
        return v

    @field_validator("axes")
    @classmethod
    def _axes(cls, v: dict[str, list[JsonValue]]) -> dict[str, list[JsonValue]]:
        for path, values in v.items():
            if not values:
                raise ValueError(f"{path}: give at least one value")
            if not path or any(not part for part in path.split(".")):
                raise ValueError(f"{path!r}: not a dotted path")
        return v

    def seed_list(self) -> list[int]:
        return list(range(1, self.seeds + 1)) if isinstance(self.seeds, int) else list(self.seeds)


Override = tuple[str, JsonValue]


class Point(BaseModel):
    """One run of a sweep: a scenario (as the SPEC names it), a seed and the axes' values."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    scenario: str
    seed: int
    overrides: tuple[Override, ...] = ()

    @property
    def key(self) -> str:
        """What --resume matches a journal row on: the point's values, not its place in the grid."""
        return json.dumps([self.scenario, self.seed, [list(o) for o in self.overrides]], sort_keys=True)

    @property
    def folder(self) -> str:
        """A readable, unique folder name for --keep-runs."""
        digest = hashlib.sha1(self.key.encode()).hexdigest()[:10]
        return f"{Path(self.scenario).stem}-seed{self.seed}-{digest}"


@dataclass(frozen=True, slots=True)
class PlannedPoint:
    """A point with the scenario and run options it flies, both validated."""

    point: Point
    scenario: Scenario
    settings: RunSettings


@dataclass(frozen=True, slots=True)
class SweepPlan:
    """Every point of a SPEC, in grid order (scenario, then axes in SPEC order, then seed)."""

    spec: SweepSpec
    source: Path
    points: list[PlannedPoint]

    @property
    def axes(self) -> list[str]:
        return list(self.spec.axes)


def _set_path(data: Any, path: str, value: JsonValue) -> None:
    """Set a dotted path in parsed YAML, creating missing mappings; list parts are indexes."""
    parts = path.split(".")
    node = data
    for k, part in enumerate(parts):
        last = k == len(parts) - 1
        above = ".".join(parts[:k])
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise SweepError(f"{above} has no entry {part} (it has {len(node)})")
            if last:
                node[int(part)] = copy.deepcopy(value)
            else:
                node = node[int(part)]
        elif isinstance(node, dict):
            if last:
                node[part] = copy.deepcopy(value)
            else:
                node = node.setdefault(part, {})
        else:
            raise SweepError(f"{above} is a value, not a mapping or list")


def apply_overrides(data: dict[str, Any], overrides: tuple[Override, ...], source: str) -> Scenario:
    """The scenario `data` with the scenario overrides applied, validated (raises SweepError)."""
    out = copy.deepcopy(data)
    for path, value in overrides:
        if not path.startswith(RUN_PREFIX):
            try:
                _set_path(out, path, value)
            except SweepError as exc:
                raise SweepError(f"{source}: axes.{path}: {exc}") from None
    try:
        return parse_scenario(out, source)
    except ScenarioError as exc:
        raise SweepError(str(exc)) from None


def apply_run_overrides(base: RunSettings, overrides: tuple[Override, ...]) -> RunSettings:
    """The run options with the run.* overrides applied, validated (raises SweepError)."""
    changes = {p.removeprefix(RUN_PREFIX): v for p, v in overrides if p.startswith(RUN_PREFIX)}
    unknown = sorted(set(changes) - set(RunSettings.model_fields))
    if unknown:
        names = ", ".join(RunSettings.model_fields)
        raise SweepError(f"axes.{RUN_PREFIX}{unknown[0]}: not a run option ({names})")
    try:
        return RunSettings.model_validate({**base.model_dump(), **changes})
    except ValidationError as exc:
        raise SweepError(f"axes.{RUN_PREFIX}{describe(exc)}") from None


def _read_yaml(path: Path, what: str) -> Any:
    try:
        return load_yaml(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise SweepError(f"{path}: cannot read {what} ({exc.strerror or exc})") from None
    except DocumentError as exc:
        raise SweepError(f"{path}: {exc}") from None


def parse_spec(data: object, source: str) -> SweepSpec:
    """Validate parsed YAML as a SweepSpec; raise SweepError naming the field."""
    if not isinstance(data, dict):
        raise SweepError(f"{source}: expected a mapping at the top level")
    try:
        return SweepSpec.model_validate(data)
    except ValidationError as exc:
        raise SweepError(f"{source}: {describe(exc)}") from None


def plan_points(spec: SweepSpec, source: Path) -> list[PlannedPoint]:
    """Every point of the grid (or the drawn sample), each override applied and validated."""
    axes = list(spec.axes.items())
    combos = [
        tuple(zip((p for p, _ in axes), values, strict=True))
        for values in itertools.product(*(v for _, v in axes))
    ]
    seeds = spec.seed_list()
    grid = [(name, k, seed) for name in spec.scenarios for k in range(len(combos)) for seed in seeds]
    if spec.samples is not None:
        if spec.samples > len(grid):
            raise SweepError(f"{source}: samples: {spec.samples} is more than the {len(grid)} grid points")
        chosen = sorted(random.Random(spec.sample_seed).sample(range(len(grid)), spec.samples))
        grid = [grid[i] for i in chosen]
    raw = {name: _read_yaml(source.parent / name, "scenario") for name in spec.scenarios}
    built: dict[tuple[str, int], tuple[Scenario, RunSettings]] = {}  # one per scenario and combination
    out = []
    for name, k, seed in grid:
        combo = combos[k]
        if (name, k) not in built:
            data = raw[name]
            if not isinstance(data, dict):
                raise SweepError(f"{source.parent / name}: expected a mapping at the top level")
            try:
                built[name, k] = (
                    apply_overrides(data, combo, name),
                    apply_run_overrides(spec.run, combo),
                )
            except SweepError as exc:
                given = ", ".join(f"{p}={json.dumps(v)}" for p, v in combo)
                raise SweepError(f"{source}: {exc}{f' (with {given})' if given else ''}") from None
        scenario, settings = built[name, k]
        out.append(PlannedPoint(Point(scenario=name, seed=seed, overrides=combo), scenario, settings))
    return out


def load_sweep(path: str | Path) -> SweepPlan:
    """Read a SPEC and plan every point; any problem is one SweepError line."""
    source = Path(path)
    spec = parse_spec(_read_yaml(source, "the SPEC"), str(source))
    return SweepPlan(spec, source, plan_points(spec, source))


def schema_json() -> str:
    """The JSON Schema of the SPEC file, as published in docs/sweep.schema.json."""
    return published_schema(SweepSpec, "fixedwing-swarm sweep SPEC")


if __name__ == "__main__":
    print(schema_json(), end="")
