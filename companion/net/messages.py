"""Typed swarm-bus messages: what aircraft, companions and the ground station say to each other.

Every message is a frozen dataclass. On the wire its fields travel as a msgpack array in
declaration order (no field names), so the field order of each class IS the wire layout of
the protocol version (`wire.VERSION`): append new fields only with a version bump (see `wire.VERSION`).

Sender ids: the ground station is 255 (the MAVLink GCS system id), aircraft companions are
their aircraft id 1..MAX_AIRCRAFT_ID (vehicle/ports.py). Messages that speak for one aircraft
carry `aircraft_id`, and the receiver checks it against the authenticated sender id, so no one
can speak for another.

Bodies (`Command.body`, `Plan.body`) are JSON-like: dicts with str keys, lists, str, int,
float, bool, None. Tuples come back as lists.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

from companion.net.kinds import BUS_KINDS, ProgressStatus
from vehicle.control import Control
from vehicle.ports import MAX_AIRCRAFT_ID

GCS_ID = 255
MIN_AIRCRAFT_ID = 1

COMMAND_KINDS: frozenset[str] = frozenset(BUS_KINDS)
PROGRESS_STATUSES: frozenset[str] = frozenset(ProgressStatus)

MAX_TEXT_CHARS = 256
MAX_COUNTED_REASONS = 64  # error reasons one Progress may carry
MAX_ROUTE_POINTS = 64  # waypoints one Progress may carry (a planned route has a handful)
MAX_ROUTE_COORD_M = 200_000.0  # |x|, |y| of a reported waypoint: planned within 50 km of points within 100 km


class MessageError(ValueError):
    """A message whose fields do not fit its type (bad type, range, NaN, unknown kind)."""


@dataclass(frozen=True, slots=True)
class Beacon:
    """One aircraft's state, broadcast every beacon period, with the peers it heard itself lately
    (`heard`), so a peer is given up only when nobody has heard it (see companion/liveness.py),
    and who controls it (`control`, a `vehicle.control.Control` value, as its vehicle says): the
    swarm plans only with aircraft under swarm control."""

    KIND: ClassVar[int] = 1
    aircraft_id: int
    time_s: float  # when the state was sampled, on the sender's clock
    x_m: float  # east of the scenario origin
    y_m: float  # north of the scenario origin
    alt_m: float
    vx_mps: float  # east velocity
    vy_mps: float  # north velocity
    heading_deg: float  # compass: 0 = north, 90 = east
    plan_id: int  # the plan the aircraft is flying, 0 for none
    round: int  # communication event k within the current command (0 first); loss_by_round reads it
    heard: list[tuple[int, float]] = field(default_factory=list)  # (peer, s since heard directly)
    control: int = Control.SWARM.value  # 0 swarm, 1 console, 2 failsafe

    def __post_init__(self) -> None:
        _validate(self)


@dataclass(frozen=True, slots=True)
class Command:
    """A ground-station command: a scenario timeline entry without its `command` key.

    `kind` is one of COMMAND_KINDS; `body` is e.g. {"formation": {...}} or {"aircraft": [3, 7]}
    (`companion.net.commands` decodes it). `issued_s` is when the ground station first sent
    it (retransmitted copies carry the same value, so every member derives the same round
    schedule); `members` the aircraft it is for; `setup` what they plan it with.
    """

    KIND: ClassVar[int] = 2
    command_id: int
    kind: str
    body: dict[str, Any] = field(default_factory=dict)
    issued_s: float = 0.0
    members: list[int] = field(default_factory=list)
    setup: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _validate(self)
        if self.kind not in COMMAND_KINDS:
            raise MessageError(f"unknown command kind {self.kind!r}; expected one of {sorted(COMMAND_KINDS)}")


@dataclass(frozen=True, slots=True)
class Plan:
    """A plan announcement by one companion for a command (e.g. common route length, slots)."""

    KIND: ClassVar[int] = 3
    aircraft_id: int
    command_id: int
    plan_id: int
    round: int
    body: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _validate(self)


@dataclass(frozen=True, slots=True)
class Ack:
    """Acknowledges a command (plan_id 0) or a plan; ok=False carries the refusal in `detail`."""

    KIND: ClassVar[int] = 4
    aircraft_id: int
    command_id: int
    plan_id: int = 0
    ok: bool = True
    detail: str = ""

    def __post_init__(self) -> None:
        _validate(self)


@dataclass(frozen=True, slots=True)
class Progress:
    """Progress of a command as one aircraft sees it; `status` (a `ProgressStatus`) ends in
    "done" or "failed" (`detail` then says why).

    What the ground station decides on travels in typed fields: `planned_arrival_s` (swarm
    time this aircraft's plan arrives; None before it has one), `plan_complete` (planned from
    every member's pose) and `errors` (cases the companion could not handle, by reason).
    `metrics` holds only figures to show, with units in the name: planning_ms, arrival_s,
    slot_error_m, plan_repairs, ...

    What the map draws: `route`, the waypoints (local x east, y north, m) of the route this
    aircraft flies for the plan (flown with tangent arcs of its turn radius), and `slot`,
    where that route ends (its place in the formation at the planned arrival); empty and
    None without a planned route (hold and rtl circle, they have none).
    """

    KIND: ClassVar[int] = 5
    aircraft_id: int
    command_id: int
    status: str
    comm_rounds: int = 0
    metrics: dict[str, float] = field(default_factory=dict)
    detail: str = ""  # why, when failed
    planned_arrival_s: float | None = None
    plan_complete: bool = False
    errors: dict[str, int] = field(default_factory=dict)
    route: list[tuple[float, float]] = field(default_factory=list)
    slot: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        _validate(self)
        if self.status not in PROGRESS_STATUSES:
            raise MessageError(f"unknown status {self.status!r}; expected one of {sorted(PROGRESS_STATUSES)}")


Message = Beacon | Command | Plan | Ack | Progress
MESSAGE_TYPES: dict[int, type[Message]] = {cls.KIND: cls for cls in (Beacon, Command, Plan, Ack, Progress)}
NO_ROUND = 0xFFFFFFFF  # header value for messages without a round


def message_round(message: Message) -> int | None:
    """The communication round a message belongs to, if its type has one (fault injection uses it)."""
    return getattr(message, "round", None)


def to_fields(message: Message) -> list[Any]:
    """The message's field values in wire order."""
    return [getattr(message, name) for name, _ in _SPECS[type(message)]]


def from_fields(kind: int, values: object) -> Message:
    """Build a message of `kind` from its wire-order field values; MessageError if they do not fit."""
    cls = MESSAGE_TYPES.get(kind)
    if cls is None:
        raise MessageError(f"unknown message kind {kind}")
    arity = len(_SPECS[cls])
    if not isinstance(values, list) or len(values) != arity:
        raise MessageError(f"{cls.__name__} needs a list of {arity} fields")
    return cls(*values)


def _fit_number(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise MessageError(f"{name} must be a number, got {type(value).__name__}")


def _fit_uint(name: str, value: Any, low: int = 0, high: int = NO_ROUND - 1) -> int:
    if type(value) is not int:
        _fit_number(name, value)
        if not isinstance(value, numbers.Integral):
            raise MessageError(f"{name} must be an int, got {value!r}")
        value = int(value)
    if not low <= value <= high:
        raise MessageError(f"{name} {value} outside {low}..{high}")
    return value


def _fit_aircraft_id(name: str, value: Any) -> int:
    return _fit_uint(name, value, MIN_AIRCRAFT_ID, MAX_AIRCRAFT_ID)


def _fit_control(name: str, value: Any) -> int:
    return _fit_uint(name, value, min(Control), max(Control))


def _fit_float(name: str, value: Any) -> float:
    if type(value) is not float:
        _fit_number(name, value)
        value = float(value)
    if not math.isfinite(value):
        raise MessageError(f"{name} must be finite, got {value!r}")
    return value


def _fit_bool(name: str, value: Any) -> bool:
    if type(value) is not bool:
        raise MessageError(f"{name} must be a bool")
    return value


def _fit_str(name: str, value: Any) -> str:
    if type(value) is not str and isinstance(value, str):
        value = str(value)  # an enum member (a StrEnum): its plain name
    if type(value) is not str or len(value) > MAX_TEXT_CHARS:
        raise MessageError(f"{name} must be a str of at most {MAX_TEXT_CHARS} chars")
    return value


def _fit_body(name: str, value: Any) -> dict[str, Any]:
    if not isinstance(value, Mapping) or not all(type(k) is str for k in value):
        raise MessageError(f"{name} must be a dict with str keys")
    return value  # type: ignore[return-value]


def _fit_ids(name: str, value: Any) -> list[int]:
    if not isinstance(value, list | tuple):
        raise MessageError(f"{name} must be a list of aircraft ids")
    return [_fit_aircraft_id(f"{name}[{k}]", v) for k, v in enumerate(value)]


def _fit_heard(name: str, value: Any) -> list[tuple[int, float]]:
    if not isinstance(value, list | tuple):
        raise MessageError(f"{name} must be a list of (aircraft id, age) pairs")
    if all(  # the common case, inlined: every beacon lists up to every peer
        (type(pair) is tuple or type(pair) is list)
        and len(pair) == 2
        and type(pair[0]) is int
        and MIN_AIRCRAFT_ID <= pair[0] <= MAX_AIRCRAFT_ID
        and type(pair[1]) is float
        and 0.0 <= pair[1] < math.inf
        for pair in value
    ):
        return list(map(tuple, value))
    pairs = []
    for k, pair in enumerate(value):
        if not isinstance(pair, list | tuple) or len(pair) != 2:
            raise MessageError(f"{name}[{k}] must be an (aircraft id, age) pair")
        age = _fit_float(f"{name}[{k}] age", pair[1])
        if age < 0:
            raise MessageError(f"{name}[{k}] age {age} is negative")
        pairs.append((_fit_aircraft_id(f"{name}[{k}] id", pair[0]), age))
    return pairs


def _fit_metrics(name: str, value: Any) -> dict[str, float]:
    return {k: _fit_float(f"{name}[{k!r}]", v) for k, v in _fit_body(name, value).items()}


def _fit_counts(name: str, value: Any) -> dict[str, int]:
    body = _fit_body(name, value)
    if len(body) > MAX_COUNTED_REASONS:
        raise MessageError(f"{name} has {len(body)} entries, at most {MAX_COUNTED_REASONS}")
    return {_fit_str(f"{name} key", k): _fit_uint(f"{name}[{k!r}]", v) for k, v in body.items()}


def _fit_optional_float(name: str, value: Any) -> float | None:
    return None if value is None else _fit_float(name, value)


def _fit_point(name: str, value: Any) -> tuple[float, float]:
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise MessageError(f"{name} must be an (x, y) pair")
    x, y = _fit_float(f"{name} x", value[0]), _fit_float(f"{name} y", value[1])
    if max(abs(x), abs(y)) > MAX_ROUTE_COORD_M:
        raise MessageError(f"{name} ({x}, {y}) is more than {MAX_ROUTE_COORD_M:.0f} m out")
    return x, y


def _fit_optional_point(name: str, value: Any) -> tuple[float, float] | None:
    return None if value is None else _fit_point(name, value)


def _fit_points(name: str, value: Any) -> list[tuple[float, float]]:
    if not isinstance(value, list | tuple) or len(value) > MAX_ROUTE_POINTS:
        raise MessageError(f"{name} must be a list of at most {MAX_ROUTE_POINTS} (x, y) pairs")
    return [_fit_point(f"{name}[{k}]", point) for k, point in enumerate(value)]


_FITTERS: dict[str, Callable[[str, Any], Any]] = {
    "int": _fit_uint,
    "float": _fit_float,
    "bool": _fit_bool,
    "str": _fit_str,
    "dict[str, Any]": _fit_body,
    "dict[str, float]": _fit_metrics,
    "dict[str, int]": _fit_counts,
    "float | None": _fit_optional_float,
    "list[int]": _fit_ids,
    "list[tuple[int, float]]": _fit_heard,
    "list[tuple[float, float]]": _fit_points,
    "tuple[float, float] | None": _fit_optional_point,
}


def _validate(message: Message) -> None:
    """Check every field, turning numpy and int numbers into the declared Python types."""
    for name, fit in _SPECS[type(message)]:
        value = getattr(message, name)
        if fit is _fit_float and type(value) is float and value - value == 0.0:
            continue  # the common case, inlined: a finite Python float (inf - inf and NaN are NaN)
        fitted = fit(name, value)
        if fitted is not value:
            object.__setattr__(message, name, fitted)


# Fields whose name says more than their type: an int with its own range.
_FITTERS_BY_NAME: dict[str, Callable[[str, Any], Any]] = {
    "aircraft_id": _fit_aircraft_id,
    "control": _fit_control,
}

_SPECS: dict[type, tuple[tuple[str, Callable[[str, Any], Any]], ...]] = {
    cls: tuple(
        (f.name, _FITTERS_BY_NAME.get(f.name) or _FITTERS[str(f.type)]) for f in dataclasses.fields(cls)
    )
    for cls in MESSAGE_TYPES.values()
}
