"""The companion agent's settings and the status record it reports."""

from __future__ import annotations

from dataclasses import dataclass, field

from companion.flight import FlightTuning
from companion.net.schedule import Schedule
from companion.planning.types import Kinematics


@dataclass(frozen=True, slots=True)
class AgentConfig:
    """One companion's settings; times in seconds on the swarm clock.

    `kin` is what it plans with when a command carries no setup (a command from a ground
    station that started no scenario); a command's setup wins, so the preview and the flight
    plan alike."""

    aircraft_id: int
    origin_lat_deg: float
    origin_lon_deg: float
    kin: Kinematics = field(default_factory=Kinematics)
    altitude_m: float = 300.0
    schedule: Schedule = field(default_factory=Schedule)
    control_period_s: float = 0.5
    tuning: FlightTuning = field(default_factory=FlightTuning)


@dataclass(slots=True)
class Status:
    """What this companion reports about the command it is executing."""

    command_id: int = 0
    status: str = ""
    comm_rounds: int = 0
    metrics: dict[str, float] = field(default_factory=dict)
    detail: str = ""
    planned_arrival_s: float | None = None  # when this aircraft's plan arrives (swarm time)
    plan_complete: bool = False  # planned from every member's pose
    route: list[tuple[float, float]] = field(default_factory=list)  # the planned route's waypoints
    slot: tuple[float, float] | None = None  # where that route ends
