"""Typed commands: what the ground station asks of the swarm, decoded once.

One set of pydantic models is the schema of a scenario's timeline entries, of the REST
command bodies and of the bus `Command` body, so nothing downstream re-parses a dict or
restates a default. A command on the bus is an `Order`: the command itself (`spec`), the
members it is for, when it was issued (every member derives its round schedule from that,
whichever copy of a retransmitted frame it heard) and the `Setup` every member plans it
with (kinematics, safety distance, launch), so `swarm plan` and the companions plan alike.

Kinds: assemble, switch, avoid, drop, faults. The REST route `/api/commands/formation` posts
a `switch`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, model_validator

from companion.net.messages import Command

Point = tuple[float, float]
Shape = Literal["v", "inverted_v", "line_abreast", "column", "echelon_left", "echelon_right", "custom"]
CommandState = Literal["queued", "sent", "planning", "executing", "done", "failed", "superseded", "cancelled"]
TERMINAL_STATES: frozenset[str] = frozenset({"done", "failed", "superseded", "cancelled"})


class CommandError(ValueError):
    """A command that cannot be used as it came; the message is one line naming the field."""


class Model(BaseModel):
    """Frozen, and unknown fields are errors: a typo is never silently ignored."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class Formation(Model):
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


class Area(Model):
    """The rectangular obstacle-avoidance area (centre, length along x, width along y)."""

    center: Point
    length_m: float = Field(gt=0)
    width_m: float = Field(gt=0)


class Obstacle(Model):
    """A circular obstacle."""

    center: Point
    radius_m: float = Field(gt=0)


class Launch(Model):
    """Aircraft launched one by one from a point, interval_s apart, all on one heading."""

    point: Point = (0.0, 0.0)
    interval_s: float = Field(default=5.0, ge=0)
    heading_deg: float = 90.0


class Network(Model):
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
    aircraft: list[Annotated[int, Field(ge=1, le=254)]] = Field(min_length=1)
    at_s: float = Field(default=0.0, ge=0)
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
        """The fields the sender set, as a bus fault spec (`FaultConfig.from_dict` keys)."""
        return self.model_dump(mode="json", exclude_unset=True, exclude={"command"})


TimelineEntry = Annotated[Assemble | Switch | Avoid | Drop, Field(discriminator="command")]
CommandSpec = Assemble | Switch | Avoid | Drop | Faults
_SPEC = TypeAdapter[CommandSpec](Annotated[CommandSpec, Field(discriminator="command")])
KINDS = ("assemble", "switch", "avoid", "drop", "faults")


class LaunchOrder(Launch):
    """The launch of an assembly: the scenario's launch and the aircraft ids in launch order."""

    order: list[Annotated[int, Field(ge=1, le=254)]] = Field(min_length=1)


class Setup(Model):
    """What every member plans a command with besides the command: the scenario's kinematics,
    the separation to keep, and (assembly) the launch."""

    speed_mps: float = Field(default=30.0, gt=0)
    turn_radius_m: float = Field(default=300.0, gt=0)
    max_turn_deg: float = Field(default=90.0, gt=0, le=120)
    safe_distance_m: float = Field(default=50.0, ge=0)
    launch: LaunchOrder | None = None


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
        body = self.spec.model_dump(mode="json", exclude={"command"}, exclude_unset=partial)
        setup = {} if self.setup is None else self.setup.model_dump(mode="json")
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
    if kind not in KINDS:
        raise CommandError(f"unknown command kind {kind!r}; expected one of {list(KINDS)}")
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
