"""The geofence as the planner sees it: an inclusion zone in the local plane and an altitude band.

A command's plan is refused (before anything flies) when a member's route, as flown, leaves
the zone shrunk by the fence margin, or flies an altitude outside [min, max]. The flown path
is the route's waypoints with every corner flown as the tangent arc of the turn radius
(`companion.planning.geometry.sample_flown_path`), sampled every `SAMPLE_STEP_M`: the chord of
a 300 m arc between samples is 4 cm inside it. Polygons must be simple (shapely's validity).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Point as ShapelyPoint
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from companion.planning.geometry import sample_flown_path
from companion.planning.types import FloatArray

SAMPLE_STEP_M = 10.0
CIRCLE_SEGMENTS = 64  # quadrant segments of a circle zone's polygon (1 mm off the true circle)


def polygon_problem(vertices: Sequence[tuple[float, float]]) -> str:
    """Why these vertices are no usable fence polygon ('' when they are)."""
    if len(vertices) < 3:
        return f"needs at least 3 vertices, got {len(vertices)}"
    poly = Polygon(vertices)
    if not poly.is_valid:
        return f"not a simple polygon ({shapely.is_valid_reason(poly)})"
    if poly.area <= 0.0:
        return "encloses no area"
    return ""


@dataclass(frozen=True, slots=True)
class FenceZone:
    """The inclusion zone (a shapely polygon) and the altitude band above home."""

    zone: BaseGeometry
    min_alt_m: float
    max_alt_m: float

    @staticmethod
    def of(
        polygon: Sequence[tuple[float, float]] | None,
        circle: tuple[tuple[float, float], float] | None,
        min_alt_m: float,
        max_alt_m: float,
        margin_m: float = 0.0,
    ) -> FenceZone:
        """The zone of a polygon or a circle ((centre, radius)), shrunk by `margin_m`."""
        if polygon is not None:
            zone: BaseGeometry = Polygon(polygon)
        else:
            assert circle is not None
            zone = ShapelyPoint(circle[0]).buffer(circle[1], quad_segs=CIRCLE_SEGMENTS)
        if margin_m > 0.0:
            zone = zone.buffer(-margin_m)
        shapely.prepare(zone)
        return FenceZone(zone, min_alt_m, max_alt_m)

    def first_outside(self, waypoints: FloatArray, turn_radius_m: float) -> tuple[float, float] | None:
        """The first point of the flown path outside the zone, or None if it stays inside."""
        pts = sample_flown_path(np.asarray(waypoints, dtype=float), turn_radius_m, SAMPLE_STEP_M)
        inside = shapely.contains_xy(self.zone, pts[:, 0], pts[:, 1])
        if bool(inside.all()):
            return None
        k = int(np.argmin(inside))
        return float(pts[k, 0]), float(pts[k, 1])

    def altitude_problem(self, alt_m: float) -> str:
        """Why an altitude above home is outside the band ('' when it is inside)."""
        if alt_m < self.min_alt_m:
            return f"{alt_m:g} m is below the fence floor {self.min_alt_m:g} m"
        if alt_m > self.max_alt_m:
            return f"{alt_m:g} m is above the fence ceiling {self.max_alt_m:g} m"
        return ""
