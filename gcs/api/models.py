"""Response models of the REST API, so /docs shows every body and the OpenAPI schema is complete."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

from companion.net.kinds import CommandKind, CommandState


class ErrorOut(BaseModel):
    detail: str


class FieldError(BaseModel):
    loc: list[str | int] = Field(description="where: body, then the field path")
    msg: str
    type: str
    input: Any = None
    ctx: dict[str, Any] | None = None


class ValidationErrorsOut(BaseModel):
    detail: list[FieldError]


class ScenarioCreated(BaseModel):
    id: str
    name: str


class ScenarioOut(BaseModel):
    id: str
    name: str
    created_unix_s: float
    started_unix_s: list[float] = Field(description="wall-clock times this scenario was started")
    scenario: dict[str, Any] = Field(description="the validated scenario, as the scenario schema dumps it")


class ScenarioSummary(BaseModel):
    id: str
    name: str
    created_unix_s: float
    started_unix_s: list[float]


class CommandAccepted(BaseModel):
    id: int = Field(description="command id; poll GET /api/commands/{id}")
    kind: CommandKind
    status: CommandState
    queued_behind: int | None = Field(description="while queued: the command it waits for")


class SeparationOut(BaseModel):
    """The separation rule over a command's flight as the ground station's telemetry showed it
    (docs/swarm-run.md's `separation`): two airborne aircraft are separated `safe_distance_m`
    apart horizontally or `vertical_separation_m` vertically."""

    closest_pair: list[int] | None = Field(description="ids of the pair with the least separation ratio")
    horizontal_m: float | None
    vertical_m: float | None
    ratio: float | None = Field(
        description="max(h / safe_distance_m, v / vertical_separation_m); < 1 violates"
    )
    at_s: float | None = Field(description="swarm time of the closest approach")
    violations: int = Field(description="violation episodes: a pair closer than both, once per run of ticks")
    violation_pair_s: float = Field(description="pair-seconds in violation")


class CommandOut(BaseModel):
    id: int
    kind: CommandKind
    status: CommandState
    reason: str = Field(description="why it failed, was superseded or cancelled; empty otherwise")
    queued_behind: int | None = Field(description="while queued: the command it waits for")
    comm_rounds: int | None = Field(description="planner communication rounds, once the swarm reports")
    deadline_s: float | None = Field(description="swarm time by which it ends at the latest, once sent")
    planned_arrival_s: float | None = Field(description="the latest arrival its members planned (swarm time)")
    plan_complete: bool = Field(description="every member that planned did so from every member's pose")
    members: list[int] = Field(description="the aircraft it was sent to; empty before it is sent")
    metrics: dict[str, Any] = Field(description="figures to show (errors, spreads, times); never decided on")
    body: dict[str, Any]
    scenario_id: str | None
    created_unix_s: float
    updated_unix_s: float
    separation: SeparationOut | None = Field(
        default=None,
        description="GET /api/commands/{id}: the separation rule while it ran, from the telemetry "
        "(null: it has not run since the ground station started)",
    )


class RouteOut(BaseModel):
    """One member's planned route, as its companion reported it."""

    aircraft_id: int
    waypoints: list[tuple[float, float]] = Field(
        description="local x east, y north (m); flown with tangent arcs of the turn radius"
    )
    path: list[tuple[float, float]] = Field(description="points along the route as flown, at most 25 m apart")
    slot: tuple[float, float] | None = Field(
        description="where the route ends: the aircraft's place in the formation at its planned arrival"
    )
    planned_arrival_s: float | None = Field(description="swarm time this member's plan arrives")


class PlanOut(BaseModel):
    """GET /api/commands/{id}/plan: what the swarm planned, from its members' reports (never guessed)."""

    command_id: int
    members: list[int] = Field(description="the aircraft it was sent to; empty before it is sent")
    planned_arrival_s: float | None = Field(description="the latest arrival its members planned (swarm time)")
    turn_radius_m: float = Field(description="the turn radius `path` was drawn with (the started scenario's)")
    routes: list[RouteOut] = Field(description="every member that has reported a route, ascending ids")


class IntervalOut(BaseModel):
    """The wall-clock span a command covers, as the store knows it (Unix seconds)."""

    start_s: float = Field(description="when it was stored (queued); the store keeps no send time")
    end_s: float | None = Field(description="when it reached its final state; null while it is not final")


class CommandDetail(CommandOut):
    """GET /api/commands/{id}: the command, the interval it covers and its members' tlogs of it."""

    interval: IntervalOut
    tlogs: dict[str, str] = Field(
        description="swarm member id -> path of its tlog cut to the interval (GET, needs the token)"
    )


class LinkOut(BaseModel):
    connected: bool
    healthy: bool = Field(description="connected and heard from within the link timeout")
    connects: int
    disconnects: int
    messages: int
    bytes_in: int
    foreign_messages: int
    bad_frames: int
    bad_values: int = Field(
        default=0, description="messages refused for a value no aircraft can have (out of range, not finite)"
    )
    signing_rejected: int = Field(
        default=0, description="frames dropped for failing MAVLink signing (unsigned, bad, replayed)"
    )


class AircraftOut(BaseModel):
    """Latest MAVLink state of one aircraft; None until the field's message has arrived."""

    id: int
    member: bool = Field(description="in the swarm; false for a vehicle the ground station only watches")
    lat: float | None
    lon: float | None
    alt_m: float | None = Field(description="height above home, m")
    alt_msl_m: float | None
    x_m: float | None = Field(description="east of the origin, m")
    y_m: float | None = Field(description="north of the origin, m")
    heading_deg: float | None = Field(description="compass, 0 = north")
    airspeed_mps: float | None
    groundspeed_mps: float | None
    climb_mps: float | None
    throttle_pct: int | None
    roll_deg: float | None
    pitch_deg: float | None
    mode: str | None = Field(description="ArduPlane mode name")
    mode_number: int | None
    armed: bool
    control: Literal["swarm", "console", "failsafe"] | None = Field(
        description="who controls it: its companion (swarm), a console that took it over, or its own"
        " failsafe (companion lost); None until the vehicle says"
    )
    battery_remaining_pct: int | None
    last_seen_s: float | None = Field(description="seconds since the last message from this aircraft")
    last_seen_unix_s: float | None
    link: LinkOut


class ReleaseOut(BaseModel):
    id: int
    result: Literal["accepted"]
    control: Literal["swarm", "console", "failsafe"] | None = Field(
        description="as the vehicle last streamed it; `swarm` within a second of the release"
    )


class OriginOut(BaseModel):
    lat: float
    lon: float
    alt_m: float


class HealthOut(BaseModel):
    status: Literal["ok"]
    uptime_s: float
    aircraft: int
    links_up: int
    ws_clients: int
    sink: str
    origin: OriginOut | None
    task_restarts: dict[str, int] = Field(
        default_factory=dict, description="background task -> times it raised and was started again"
    )


class ScenarioStarted(BaseModel):
    scenario_id: str
    command_id: int = Field(description="the `start` command recorded for this start")
    status: CommandState


class ReplayFlightOut(BaseModel):
    """A flight that can be replayed (GET /api/replay/flights)."""

    flight: str = Field(description="its id in /api/replay/flights/{flight}: `run`, or `start-<command id>`")
    name: str = Field(description="the scenario's name")
    source: Literal["run", "ground-station"]
    scenario_id: str | None = Field(description="the stored scenario (the ground station's flights)")
    start_unix_s: float = Field(description="scenario time 0, Unix s")
    end_unix_s: float
    duration_s: float
    aircraft: list[int] = Field(description="the aircraft with telemetry (tlogs) in it")


class ReplayAircraftOut(BaseModel):
    """One aircraft's columns: a value per sample (null: not known yet), discrete fields as changes."""

    id: int
    member: bool
    x_m: list[float | None] = Field(description="east of the origin, m (0.1 m)")
    y_m: list[float | None] = Field(description="north of the origin, m (0.1 m)")
    alt_m: list[float | None] = Field(description="above home, m")
    heading_deg: list[float | None]
    airspeed_mps: list[float | None]
    groundspeed_mps: list[float | None]
    last_seen_s: list[float | None] = Field(description="age of its newest message at the sample, s")
    mode: list[tuple[int, str | None]] = Field(description="[sample, mode] from that sample on")
    armed: list[tuple[int, bool | None]] = Field(description="[sample, armed] from that sample on")
    control: list[tuple[int, str | None]] = Field(description="[sample, control] from that sample on")


class ReplayCommandRowOut(BaseModel):
    """A command as the Commands panel shows it, from `t_s` on."""

    t_s: float = Field(description="scenario seconds")
    status: str
    reason: str
    queued_behind: int | None
    comm_rounds: int | None
    planned_arrival_s: float | None = Field(description="swarm time, as the live row has it")
    members: list[int]
    reporting_aircraft: int | None


class ReplayCommandOut(BaseModel):
    id: int
    kind: str
    scenario_id: str | None
    rows: list[ReplayCommandRowOut] = Field(description="in time order; the first: when it appeared")


class ReplayOverlayOut(BaseModel):
    t_s: float = Field(description="scenario seconds from which this overlay was shown")
    overlay: dict[str, Any] = Field(description="as the telemetry frame's `overlay`")


class ReplayFiguresOut(BaseModel):
    """The live frame's `figures`, a value per sample."""

    formation_error_max_m: list[float | None]
    formation_error_rms_m: list[float | None]
    closest_pair: list[list[int] | None]
    horizontal_m: list[float | None]
    vertical_m: list[float | None]
    ratio: list[float | None]
    command_id: list[int | None] = Field(description="the flight command whose formation was measured")


class ReplayTimelineOut(BaseModel):
    """GET /api/replay/flights/{flight}: the flight sampled every `dt_s` (docs/gcs.md, Replay)."""

    version: int
    flight: str
    name: str
    source: Literal["run", "ground-station"]
    start_unix_s: float = Field(description="sample 0 and scenario time 0, Unix s")
    dt_s: float = Field(description="sample spacing, s (0.5, coarser for very long flights)")
    count: int = Field(description="samples per aircraft")
    duration_s: float
    swarm_clock: bool = Field(description="scenario seconds are the swarm clock (a lockstep run)")
    origin: OriginOut | None
    origin_source: Literal["scenario", "home"] | None
    safe_distance_m: float
    vertical_separation_m: float
    overlays: list[ReplayOverlayOut]
    aircraft: list[ReplayAircraftOut]
    commands: list[ReplayCommandOut]
    figures: ReplayFiguresOut
