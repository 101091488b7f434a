"""Mission legs flown as straight lines joined by tangent arcs of the turn radius R.

The formation planner assumes every corner is flown as the tangent arc of radius R at
constant speed, so the autopilot flies exactly that: a leg from A to waypoint W (next
waypoint N) is the second half of the previous corner's arc, the straight line from the
previous tangent point to T1 = W - d*u1 (d = R tan(turn/2)), and the first half of W's arc up
to the bisector of the corner, where the waypoint counts as reached. Phases switch a little
early (`LEAD_S` of groundspeed) so the bank has rolled in when the arc (or line) begins.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from vehicle.autopilot import lateral

# Phase switches happen this long before the geometric tangent point: about the time the
# roll loop needs to reach the arc's bank (measured in benchmarks/flight_quality.py).
LEAD_S = 0.5
_MIN_TURN_RAD = math.radians(2.0)
_TWO_PI = 2.0 * math.pi


@dataclass(slots=True, frozen=True)
class Corner:
    """The tangent arc at waypoint W between the legs into and out of it."""

    wx_m: float
    wy_m: float
    t1x_m: float
    t1y_m: float
    t2x_m: float
    t2y_m: float
    cx_m: float
    cy_m: float
    radius_m: float
    clockwise: bool
    sweep_rad: float
    start_angle_rad: float  # math angle (ccw from east) of T1 about the centre
    tangent_m: float  # distance from W to T1 (and to T2)

    def progress_rad(self, x_m: float, y_m: float) -> float:
        """Angle flown around the arc from T1 (0) toward T2 (sweep)."""
        angle = math.atan2(y_m - self.cy_m, x_m - self.cx_m)
        delta = self.start_angle_rad - angle if self.clockwise else angle - self.start_angle_rad
        return (delta + math.pi) % _TWO_PI - math.pi

    @property
    def length_m(self) -> float:
        return self.radius_m * self.sweep_rad


def make_corner(
    px_m: float,
    py_m: float,
    wx_m: float,
    wy_m: float,
    nx_m: float,
    ny_m: float,
    radius_m: float,
    inbound_free_m: float | None = None,
) -> Corner | None:
    """The tangent arc at W for legs P->W->N, or None if the legs are (nearly) straight.

    If a leg is too short for the full tangent distance the arc is tightened to fit: it may
    use `inbound_free_m` of the inbound leg (default: all of it; pass what the previous
    corner's arc leaves free) and half of the outbound leg (the rest is the next corner's).
    """
    l1 = math.hypot(wx_m - px_m, wy_m - py_m)
    l2 = math.hypot(nx_m - wx_m, ny_m - wy_m)
    if l1 < 1e-6 or l2 < 1e-6:
        return None
    u1x, u1y = (wx_m - px_m) / l1, (wy_m - py_m) / l1
    u2x, u2y = (nx_m - wx_m) / l2, (ny_m - wy_m) / l2
    turn = math.atan2(u1x * u2y - u1y * u2x, u1x * u2x + u1y * u2y)  # positive: left
    sweep = abs(turn)
    if sweep < _MIN_TURN_RAD:
        return None
    half_tan = math.tan(0.5 * sweep)
    tangent = min(radius_m * half_tan, l1 if inbound_free_m is None else inbound_free_m, 0.5 * l2)
    radius = tangent / half_tan
    if radius < 1.0:
        return None  # a reversal on legs too short for any arc: fly to the point
    clockwise = turn < 0.0
    t1x, t1y = wx_m - u1x * tangent, wy_m - u1y * tangent
    # centre: to the right of the inbound leg for a right (clockwise) turn
    nx_, ny_ = (u1y, -u1x) if clockwise else (-u1y, u1x)
    cx, cy = t1x + nx_ * radius, t1y + ny_ * radius
    return Corner(
        wx_m,
        wy_m,
        t1x,
        t1y,
        wx_m + u2x * tangent,
        wy_m + u2y * tangent,
        cx,
        cy,
        radius,
        clockwise,
        sweep,
        math.atan2(t1y - cy, t1x - cx),
        tangent,
    )


class Phase(IntEnum):
    ENTRY_ARC = 0  # second half of the previous corner
    LINE = 1
    EXIT_ARC = 2  # first half of this waypoint's corner, to the bisector


@dataclass(slots=True)
class GuidanceOut:
    accel_right_mps2: float = 0.0
    xtrack_m: float = 0.0  # cross-track (line, left positive) or radius error (arc, outside +)
    reached: bool = False


class Leg:
    """Follows one leg A -> W (with optional entry and exit arcs) and says when W is reached."""

    __slots__ = ("ax", "ay", "entry", "exit", "length_m", "out", "phase", "ux", "uy", "wx", "wy")

    def __init__(
        self,
        ax_m: float,
        ay_m: float,
        wx_m: float,
        wy_m: float,
        entry: Corner | None,
        exit_: Corner | None,
    ) -> None:
        self.ax, self.ay, self.wx, self.wy = ax_m, ay_m, wx_m, wy_m
        length = math.hypot(wx_m - ax_m, wy_m - ay_m)
        self.length_m = length
        self.ux, self.uy = ((wx_m - ax_m) / length, (wy_m - ay_m) / length) if length > 1e-6 else (1.0, 0.0)
        self.entry = entry
        self.exit = exit_
        self.phase = Phase.ENTRY_ARC if entry is not None else Phase.LINE
        self.out = GuidanceOut()

    def update(
        self,
        x_m: float,
        y_m: float,
        ve_mps: float,
        vn_mps: float,
        period_s: float,
        damping: float,
        accept_radius_m: float,
    ) -> GuidanceOut:
        out = self.out
        out.reached = False
        lead_m = LEAD_S * math.hypot(ve_mps, vn_mps)
        if self.phase == Phase.ENTRY_ARC:
            c = self.entry
            assert c is not None
            if c.progress_rad(x_m, y_m) >= c.sweep_rad - lead_m / c.radius_m:
                self.phase = Phase.LINE
            else:
                out.accel_right_mps2, out.xtrack_m = lateral.circle(
                    x_m, y_m, ve_mps, vn_mps, c.cx_m, c.cy_m, c.radius_m, c.clockwise, period_s, damping
                )
                return out
        along = (x_m - self.ax) * self.ux + (y_m - self.ay) * self.uy
        if self.phase == Phase.LINE:
            c = self.exit
            if c is not None and along >= self.length_m - c.tangent_m - lead_m:
                self.phase = Phase.EXIT_ARC
            else:
                out.accel_right_mps2, out.xtrack_m = lateral.line(
                    x_m, y_m, ve_mps, vn_mps, self.ax, self.ay, self.ux, self.uy, period_s, damping
                )
                if c is None and (
                    along >= self.length_m or math.hypot(self.wx - x_m, self.wy - y_m) <= accept_radius_m
                ):
                    out.reached = True
                return out
        c = self.exit
        assert c is not None
        out.accel_right_mps2, out.xtrack_m = lateral.circle(
            x_m, y_m, ve_mps, vn_mps, c.cx_m, c.cy_m, c.radius_m, c.clockwise, period_s, damping
        )
        if c.progress_rad(x_m, y_m) >= 0.5 * c.sweep_rad:
            out.reached = True
        return out
