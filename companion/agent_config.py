"""The companion agent's settings and the small records it keeps (peers, reported status)."""

from __future__ import annotations

from dataclasses import dataclass, field

from companion.flight import FlightTuning
from companion.net.messages import Beacon
from companion.planning.types import Kinematics, Pose


@dataclass(frozen=True, slots=True)
class AgentConfig:
    """One companion's settings; times in seconds on the swarm clock."""

    aircraft_id: int
    origin_lat_deg: float
    origin_lon_deg: float
    kin: Kinematics = field(default_factory=Kinematics)
    altitude_m: float = 300.0
    beacon_period_s: float = 1.0
    peer_timeout_s: float = 3.0
    vehicle_timeout_s: float = 3.0  # own telemetry older than this: the vehicle is lost
    command_lead_s: float = 0.5
    round_period_s: float = 1.0
    collect_s: float = 0.8
    plan_lead_s: float = 4.0
    max_rounds: int = 6
    agree_tol_m: float = 0.5
    dead_reckoning: bool = True
    control_period_s: float = 0.5
    settle_s: float = 10.0
    tuning: FlightTuning = field(default_factory=FlightTuning)


@dataclass(slots=True)
class Peer:
    beacon: Beacon
    heard_s: float

    def pose_at(self, t_s: float, dead_reckoning: bool) -> Pose:
        b = self.beacon
        dt = (t_s - b.time_s) if dead_reckoning else 0.0
        return Pose(b.x_m + b.vx_mps * dt, b.y_m + b.vy_mps * dt, b.heading_deg)


@dataclass(slots=True)
class Status:
    """What this companion reports about the command it is executing."""

    command_id: int = 0
    status: str = ""
    comm_rounds: int = 0
    metrics: dict[str, float] = field(default_factory=dict)
