"""The scenario file: one pydantic v2 model shared by the planner, the runners and the ground station.

A scenario says where the swarm is (origin, aircraft, launch or initial positions), how the
network behaves, and the timeline of commands (assemble, switch, avoid, drop) run in order.
Frames and units follow docs/architecture.md: x east, y north, metres; compass headings in degrees.
`load_scenario` reads YAML or JSON and turns any problem into one ScenarioError line naming
the field; `schema_json` is the JSON Schema published as docs/scenario.schema.json.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, Field, ValidationError, model_validator

from companion.net.commands import (
    MAX_TIME_S,
    AircraftId,
    Assemble,
    Drop,
    Formation,
    Geofence,
    Launch,
    LaunchOrder,
    Model,
    Network,
    Point,
    Setup,
    TimelineEntry,
    describe,
)
from station.documents import DocumentError, load_json, load_yaml
from station.environment import Environment
from vehicle.ports import MAX_AIRCRAFT_ID

DEFAULT_COUNT = 12  # aircraft of the default scenario


class ScenarioError(ValueError):
    """A scenario that cannot be used; the message is one line naming the file and field."""


class Origin(Model):
    """Geodetic origin of the local plane."""

    lat: float = Field(ge=-90, le=90)
    lon: float = Field(ge=-180, le=180)
    alt_m: float = 0.0


class Initial(Model):
    """Aircraft already airborne at these positions, all on one heading (or one each)."""

    positions: list[Point] = Field(min_length=1)
    heading_deg: float | list[float] = 90.0


class Aircraft(Model):
    """The swarm's airframes and their constant-speed turn constraints."""

    count: int = Field(
        ge=1,
        le=MAX_AIRCRAFT_ID,
        description=f"aircraft ids 1..count (MAVLink system ids), at most {MAX_AIRCRAFT_ID}",
    )
    speed_mps: float = Field(default=30.0, gt=0, le=200)
    turn_radius_m: float = Field(default=300.0, gt=0, le=10_000)
    max_turn_deg: float = Field(default=90.0, gt=0, le=120)
    altitude_m: float = Field(default=300.0, gt=0, le=10_000)
    safe_distance_m: float = Field(
        default=50.0,
        ge=0,
        le=5000,
        description="horizontal separation the planner must keep (or the vertical one)",
    )
    vertical_separation_m: float = Field(
        default=30.0,
        ge=0,
        le=1000,
        description="vertical separation that also separates two aircraft (DESIGN.md: the separation rule)",
    )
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


class ProcessFault(Model):
    """Something that happens to one aircraft's processes at a scenario time (lockstep runs only).

    `aircraft_lost`: vehicle and companion are gone at once (a crash, or a drop nobody
    commanded). `vehicle_silent`: the vehicle stops answering; its companion runs on and falls
    silent on the bus. `companion_restart`: the companion process dies and comes back fresh
    (no memory, a new bus identity) `restart_after_s` later; its vehicle flies on meanwhile.
    `companion_lost`: the companion dies for good (its vehicle flies its companion-loss
    failsafe). `console_takeover`: a console (system 255) puts the vehicle in LOITER, which
    takes it over (docs/autopilot.md)."""

    at_s: float = Field(ge=0, le=MAX_TIME_S)
    aircraft: AircraftId
    fault: Literal[
        "aircraft_lost", "vehicle_silent", "companion_restart", "companion_lost", "console_takeover"
    ]
    restart_after_s: float = Field(
        default=0.0, ge=0, le=MAX_TIME_S, description="companion_restart: how long it is down"
    )


class Scenario(Model):
    """A whole scenario file."""

    name: str = Field(min_length=1)
    origin: Origin = Origin(lat=47.0, lon=8.0, alt_m=0.0)
    aircraft: Aircraft
    network: Network = Network()
    timeline: list[TimelineEntry] = Field(default_factory=list)
    process_faults: list[ProcessFault] = Field(default_factory=list, description="lockstep runs only")
    geofence: Geofence | None = Field(default=None, description="where the swarm may fly (docs/scenario.md)")
    environment: Environment = Field(
        default_factory=Environment, description="wind and turbulence (docs/scenario.md)"
    )

    def setup(self) -> Setup:
        """What the companions plan this scenario's commands with (the bus `Setup`)."""
        ac = self.aircraft
        launch = None
        if ac.launch is not None:
            order = list(range(1, ac.count + 1))
            launch = LaunchOrder(**ac.launch.model_dump(), order=order, climb_m=ac.altitude_m)
        return Setup(
            speed_mps=ac.speed_mps,
            turn_radius_m=ac.turn_radius_m,
            max_turn_deg=ac.max_turn_deg,
            safe_distance_m=ac.safe_distance_m,
            vertical_separation_m=ac.vertical_separation_m,
            launch=launch,
            geofence=self.geofence,
            altitude_m=None if self.geofence is None else ac.altitude_m,
        )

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
        for k, fault in enumerate(self.process_faults):
            if fault.aircraft > self.aircraft.count:
                ids = f"ids are 1..{self.aircraft.count}"
                raise ValueError(f"process_faults.{k}.aircraft: no aircraft {fault.aircraft} ({ids})")
        return self


def parse_scenario(data: object, source: str = "scenario") -> Scenario:
    """Validate already-parsed data (a dict) as a Scenario; raise ScenarioError naming the field."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: expected a mapping at the top level")
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(f"{source}: {describe(exc)}") from None
    return scenario


def default_scenario(count: int = DEFAULT_COUNT) -> Scenario:
    """The paper's start (`swarm up` and `gcs --autostart default`): aircraft launched from (0, 0)
    heading 90 assemble an inverted V at (0, 2000)."""
    return Scenario(
        name=f"swarm-up-default-{count}",
        aircraft=Aircraft(count=count, launch=Launch(point=(0.0, 0.0), interval_s=5.0, heading_deg=90.0)),
        timeline=[
            Assemble(
                point=(0.0, 2000.0),
                formation=Formation(shape="inverted_v", spacing_m=100.0, half_angle_deg=45.0),
            )
        ],
    )


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario from YAML (.yaml/.yml) or JSON; any problem is one ScenarioError line."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read ({exc.strerror or exc})") from None
    try:
        data = load_json(text) if p.suffix.lower() == ".json" else load_yaml(text)
    except DocumentError as exc:
        raise ScenarioError(f"{p}: {exc}") from None
    return parse_scenario(data, str(p))


def published_schema(model: type[BaseModel], title: str) -> str:
    """A model's JSON Schema as the project publishes it in docs/ (stable text, for the tests)."""
    schema = model.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = title
    return json.dumps(schema, indent=2, sort_keys=True) + "\n"


def schema_json() -> str:
    """The JSON Schema of the scenario file, as published in docs/scenario.schema.json."""
    return published_schema(Scenario, "fixedwing-swarm scenario")


if __name__ == "__main__":
    print(schema_json(), end="")
