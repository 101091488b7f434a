"""Closing the loop on time of arrival, and holding a slot after it (pure controllers).

The paper's arrival is open loop: equal flown lengths at equal speed. Wind and tracking error
break that, so while flying its route a companion measures how much flown length remains
(projection of its position onto the route's flown path, arcs included) and sets the airspeed
to remaining length / time left. After arrival the slot moves with the formation reference at
the formation speed; the along-track error is nulled with small airspeed changes (the lateral
error is held by the autopilot's line tracking of the slot line).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from companion.planning.geometry import FlownPath
from companion.planning.types import FloatArray, Route

SAMPLE_STEP_M = 5.0
SEARCH_AHEAD_M = 400.0
REACQUIRE_M = 60.0
LEAD_IN_M = 400.0  # the first leg extended back, where the aircraft is before the planning instant


class RouteProgress:
    """Flown length along a route, found by projecting positions onto its sampled flown path."""

    def __init__(self, route: Route, turn_radius_m: float) -> None:
        path = FlownPath(route.waypoints, turn_radius_m)
        count = max(2, math.ceil(path.length_m / SAMPLE_STEP_M) + 1)
        s_m = np.linspace(0.0, path.length_m, count)
        points = path.at(s_m)
        # The mission starts a few seconds before the planning instant the route starts from, so the
        # first fixes lie on the first leg extended back. Counted there as not started (flown length
        # 0), they are not taken for "lost" and matched to a later part of the route that passes near
        # the start (a route that turns back), which froze the time-of-arrival loop on a wrong fix.
        w = np.asarray(route.waypoints, dtype=float)
        legs = np.diff(w, axis=0)
        first = next((v for v in legs if np.hypot(*v) > 1e-6), np.array([0.0, 1.0]))
        back = np.arange(LEAD_IN_M, 0.0, -SAMPLE_STEP_M)[:, None] * (first / np.hypot(*first))
        self.s_m = np.concatenate([np.zeros(len(back)), s_m])
        self.points = np.vstack([w[0] - back, points])
        self.length_m = path.length_m
        self._index = 0
        self._window = max(2, int(SEARCH_AHEAD_M / SAMPLE_STEP_M))

    def update(self, xy: FloatArray) -> float:
        """Flown length reached at position `xy`; searches forward from the last fix only."""
        lo = self._index
        hi = min(len(self.s_m), lo + self._window)
        seg = self.points[lo:hi]
        d2 = (seg[:, 0] - xy[0]) ** 2 + (seg[:, 1] - xy[1]) ** 2
        best = int(np.argmin(d2))
        if d2[best] > REACQUIRE_M**2:  # lost the thread (a gap in telemetry): search all that is ahead
            seg = self.points[lo:]
            d2 = (seg[:, 0] - xy[0]) ** 2 + (seg[:, 1] - xy[1]) ** 2
            best = int(np.argmin(d2))
        self._index = lo + best
        return float(self.s_m[self._index])

    def remaining_m(self, xy: FloatArray) -> float:
        return self.length_m - self.update(xy)


def arrival_airspeed(
    remaining_m: float, time_left_s: float, wind_along_mps: float, nominal_mps: float, max_delta_mps: float
) -> float:
    """Airspeed whose ground speed covers `remaining_m` in `time_left_s`, within nominal +- max_delta.

    `wind_along_mps` is ground speed minus airspeed along the track (a tail wind is positive).
    """
    if time_left_s <= 0.5:
        return _clamp(nominal_mps - wind_along_mps, nominal_mps, max_delta_mps)
    return _clamp(remaining_m / time_left_s - wind_along_mps, nominal_mps, max_delta_mps)


def hold_airspeed(
    along_error_m: float,
    formation_speed_mps: float,
    wind_along_mps: float,
    gain_per_s: float,
    max_delta_mps: float,
) -> float:
    """Airspeed that closes an along-track slot error (positive = slot ahead of the aircraft)."""
    wanted_ground = formation_speed_mps + gain_per_s * along_error_m
    return _clamp(wanted_ground - wind_along_mps, formation_speed_mps, max_delta_mps)


@dataclass(frozen=True, slots=True)
class TrackingBias:
    """How much faster than commanded the autopilot flies, averaged over `time_const_s`.

    In turbulence the command follows the gusts (it is a ground speed demand less the
    along-track wind measured now), and the autopilot's airspeed loop follows a noisy demand
    with rate limits that let it speed up twice as fast as it slows down (TECS: half the
    energy rate the airframe makes, climb 6 m/s against sink 3 m/s). So it flew 0.3-1.4 m/s
    faster than asked in moderate turbulence and the slot loop settled up to 14 m ahead of its
    slot (benchmarks/turbulence_decompose.py); with TECS's gust-free speed rate it still takes
    the switch of paper 6.1 scene 1 from 0.3-0.8 s of arrival spread to 0.0-0.1 s (seeds 1, 3).
    Subtracting the average from the command removes it; in still air it is zero. A difference
    beyond `gate_mps` is a transient, not a bias (the catapult climb-out at 22 m/s, a climb to a
    layer at full throttle), and is left out.
    """

    bias_mps: float = 0.0
    time_const_s: float = 20.0
    limit_mps: float = 2.0
    gate_mps: float = 3.0

    def update(self, airspeed_mps: float, commanded_mps: float, dt_s: float) -> TrackingBias:
        """The estimate after one more measurement of airspeed against the command flown."""
        error = airspeed_mps - commanded_mps
        if not math.isfinite(error) or abs(error) > self.gate_mps or dt_s <= 0.0:
            return self
        step = min(1.0, dt_s / self.time_const_s)
        bias = self.bias_mps + step * (error - self.bias_mps)
        return replace(self, bias_mps=max(-self.limit_mps, min(self.limit_mps, bias)))


def _clamp(value: float, nominal: float, max_delta: float) -> float:
    return min(nominal + max_delta, max(nominal - max_delta, value))
