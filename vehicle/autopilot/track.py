"""The ideal route of a waypoint list (lines joined by tangent arcs) and distances to it.

This is the planner's model of a flown route (each corner the tangent arc of radius R), used
to measure how well the autopilot flies it: cross-track error, achieved arc radius, length.
Geometry comes from `vehicle.autopilot.path.make_corner`, the same function guidance uses.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from vehicle.autopilot.mission import NAV_WAYPOINT
from vehicle.autopilot.path import Corner, make_corner
from vehicle.model import MissionItem


@dataclass(slots=True, frozen=True)
class Segment:
    """A straight piece from (ax, ay) to (bx, by)."""

    ax_m: float
    ay_m: float
    bx_m: float
    by_m: float

    @property
    def length_m(self) -> float:
        return math.hypot(self.bx_m - self.ax_m, self.by_m - self.ay_m)


Element = Segment | Corner


def ideal_route(points: Sequence[tuple[float, float]], radius_m: float) -> list[Element]:
    """Lines and tangent arcs through `points` (first = start, last = final waypoint)."""
    if len(points) < 2:
        raise ValueError("a route needs at least two points")
    corners: list[Corner | None] = [None]
    for i in range(1, len(points) - 1):
        (px, py), (wx, wy), (nx, ny) = points[i - 1], points[i], points[i + 1]
        prev = corners[-1]
        free = math.hypot(wx - px, wy - py) - (prev.tangent_m if prev is not None else 0.0)
        corners.append(make_corner(px, py, wx, wy, nx, ny, radius_m, free))
    corners.append(None)
    out: list[Element] = []
    for i in range(len(points) - 1):
        c0, c1 = corners[i], corners[i + 1]
        ax, ay = (c0.t2x_m, c0.t2y_m) if c0 is not None else points[i]
        bx, by = (c1.t1x_m, c1.t1y_m) if c1 is not None else points[i + 1]
        out.append(Segment(ax, ay, bx, by))
        if c1 is not None:
            out.append(c1)
    return out


def route_length_m(elements: Sequence[Element]) -> float:
    return sum(e.length_m for e in elements)


def distance_to(element: Element, x_m: float, y_m: float) -> float:
    """Unsigned distance from a point to a segment or to an arc (its end points outside the sweep)."""
    if isinstance(element, Segment):
        dx, dy = element.bx_m - element.ax_m, element.by_m - element.ay_m
        length2 = dx * dx + dy * dy
        t = 0.0 if length2 == 0.0 else ((x_m - element.ax_m) * dx + (y_m - element.ay_m) * dy) / length2
        t = min(max(t, 0.0), 1.0)
        return math.hypot(x_m - (element.ax_m + t * dx), y_m - (element.ay_m + t * dy))
    progress = element.progress_rad(x_m, y_m)
    if 0.0 <= progress <= element.sweep_rad:
        return abs(math.hypot(x_m - element.cx_m, y_m - element.cy_m) - element.radius_m)
    return min(
        math.hypot(x_m - element.t1x_m, y_m - element.t1y_m),
        math.hypot(x_m - element.t2x_m, y_m - element.t2y_m),
    )


def nearest(elements: Sequence[Element], x_m: float, y_m: float) -> tuple[int, float]:
    """(index of the nearest element, distance to it)."""
    best, best_d = 0, math.inf
    for i, e in enumerate(elements):
        d = distance_to(e, x_m, y_m)
        if d < best_d:
            best, best_d = i, d
    return best, best_d


def fit_circle(xs: Sequence[float], ys: Sequence[float]) -> tuple[float, float, float]:
    """Least-squares (Kasa) circle through points: (cx, cy, radius)."""
    import numpy as np

    x = np.asarray(xs, dtype=float)
    y = np.asarray(ys, dtype=float)
    a = np.column_stack([x, y, np.ones_like(x)])
    b = x * x + y * y
    sol, *_ = np.linalg.lstsq(a, b, rcond=None)
    cx, cy = 0.5 * sol[0], 0.5 * sol[1]
    return float(cx), float(cy), float(math.sqrt(sol[2] + cx * cx + cy * cy))


def waypoint_mission(
    to_geodetic: Callable[[float, float], tuple[float, float]],
    home_lat_deg: float,
    home_lon_deg: float,
    points: Sequence[tuple[float, float]],
    alt_rel_m: float,
) -> list[MissionItem]:
    """A MISSION_ITEM list (seq 0 = home) of NAV_WAYPOINTs at local points, relative altitude."""
    items = [MissionItem(0, NAV_WAYPOINT, 0, lat_deg=home_lat_deg, lon_deg=home_lon_deg)]
    for i, (x, y) in enumerate(points, start=1):
        lat, lon = to_geodetic(x, y)
        items.append(MissionItem(i, NAV_WAYPOINT, 3, lat_deg=lat, lon_deg=lon, alt_m=alt_rel_m))
    return items
