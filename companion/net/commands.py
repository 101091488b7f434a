"""Typed commands: what the ground station asks of the swarm, decoded once.

One set of pydantic models is the schema of a scenario's timeline entries, of the REST
command bodies and of the bus `Command` body, so nothing downstream re-parses a dict or
restates a default. A command on the bus is an `Order`: the command itself (`spec`), the
members it is for, when it was issued (every member derives its round schedule from that,
whichever copy of a retransmitted frame it heard) and the `Setup` every member plans it
with (kinematics, safety distance, launch), so `swarm plan` and the companions plan alike.

Kinds (`companion.net.kinds.CommandKind`): assemble, switch, avoid, drop, faults, one name
each everywhere. The REST route `/api/commands/formation` posts a `switch`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    TypeAdapter,
    ValidationError,
    field_validator,
    model_validator,
)

from companion.net import fault_config
from companion.net.kinds import BUS_KINDS
from companion.net.messages import GCS_ID, Command
from vehicle.ports import MAX_AIRCRAFT_ID

# The ranges every number of a command or scenario is held to: what the planner and the timers
# can honour (docs/scenario.md, "Ranges"). Positions are metres in the local plane.
MAX_COORD_M = 100_000.0  # a point's |x| and |y|; the planner plans within 50 km of each other
MAX_LENGTH_M = 50_000.0  # spacings, areas, radii, ranges
MAX_TIME_S = 86_400.0  # scenario times: a day of swarm time
MAX_DELAY_MS = 10_000.0  # bus delay and jitter: the replay window is 10 s
Coordinate = Annotated[float, Field(ge=-MAX_COORD_M, le=MAX_COORD_M)]
Length = Annotated[float, Field(gt=0, le=MAX_LENGTH_M)]
Point = tuple[Coordinate, Coordinate]


def _bus_id(value: int) -> int:
    if MAX_AIRCRAFT_ID < value < GCS_ID:
        raise ValueError(
            f"{value} is neither an aircraft id (1..{MAX_AIRCRAFT_ID}) nor the ground station ({GCS_ID})"
        )
    return value


AircraftId = Annotated[int, Field(ge=1, le=MAX_AIRCRAFT_ID)]
BusId = Annotated[
    int,
    Field(
        ge=1,
        le=GCS_ID,
        description=f"an aircraft id (1..{MAX_AIRCRAFT_ID}), or {GCS_ID} for the ground station",
    ),
    AfterValidator(_bus_id),
]
Shape = Literal["v", "inverted_v", "line_abreast", "column", "echelon_left", "echelon_right", "custom"]


class CommandError(ValueError):
    """A command that cannot be used as it came; the message is one line naming the field."""


class Model(BaseModel):
    """Frozen; unknown fields and non-finite numbers are errors: a typo is never silently ignored."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Formation(Model):
    """A target formation: shape, spacing (the paper's x interval), V half angle, heading."""

    shape: Shape
    spacing_m: float = Field(default=100.0, gt=0, le=MAX_LENGTH_M)
    half_angle_deg: float = Field(default=45.0, ge=0, lt=90)
    heading_deg: float | None = Field(default=None, description="direction of flight; default: keep current")
    offsets: list[Point] | None = Field(default=None, description="custom shape: (along, lateral) per slot")
    assignment: Literal["optimal", "index"] = "optimal"

    @model_validator(mode="after")
    def _custom_offsets(self) -> Formation:
        if self.shape == "custom" and not self.offsets:
            raise ValueError("shape 'custom' needs offsets")
        return self


class Area(Model):
    """The rectangular obstacle-avoidance area (centre, length along x, width along y)."""

    center: Point
    length_m: Length
    width_m: Length


class Obstacle(Model):
    """A circular obstacle."""

    center: Point
    radius_m: Length


class Launch(Model):
    """Aircraft launched one by one from a point, interval_s apart, all on one heading."""

    point: Point = (0.0, 0.0)
    interval_s: float = Field(default=5.0, ge=0, le=3600)
    heading_deg: float = 90.0


class Bursts(Model):
    """Bursty loss: each directed link a two-state (Gilbert-Elliott) chain, good or bad."""

    mean_burst_frames: float = Field(
        ge=1, le=1e6, description="mean run of consecutive frames sent in the bad state"
    )
    bad_share: float = Field(ge=0, lt=1, description="long-run share of frames sent in the bad state")
    bad_loss: float = Field(default=1.0, ge=0, le=1, description="loss in the bad state")

    @model_validator(mode="after")
    def _chain_exists(self) -> Bursts:
        fault_config.Bursts(self.mean_burst_frames, self.bad_share, self.bad_loss)  # ValueError: why not
        return self


class Link(Model):
    """Extra loss on one link: both ways (`between`) or one way (`from` -> `to`)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, populate_by_name=True)
    between: tuple[BusId, BusId] | None = None
    from_: BusId | None = Field(default=None, alias="from")
    to: BusId | None = None
    loss: float = Field(ge=0, le=1)

    @model_validator(mode="after")
    def _one_way_or_both(self) -> Link:
        one_way = self.from_ is not None or self.to is not None
        if (self.between is not None) == one_way or (one_way and (self.from_ is None or self.to is None)):
            raise ValueError("give between: [a, b], or from: a and to: b")
        a, b = self.between or (self.from_, self.to)
        if a == b:
            raise ValueError(f"a link joins two different ids, got {a} twice")
        return self

    def directions(self) -> list[tuple[int, int]]:
        if self.between is not None:
            a, b = self.between
            return [(a, b), (b, a)]
        assert self.from_ is not None and self.to is not None
        return [(self.from_, self.to)]


class Partition(Model):
    """These ids cut off from all the others from start_s to end_s (swarm seconds; open-ended
    by default). In a scenario they count from the run's start, in a faults command from its sending."""

    ids: list[BusId] = Field(min_length=1)
    start_s: float = Field(default=0.0, ge=0, le=MAX_TIME_S)
    end_s: float | None = Field(default=None, ge=0, le=MAX_TIME_S, description="heals here; null: never")

    @model_validator(mode="after")
    def _ends_after_start(self) -> Partition:
        if self.end_s is not None and self.end_s <= self.start_s:
            raise ValueError(f"end_s {self.end_s:g} must be after start_s {self.start_s:g}")
        return self


class Network(Model):
    """The swarm bus: topology and what goes wrong on it (see docs/scenario.md)."""

    topology: Literal["full", "range", "random"] = "full"
    loss: float = Field(default=0.0, ge=0, le=1, description="chance any frame is lost on a link")
    delay_ms: float = Field(default=0.0, ge=0, le=MAX_DELAY_MS)
    jitter_ms: float = Field(
        default=0.0,
        ge=0,
        le=MAX_DELAY_MS,
        description="extra delay, uniform in [0, jitter_ms]: frames reorder",
    )
    loss_by_round: list[Annotated[float, Field(ge=0, le=1)]] = Field(
        default_factory=list, description="loss of a frame of consensus round k instead of `loss`"
    )
    range_m: float | None = Field(default=None, gt=0, le=1e6, description="link range for topology 'range'")
    bursts: Bursts | None = None
    duplicate: float = Field(default=0.0, ge=0, le=1, description="chance a frame arrives twice")
    links: list[Link] = Field(default_factory=list, description="extra loss on given links")
    partitions: list[Partition] = Field(default_factory=list)
    dead_reckoning: bool = Field(default=False, description="fill lost messages with propagated last states")

    @model_validator(mode="after")
    def _range_given(self) -> Network:
        if self.topology == "range" and self.range_m is None and "topology" in self.model_fields_set:
            raise ValueError("topology 'range' needs range_m")
        directions = [d for link in self.links for d in link.directions()]
        if len(set(directions)) != len(directions):
            raise ValueError("a link direction is given twice in links")
        return self

    def faulty(self) -> bool:
        """Whether any channel fault is set (a perfect network needs no faults command)."""
        return self.fault_config() != fault_config.FaultConfig()

    def channel(self) -> Faults:
        """The channel part (everything but the agents' dead_reckoning) as a faults command."""
        return Faults.model_validate(self.model_dump(exclude={"dead_reckoning"}, by_alias=True))

    def fault_config(
        self, base: fault_config.FaultConfig | None = None, since_s: float = 0.0
    ) -> fault_config.FaultConfig:
        """The bus fault model's config; with `base`, only the fields given here change (a faults
        command). Partition windows count from `since_s`. "random" topology flies as "full"."""
        given = self.model_fields_set if base is not None else set(type(self).model_fields)
        changes: dict[str, Any] = {}
        for name, value in (
            ("loss", self.loss),
            ("duplicate", self.duplicate),
            ("loss_by_round", tuple(self.loss_by_round)),
            ("delay_s", self.delay_ms / 1000.0),
            ("jitter_s", self.jitter_ms / 1000.0),
        ):
            if {"delay_s": "delay_ms", "jitter_s": "jitter_ms"}.get(name, name) in given:
                changes[name] = value
        if "links" in given:
            changes["link_loss"] = {d: link.loss for link in self.links for d in link.directions()}
        if "partitions" in given:
            changes["partitions"] = tuple(
                fault_config.Partition(
                    frozenset(p.ids), since_s + p.start_s, math.inf if p.end_s is None else since_s + p.end_s
                )
                for p in self.partitions
            )
        if "bursts" in given:
            b = self.bursts
            changes["bursts"] = (
                None if b is None else fault_config.Bursts(b.mean_burst_frames, b.bad_share, b.bad_loss)
            )
        if "topology" in given and self.topology != "range":
            changes["range_m"] = None  # full connectivity whatever range_m says
        elif "range_m" in given:  # (a range topology is never given without its range)
            changes["range_m"] = self.range_m
        return replace(base or fault_config.FaultConfig(), **changes)


class Assemble(Model):
    """Gather the launched aircraft into a formation at a point."""

    command: Literal["assemble"] = "assemble"
    point: Point
    formation: Formation

    @property
    def final_formation(self) -> Formation:
        return self.formation


class Switch(Model):
    """Change to another formation from the current one."""

    command: Literal["switch"] = "switch"
    formation: Formation

    @property
    def final_formation(self) -> Formation:
        return self.formation


class Avoid(Model):
    """Cross an area with obstacles in sub-formations, then reform."""

    command: Literal["avoid"] = "avoid"
    area: Area
    obstacles: list[Obstacle] = Field(default_factory=list)
    reform: Formation

    @property
    def final_formation(self) -> Formation:
        return self.reform


class Drop(Model):
    """Aircraft lost (ids, 1-based) at a scenario time; the rest re-plan the last formation."""

    command: Literal["drop"] = "drop"
    aircraft: list[AircraftId] = Field(min_length=1)
    at_s: float = Field(default=0.0, ge=0, le=MAX_TIME_S)
    formation: Formation | None = Field(default=None, description="reform into this; default: last formation")

    @property
    def final_formation(self) -> Formation | None:
        return self.formation


class Faults(Network):
    """Change the bus's fault injection; only the fields given change (the rest stay as they are)."""

    command: Literal["faults"] = "faults"

    @property
    def final_formation(self) -> None:
        return None

    def changes(self) -> dict[str, Any]:
        """The fields the sender set (what the command body carries)."""
        return self.model_dump(mode="json", exclude_unset=True, exclude={"command"}, by_alias=True)


class Rtl(Model):
    """Every member returns to its launch point and circles it on its own altitude layer
    (`vehicle.control.HOLD_ON_LAYER_COMMAND`); it preempts whatever runs. Done when every member
    circles home."""

    command: Literal["rtl"] = "rtl"

    @property
    def final_formation(self) -> None:
        return None


class Hold(Model):
    """Every member circles where it is on its own altitude layer; it preempts whatever runs.
    Done when every member circles."""

    command: Literal["hold"] = "hold"

    @property
    def final_formation(self) -> None:
        return None


SafetyCommand = Rtl | Hold  # always preempt: the swarm stops what it flies
TimelineEntry = Annotated[Assemble | Switch | Avoid | Drop | Rtl | Hold, Field(discriminator="command")]
CommandSpec = Assemble | Switch | Avoid | Drop | Faults | Rtl | Hold
_SPEC = TypeAdapter[CommandSpec](Annotated[CommandSpec, Field(discriminator="command")])


FENCE_ACTIONS = {"report": 0, "rtl": 1}  # ArduPlane FENCE_ACTION values: 0 report only, 1 RTL


class FenceCircle(Model):
    """A circular inclusion zone."""

    center: Point
    radius_m: Length


class Geofence(Model):
    """Where the swarm may fly: inside a polygon or a circle (local plane), between two
    altitudes above home. Planned routes must stay `margin_m` inside it; every vehicle
    enforces it (ArduPlane FENCE_* semantics, docs/autopilot.md)."""

    polygon: list[Point] | None = Field(
        default=None, description="inclusion polygon [[x, y], ...], >= 3 vertices, simple"
    )
    circle: FenceCircle | None = None
    min_alt_m: float = Field(default=0.0, ge=0, le=5000, description="floor above home, m (0: none)")
    max_alt_m: float = Field(default=1000.0, ge=10, le=10000, description="ceiling above home, m")
    margin_m: float = Field(default=0.0, ge=0, le=1000, description="planned routes keep this far inside, m")
    action: Literal["report", "rtl"] = Field(default="rtl", description="breach action (FENCE_ACTION)")

    @field_validator("polygon")
    @classmethod
    def _simple(cls, polygon: list[Point] | None) -> list[Point] | None:
        if polygon is not None:
            from companion.planning.fence import polygon_problem  # shapely, imported when used

            problem = polygon_problem(polygon)
            if problem:
                raise ValueError(problem)
        return polygon

    @model_validator(mode="after")
    def _one_zone(self) -> Geofence:
        if (self.polygon is None) == (self.circle is None):
            raise ValueError("give exactly one of polygon or circle")
        if self.min_alt_m >= self.max_alt_m:
            raise ValueError(f"min_alt_m {self.min_alt_m:g} must be below max_alt_m {self.max_alt_m:g}")
        return self

    @property
    def action_value(self) -> int:
        """The FENCE_ACTION number of `action`."""
        return FENCE_ACTIONS[self.action]


class LaunchOrder(Launch):
    """The launch of an assembly: the scenario's launch and the aircraft ids in launch order."""

    order: list[AircraftId] = Field(min_length=1)
    climb_m: float | None = Field(
        default=None,
        ge=0,
        description="the formation altitude above the catapult: the climb-out the layers are planned "
        "with (none: planned as if launched at the formation altitude)",
    )


class Setup(Model):
    """What every member plans a command with besides the command: the scenario's kinematics,
    the separation to keep (two aircraft are separated `safe_distance_m` apart horizontally or
    `vertical_separation_m` vertically; a message without the latter decodes with 30 m), and
    (assembly) the launch."""

    speed_mps: float = Field(default=30.0, gt=0)
    turn_radius_m: float = Field(default=300.0, gt=0)
    max_turn_deg: float = Field(default=90.0, gt=0, le=120)
    safe_distance_m: float = Field(default=50.0, ge=0)
    vertical_separation_m: float = Field(default=30.0, ge=0)
    launch: LaunchOrder | None = None
    geofence: Geofence | None = None
    altitude_m: float | None = Field(
        default=None, gt=0, description="formation altitude above home (carried with a geofence)"
    )

    def to_body(self) -> dict[str, Any]:
        """The setup as the bus carries it; a setup without a geofence leaves its fields out, so
        runs without one send the very bytes they always did."""
        unset = {"geofence", "altitude_m"} if self.geofence is None else set()
        return self.model_dump(mode="json", exclude=unset)


@dataclass(frozen=True, slots=True)
class Order:
    """One command as the bus carries it, decoded: who it is for, when it was issued, how to plan it."""

    command_id: int
    spec: CommandSpec
    issued_s: float
    members: tuple[int, ...]
    setup: Setup | None = None

    @property
    def kind(self) -> str:
        return self.spec.command

    def to_message(self) -> Command:
        partial = isinstance(self.spec, Faults)  # only the fault settings given change
        body = self.spec.model_dump(mode="json", exclude={"command"}, exclude_unset=partial, by_alias=True)
        setup = {} if self.setup is None else self.setup.to_body()
        return Command(self.command_id, self.kind, body, self.issued_s, list(self.members), setup)

    def to_body(self) -> dict[str, Any]:
        """The order as a JSON-like dict (carried in plan messages, so a member that missed the
        command frame can still join); `from_body` reads it back."""
        message = self.to_message()
        return {
            "id": message.command_id,
            "kind": message.kind,
            "body": message.body,
            "issued_s": message.issued_s,
            "members": message.members,
            "setup": message.setup,
        }

    @staticmethod
    def from_body(body: Any) -> Order:
        """Inverse of `to_body`; CommandError naming what is wrong."""
        try:
            fields = (body[k] for k in ("id", "kind", "body", "issued_s", "members", "setup"))
            return order_of(Command(*fields))
        except (KeyError, TypeError, ValueError) as exc:
            raise CommandError(f"bad order: {exc}") from None


def spec_of(kind: str, body: Any) -> CommandSpec:
    """The typed command of a kind and its body (the body has no `command` key); CommandError."""
    if kind not in BUS_KINDS:
        raise CommandError(f"unknown command kind {kind!r}; expected one of {sorted(BUS_KINDS)}")
    if not isinstance(body, dict):
        raise CommandError(f"{kind}: the body must be a mapping")
    try:
        return _SPEC.validate_python({**body, "command": kind})
    except ValidationError as exc:
        raise CommandError(f"{kind}: {describe(exc)}") from None


def order_of(message: Command) -> Order:
    """Decode a bus Command once, at the companion's boundary; CommandError naming the field."""
    spec = spec_of(message.kind, message.body)
    try:
        setup = Setup.model_validate(message.setup) if message.setup else None
    except ValidationError as exc:
        raise CommandError(f"{message.kind}: setup: {describe(exc)}") from None
    return Order(message.command_id, spec, message.issued_s, tuple(message.members), setup)


def describe(err: ValidationError) -> str:
    """One line from a pydantic error: the dotted field path and the first message."""
    first = err.errors()[0]
    loc = ".".join(str(p) for p in first["loc"] if not str(p).startswith(("function-", "tagged-union")))
    msg = first["msg"].removeprefix("Value error, ")
    more = err.error_count() - 1
    tail = f" (and {more} more error{'s' if more > 1 else ''})" if more > 0 else ""
    return f"{loc}: {msg}{tail}" if loc else f"{msg}{tail}"
