"""The obstacle scene: a rectangular avoidance area, circular obstacles, and the travel frame.

All planning inside this package happens in the travel frame: a rotation of the local plane
(x east, y north) that puts the swarm's direction of travel on +x, so "upstream" is small x
and the area's side walls are its y extremes. For the paper's scenes (flight toward +x) the
travel frame is the local frame itself.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from companion.planning.types import FloatArray, Pose


def _finite_xy(value: Sequence[float], name: str) -> tuple[float, float]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be two finite numbers (x, y), got {value!r}")
    return float(arr[0]), float(arr[1])


@dataclass(frozen=True, slots=True)
class Area:
    """Rectangular obstacle area: centre (x, y) m, length_m along x (east), width_m along y."""

    center: tuple[float, float]
    length_m: float
    width_m: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _finite_xy(self.center, "Area.center"))
        for name in ("length_m", "width_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"Area.{name} must be a positive finite number, got {v!r}")

    @property
    def corners(self) -> FloatArray:
        """The four corners (4 x 2), counter-clockwise from south-west."""
        cx, cy = self.center
        hx, hy = self.length_m / 2.0, self.width_m / 2.0
        return np.array([[cx - hx, cy - hy], [cx + hx, cy - hy], [cx + hx, cy + hy], [cx - hx, cy + hy]])


@dataclass(frozen=True, slots=True)
class Circle:
    """A circular obstacle: centre (x, y) m and radius_m."""

    center: tuple[float, float]
    radius_m: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _finite_xy(self.center, "Circle.center"))
        if not (math.isfinite(self.radius_m) and self.radius_m > 0):
            raise ValueError(f"Circle.radius_m must be a positive finite number, got {self.radius_m!r}")


def circles_array(obstacles: Sequence[Circle]) -> FloatArray:
    """Obstacles as an (m x 3) array of x, y, radius (m); (0 x 3) for none."""
    if not obstacles:
        return np.zeros((0, 3))
    return np.array([[c.center[0], c.center[1], c.radius_m] for c in obstacles], dtype=float)


def travel_heading_deg(starts: Sequence[Pose]) -> float:
    """The swarm's direction of travel: circular mean of the start headings (compass deg)."""
    if not starts:
        raise ValueError("at least one start pose is needed")
    h = np.radians([p.heading_deg for p in starts])
    s, c = float(np.sin(h).sum()), float(np.cos(h).sum())
    if math.hypot(s, c) < 1e-9 * len(starts):
        raise ValueError("start headings cancel out: the swarm has no common direction of travel")
    return math.degrees(math.atan2(s, c)) % 360.0


@dataclass(frozen=True, slots=True)
class TravelFrame:
    """Rotation putting compass heading `heading_deg` on +x; +y is to the left of travel."""

    heading_deg: float

    @property
    def _basis(self) -> FloatArray:
        h = math.radians(self.heading_deg)
        u = np.array([math.sin(h), math.cos(h)])  # along travel
        n = np.array([-u[1], u[0]])  # left of travel
        return np.stack([u, n])  # rows: travel-frame axes in local coordinates

    def to_travel(self, xy: FloatArray) -> FloatArray:
        """Local (x east, y north) points (k x 2) into the travel frame."""
        return np.asarray(xy, dtype=float) @ self._basis.T

    def to_local(self, xy: FloatArray) -> FloatArray:
        """Travel-frame points (k x 2) back into the local frame."""
        return np.asarray(xy, dtype=float) @ self._basis


@dataclass(frozen=True, slots=True)
class Scene:
    """The area and the obstacles in the travel frame: area bounds and an (m x 3) x, y, r array."""

    x_min_m: float
    x_max_m: float
    y_min_m: float
    y_max_m: float
    circles: FloatArray  # every obstacle (m x 3)
    inside: FloatArray  # boolean mask: the obstacle's disc (grown by safety) meets the area

    @property
    def relevant(self) -> FloatArray:
        """Obstacles that touch the area (grown by the safety distance): the ones gates use."""
        return self.circles[self.inside.astype(bool)]


def _contained(circ: FloatArray) -> NDArray[np.bool_]:
    """Discs lying inside another disc (duplicates: all but the first); they add no gate."""
    out = np.zeros(len(circ), dtype=bool)
    if len(circ) < 2:
        return out
    pairs = cKDTree(circ[:, :2]).query_pairs(float(circ[:, 2].max()), output_type="ndarray")
    for i, j in pairs:
        d = math.hypot(*(circ[i, :2] - circ[j, :2]))
        if d + circ[i, 2] <= circ[j, 2] and not (out[j] or (d == 0 and circ[i, 2] == circ[j, 2] and i < j)):
            out[i] = True
        elif d + circ[j, 2] <= circ[i, 2] and not out[i]:
            out[j] = True
    return out


def make_scene(area: Area, obstacles: Sequence[Circle], frame: TravelFrame, safety_m: float) -> Scene:
    """Rotate area and obstacles into the travel frame; the area becomes its bounding box there."""
    corners = frame.to_travel(area.corners)
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    circ = circles_array(obstacles)
    if len(circ):
        circ = np.column_stack([frame.to_travel(circ[:, :2]), circ[:, 2]])
    # distance from each centre to the rectangle, against radius + safety
    dx = np.maximum(np.maximum(lo[0] - circ[:, 0], circ[:, 0] - hi[0]), 0.0)
    dy = np.maximum(np.maximum(lo[1] - circ[:, 1], circ[:, 1] - hi[1]), 0.0)
    inside = (np.hypot(dx, dy) < circ[:, 2] + safety_m) & ~_contained(circ)
    return Scene(float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]), circ, inside)
