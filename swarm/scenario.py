"""The scenario file: one pydantic v2 model shared by the planner, the runners and the ground station.

A scenario says where the swarm is (origin, aircraft, launch or initial positions), how the
network behaves, and the timeline of commands (assemble, switch, avoid, drop) run in order.
Frames and units follow DESIGN.md: x east, y north, metres; compass headings in degrees.
`load_scenario` reads YAML or JSON and turns any problem into one ScenarioError line naming
the field; `schema_json` is the JSON Schema published as docs/scenario.schema.json.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

Point = tuple[float, float]
Shape = Literal["v", "inverted_v", "line_abreast", "column", "echelon_left", "echelon_right", "custom"]


class ScenarioError(ValueError):
    """A scenario that cannot be used; the message is one line naming the file and field."""


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Origin(_Model):
    """Geodetic origin of the local plane."""

    lat: float = Field(ge=-90, le=90)
    lon: float = Field(ge=-180, le=180)
    alt_m: float = 0.0


class Launch(_Model):
    """Aircraft launched one by one from a point, interval_s apart, all on one heading."""

    point: Point = (0.0, 0.0)
    interval_s: float = Field(default=5.0, ge=0)
    heading_deg: float = 90.0


class Initial(_Model):
    """Aircraft already airborne at these positions, all on one heading (or one each)."""

    positions: list[Point] = Field(min_length=1)
    heading_deg: float | list[float] = 90.0


class Aircraft(_Model):
    """The swarm's airframes and their constant-speed turn constraints."""

    count: int = Field(ge=1, le=254, description="aircraft ids 1..count; the bus carries ids up to 254")
    speed_mps: float = Field(default=30.0, gt=0)
    turn_radius_m: float = Field(default=300.0, gt=0)
    max_turn_deg: float = Field(default=90.0, gt=0, le=120)
    altitude_m: float = Field(default=300.0, gt=0)
    safe_distance_m: float = Field(default=50.0, ge=0, description="separation the planner must keep")
    launch: Launch | None = None
    initial: Initial | None = None

    @model_validator(mode="after")
    def _one_start(self) -> Aircraft:
        if (self.launch is None) == (self.initial is None):
            raise ValueError("give exactly one of launch or initial")
        if self.initial is not None:
            if len(self.initial.positions) != self.count:
                raise ValueError(
                    f"initial.positions has {len(self.initial.positions)} entries for count {self.count}"
                )
            h = self.initial.heading_deg
            if isinstance(h, list) and len(h) != self.count:
                raise ValueError(f"initial.heading_deg has {len(h)} entries for count {self.count}")
        return self


class Network(_Model):
    """The swarm bus: topology, per-message loss, delay, and optional loss per consensus round."""

    topology: Literal["full", "range", "random"] = "full"
    loss: float = Field(default=0.0, ge=0, le=1)
    delay_ms: float = Field(default=0.0, ge=0)
    loss_by_round: list[Annotated[float, Field(ge=0, le=1)]] = Field(default_factory=list)
    range_m: float | None = Field(default=None, gt=0, description="link range for topology 'range'")
    dead_reckoning: bool = Field(default=False, description="fill lost messages with propagated last states")

    def fault_spec(self) -> dict[str, Any] | None:
        """The channel faults as a bus fault spec (`FaultConfig.from_dict`, a "faults" command
        body); None for a perfect network. A range limit only for the "range" topology
        ("random" flies as "full"); dead_reckoning is the agents' setting, not the channel's."""
        ranged = self.topology == "range"
        if not (self.loss or any(self.loss_by_round) or self.delay_ms or ranged):
            return None
        return {
            "loss": self.loss,
            "loss_by_round": list(self.loss_by_round),
            "delay_ms": self.delay_ms,
            "topology": "range" if ranged else "full",
            "range_m": self.range_m if ranged else None,
        }

    @model_validator(mode="after")
    def _range_given(self) -> Network:
        if self.topology == "range" and self.range_m is None:
            raise ValueError("topology 'range' needs range_m")
        return self


class Formation(_Model):
    """A target formation: shape, spacing (the paper's x interval), V half angle, heading."""

    shape: Shape
    spacing_m: float = Field(default=100.0, gt=0)
    half_angle_deg: float = Field(default=45.0, ge=0, lt=90)
    heading_deg: float | None = Field(default=None, description="direction of flight; default: keep current")
    offsets: list[Point] | None = Field(default=None, description="custom shape: (along, lateral) per slot")
    assignment: Literal["optimal", "index"] = "optimal"

    @model_validator(mode="after")
    def _custom_offsets(self) -> Formation:
        if self.shape == "custom" and not self.offsets:
            raise ValueError("shape 'custom' needs offsets")
        return self


class Area(_Model):
    """The rectangular obstacle-avoidance area (centre, length along x, width along y)."""

    center: Point
    length_m: float = Field(gt=0)
    width_m: float = Field(gt=0)


class Obstacle(_Model):
    """A circular obstacle."""

    center: Point
    radius_m: float = Field(gt=0)


class Assemble(_Model):
    """Gather the launched aircraft into a formation at a point."""

    command: Literal["assemble"] = "assemble"
    point: Point
    formation: Formation


class Switch(_Model):
    """Change to another formation from the current one."""

    command: Literal["switch"] = "switch"
    formation: Formation


class Avoid(_Model):
    """Cross an area with obstacles in sub-formations, then reform."""

    command: Literal["avoid"] = "avoid"
    area: Area
    obstacles: list[Obstacle] = Field(default_factory=list)
    reform: Formation


class Drop(_Model):
    """Aircraft lost (ids, 1-based) at a scenario time; the rest re-plan the last formation."""

    command: Literal["drop"] = "drop"
    aircraft: list[int] = Field(min_length=1)
    at_s: float = Field(default=0.0, ge=0)
    formation: Formation | None = Field(default=None, description="reform into this; default: last formation")


Command = Annotated[Assemble | Switch | Avoid | Drop, Field(discriminator="command")]


class Scenario(_Model):
    """A whole scenario file."""

    name: str = Field(min_length=1)
    origin: Origin = Origin(lat=47.0, lon=8.0, alt_m=0.0)
    aircraft: Aircraft
    network: Network = Network()
    timeline: list[Command] = Field(default_factory=list)

    @model_validator(mode="after")
    def _ids_exist(self) -> Scenario:
        for k, cmd in enumerate(self.timeline):
            if isinstance(cmd, Drop):
                bad = [a for a in cmd.aircraft if not 1 <= a <= self.aircraft.count]
                if bad:
                    raise ValueError(
                        f"timeline.{k}.aircraft: no aircraft {bad} (ids are 1..{self.aircraft.count})"
                    )
            if isinstance(cmd, Assemble) and self.aircraft.launch is None:
                raise ValueError(f"timeline.{k}: assemble needs aircraft.launch")
        return self


def _describe(err: ValidationError) -> str:
    first = err.errors()[0]
    loc = ".".join(str(p) for p in first["loc"] if not str(p).startswith(("function-", "tagged-union")))
    msg = first["msg"].removeprefix("Value error, ")
    more = err.error_count() - 1
    tail = f" (and {more} more error{'s' if more > 1 else ''})" if more > 0 else ""
    return f"{loc}: {msg}{tail}" if loc else f"{msg}{tail}"


def parse_scenario(data: object, source: str = "scenario") -> Scenario:
    """Validate already-parsed data (a dict) as a Scenario; raise ScenarioError naming the field."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: expected a mapping at the top level")
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(f"{source}: {_describe(exc)}") from None
    _check_finite(data, source)
    return scenario


def _check_finite(data: object, source: str, path: str = "") -> None:
    if isinstance(data, float) and not math.isfinite(data):
        raise ScenarioError(f"{source}: {path or 'scenario'}: numbers must be finite")
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, list) else []
    for key, value in items:
        _check_finite(value, source, f"{path}.{key}" if path else str(key))


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario from YAML (.yaml/.yml) or JSON; any problem is one ScenarioError line."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read ({exc.strerror or exc})") from None
    try:
        data = json.loads(text) if p.suffix.lower() == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        mark = getattr(exc, "problem_mark", None)
        lineno = exc.lineno if isinstance(exc, json.JSONDecodeError) else (mark.line + 1 if mark else None)
        line = f" at line {lineno}" if lineno is not None else ""
        kind = "JSON" if p.suffix.lower() == ".json" else "YAML"
        raise ScenarioError(f"{p}: not valid {kind}{line}") from None
    return parse_scenario(data, str(p))


def schema_json() -> str:
    """The JSON Schema of the scenario file, as published in docs/scenario.schema.json."""
    schema = Scenario.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "fixedwing-swarm scenario"
    return json.dumps(schema, indent=2, sort_keys=True) + "\n"


if __name__ == "__main__":
    print(schema_json(), end="")
