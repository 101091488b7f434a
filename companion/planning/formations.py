"""Formation shapes as slot offsets in the formation's own frame, and their placement in the plane.

Offsets are (along, lateral) metres: along points toward the direction of flight, lateral to
its right. Slot geometry (k = 0 .. n-1) follows docs/architecture.md: v has its apex at slot 0 and rank
r = ceil(k/2) behind it (odd k right, even k left); inverted_v is v mirrored forward; column is
in-trail; line_abreast is centred on the reference; echelons trail to one side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from companion.planning.geometry import unit
from companion.planning.types import FloatArray

SHAPES = ("v", "inverted_v", "line_abreast", "column", "echelon_left", "echelon_right", "custom")


@dataclass(frozen=True, slots=True)
class FormationSpec:
    """A formation: shape name, spacing (the paper's interval in x), V half angle, custom offsets."""

    shape: str = "v"
    spacing_m: float = 100.0
    half_angle_deg: float = 45.0
    offsets: tuple[tuple[float, float], ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if self.shape not in SHAPES:
            raise ValueError(f"unknown formation shape {self.shape!r}; expected one of {', '.join(SHAPES)}")
        if not (self.spacing_m > 0 and math.isfinite(self.spacing_m)):
            raise ValueError("spacing_m must be a positive number")
        if not 0.0 <= self.half_angle_deg < 90.0:
            raise ValueError("half_angle_deg must be in [0, 90)")
        if self.shape == "custom" and not self.offsets:
            raise ValueError("a custom formation needs offsets [[along, lateral], ...]")


def slot_offsets(spec: FormationSpec, n: int) -> FloatArray:
    """(n x 2) slot offsets (along, lateral) in metres for n UAVs."""
    if n < 1:
        raise ValueError("a formation needs at least one UAV")
    k = np.arange(n, dtype=float)
    s = spec.spacing_m
    tan = math.tan(math.radians(spec.half_angle_deg))
    if spec.shape in ("v", "inverted_v"):
        rank = np.ceil(k / 2.0)
        side = np.where(k % 2 == 1, 1.0, -1.0)
        along = (-rank if spec.shape == "v" else rank) * s
        lateral = side * rank * s * tan
    elif spec.shape == "column":
        along, lateral = -k * s, np.zeros(n)
    elif spec.shape == "line_abreast":
        along, lateral = np.zeros(n), (k - (n - 1) / 2.0) * s
    elif spec.shape in ("echelon_right", "echelon_left"):
        along = -k * s
        lateral = (1.0 if spec.shape == "echelon_right" else -1.0) * k * s * tan
    else:
        if len(spec.offsets) < n:
            raise ValueError(f"custom formation has {len(spec.offsets)} offsets for {n} UAVs")
        return np.array(spec.offsets[:n], dtype=float).reshape(n, 2)
    return np.stack([along, lateral], axis=1)


def to_plane(offsets: FloatArray, heading_deg: float) -> FloatArray:
    """Rotate (along, lateral) offsets into (x east, y north) for a formation flying heading_deg."""
    fwd = unit(heading_deg)
    right = unit(heading_deg + 90.0)
    off = np.asarray(offsets, dtype=float)
    return off[:, :1] * fwd + off[:, 1:2] * right


def slot_positions(spec: FormationSpec, n: int, reference_xy: FloatArray, heading_deg: float) -> FloatArray:
    """(n x 2) slot positions in the plane: the reference point plus the rotated slot offsets."""
    return np.asarray(reference_xy, dtype=float).reshape(1, 2) + to_plane(slot_offsets(spec, n), heading_deg)


def formation_error(points_xy: FloatArray, slots_rel_xy: FloatArray) -> FloatArray:
    """Distance (m) of each point from its slot, the shape placed by least-squares translation fit."""
    p = np.asarray(points_xy, dtype=float)
    r = np.asarray(slots_rel_xy, dtype=float)
    centre = (p - r).mean(axis=0)
    return np.hypot(*(p - r - centre).T)
