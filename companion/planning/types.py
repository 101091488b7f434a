"""Value types shared by every planning module.

Frames: local plane, x = east, y = north, metres from the scenario origin. Headings are
compass degrees (0 = north, 90 = east), so a unit vector along heading h is
(sin h, cos h). Speeds m/s, times s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Pose:
    """A UAV's planar position and compass heading, and its altitude above the formation
    altitude (where a re-plan finds it: the altitude layers must start from there)."""

    x_m: float
    y_m: float
    heading_deg: float
    alt_offset_m: float = 0.0  # m above the formation altitude

    @property
    def xy(self) -> FloatArray:
        return np.array([self.x_m, self.y_m])

    @property
    def direction(self) -> FloatArray:
        h = math.radians(self.heading_deg)
        return np.array([math.sin(h), math.cos(h)])


@dataclass(frozen=True, slots=True)
class Kinematics:
    """The fixed-wing constraints of the paper: constant speed, turn radius, max turn angle."""

    speed_mps: float = 30.0
    turn_radius_m: float = 300.0
    max_turn_deg: float = 90.0

    @property
    def min_leg_m(self) -> float:
        """d_s = 2 R tan(beta_max / 2): shortest straight leg between two turns (eq. 9)."""
        return 2.0 * self.turn_radius_m * math.tan(math.radians(self.max_turn_deg) / 2.0)


@dataclass(frozen=True, slots=True)
class Route:
    """A waypoint route; waypoints[0] is the start, flown with tangent arcs of radius R.

    `length_m` is the flown length including the arcs, so length / speed is the arrival time.
    """

    waypoints: FloatArray  # shape (k, 2)
    length_m: float
    meta: dict[str, object] = field(default_factory=dict)
