"""Data the autopilot core passes around: measured input, demands, loiter state, tuning.

`Tuning` is the parameter store resolved to plain attributes once per parameter change, so
the 10 Hz outer loop reads no parameter by name.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from vehicle.autopilot.tecs import TecsConfig
from vehicle.params import Params

_DEG = math.pi / 180.0


@dataclass(slots=True)
class NavInput:
    """Measured state for one outer-loop step (local plane, metres above home)."""

    x_m: float = 0.0
    y_m: float = 0.0
    alt_rel_m: float = 0.0
    ve_mps: float = 0.0
    vn_mps: float = 0.0
    climb_mps: float = 0.0
    airspeed_mps: float = 0.0


@dataclass(slots=True)
class Demands:
    """What the inner loops should do until the next outer step."""

    attitude_hold: bool = True
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    throttle: float = 0.0


@dataclass(slots=True)
class Loiter:
    """A circle being flown, with the bookkeeping LOITER_TURNS / LOITER_TIME need."""

    cx_m: float
    cy_m: float
    radius_m: float
    clockwise: bool
    alt_rel_m: float
    turns_rad: float = 0.0  # angle flown on the circle since reaching it
    time_s: float = 0.0
    on_circle: bool = False
    last_angle: float | None = None


@dataclass(slots=True)
class Tuning:
    """Parameters the outer loop uses every step, as attributes (refreshed on change)."""

    version: int = -1
    l1_period_s: float = 17.0
    l1_damping: float = 0.75
    wp_radius_m: float = 30.0
    roll_limit_rad: float = 30.0 * _DEG
    tecs: TecsConfig = field(default_factory=TecsConfig)

    def refresh(self, p: Params) -> Tuning:
        """Re-read the store if it changed since the last call; returns self."""
        if p.version == self.version:
            return self
        self.version = p.version
        self.l1_period_s = p.get("NAVL1_PERIOD")
        self.l1_damping = p.get("NAVL1_DAMPING")
        self.wp_radius_m = p.get("WP_RADIUS")
        self.roll_limit_rad = p.get("ROLL_LIMIT_DEG") * _DEG
        self.tecs = TecsConfig(
            time_const_s=p.get("TECS_TIME_CONST"),
            climb_max_mps=p.get("TECS_CLMB_MAX"),
            sink_max_mps=p.get("TECS_SINK_MAX"),
            thr_damp=p.get("TECS_THR_DAMP"),
            pitch_damp=p.get("TECS_PTCH_DAMP"),
            integ_gain=p.get("TECS_INTEG_GAIN"),
            pitch_min_rad=p.get("PTCH_LIM_MIN_DEG") * _DEG,
            pitch_max_rad=p.get("PTCH_LIM_MAX_DEG") * _DEG,
            thr_min=p.get("THR_MIN"),
            thr_max=p.get("THR_MAX"),
            airspeed_min_mps=p.get("AIRSPEED_MIN"),
        )
        return self
