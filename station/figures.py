"""Figures of the swarm at one instant, from flown positions, as the map plots them live and in
replay, and as `swarm run` reports them.

Formation error (docs/architecture.md): the distance of each aircraft from its slot, the slots
placed by the least-squares fit of the target shape to the swarm. The fit: the shape oriented
on the formation's heading, else the swarm's mean ground track; each aircraft matched to a
slot by the optimal assignment; the translation the mean residual (the least-squares optimum
for a rigid shape with fixed orientation). The closest pair is the separation rule's at that
instant (station/separation.py: the least max(h / safe_distance_m, v / vertical_separation_m)).

Pure: the caller passes the positions and what is in effect.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from companion.net.commands import Formation
from companion.planning.formations import FormationSpec, slot_offsets, to_plane
from companion.planning.types import FloatArray
from companion.swarm_plan import formation_spec
from station.separation import PairDistances


def mean_track_deg(velocities_xy: FloatArray) -> float:
    """Compass heading of the mean ground velocity."""
    v = np.asarray(velocities_xy, dtype=float).mean(axis=0)
    return float(np.degrees(np.arctan2(v[0], v[1])) % 360.0)


def ground_velocity(groundspeed_mps: float | None, heading_deg: float | None) -> tuple[float, float]:
    """(east, north) m/s from groundspeed and heading; (0, 0) until both are known, so an
    aircraft not heard from yet adds nothing to the swarm's mean ground track."""
    if groundspeed_mps is None or heading_deg is None:
        return 0.0, 0.0
    h = math.radians(heading_deg)
    return groundspeed_mps * math.sin(h), groundspeed_mps * math.cos(h)


def formation_errors(positions_xy: FloatArray, spec: FormationSpec, heading_deg: float) -> FloatArray:
    """Per-aircraft distance (m) from its slot of `spec`, the shape fitted to the positions."""
    p = np.asarray(positions_xy, dtype=float)
    rel = to_plane(slot_offsets(spec, len(p)), heading_deg)
    centred = p - p.mean(axis=0)
    rel_c = rel - rel.mean(axis=0)
    cost = np.hypot(centred[:, None, 0] - rel_c[None, :, 0], centred[:, None, 1] - rel_c[None, :, 1])
    rows, cols = linear_sum_assignment(cost)
    slots = np.empty_like(p)
    slots[rows] = rel[cols]
    shift = (p - slots).mean(axis=0)
    return np.hypot(*(p - slots - shift).T)


def formation_error(
    positions_xy: FloatArray, velocities_xy: FloatArray, formation: Formation | None
) -> FloatArray | None:
    """Each aircraft's formation error against `formation`, oriented on its heading, else the
    mean ground track; None when there is nothing to measure (no formation, no aircraft, or a
    custom shape with fewer slots than aircraft)."""
    if formation is None or len(positions_xy) == 0:
        return None
    spec = formation_spec(formation)
    if spec.shape == "custom" and len(spec.offsets) < len(positions_xy):
        return None
    heading = formation.heading_deg
    return formation_errors(positions_xy, spec, mean_track_deg(velocities_xy) if heading is None else heading)


@dataclass(frozen=True, slots=True)
class InstantFigures:
    """The swarm at one instant; None where there is nothing to measure (no formation in
    effect, fewer than two aircraft)."""

    formation_error_max_m: float | None = None
    formation_error_rms_m: float | None = None
    closest_pair: tuple[int, int] | None = None
    horizontal_m: float | None = None
    vertical_m: float | None = None
    ratio: float | None = None  # the closest pair's separation ratio (< 1: the rule is broken)

    def report(self) -> dict[str, Any]:
        return {
            "formation_error_max_m": self.formation_error_max_m,
            "formation_error_rms_m": self.formation_error_rms_m,
            "closest_pair": None if self.closest_pair is None else list(self.closest_pair),
            "horizontal_m": self.horizontal_m,
            "vertical_m": self.vertical_m,
            "ratio": self.ratio,
        }


def instant_figures(
    ids: Sequence[int],
    positions: FloatArray,
    velocities_xy: FloatArray,
    formation: Formation | None,
    pairs: PairDistances | None,
    safe_distance_m: float,
    vertical_separation_m: float,
) -> InstantFigures:
    """Formation error of the aircraft `ids` at (k, 3) `positions` (x east, y north, altitude;
    m) flying `velocities_xy` against `formation` (the one in effect), and the closest pair of
    `pairs` (what `SeparationMonitor.observe` returned for the same instant)."""
    error = formation_error(np.asarray(positions, dtype=float)[:, :2], velocities_xy, formation)
    error_max = error_rms = None
    if error is not None:
        error_max, error_rms = float(error.max()), float(np.sqrt(np.mean(error**2)))
    if pairs is None or len(pairs.a) == 0:
        return InstantFigures(error_max, error_rms)
    h, v = np.sqrt(pairs.horizontal2_m2), np.sqrt(pairs.vertical2_m2)
    safe = safe_distance_m if safe_distance_m > 0 else math.inf
    vertical = vertical_separation_m if vertical_separation_m > 0 else math.inf
    ratio = np.maximum(h / safe, v / vertical)
    q = int(np.argmin(ratio)) if np.isfinite(ratio).any() else int(np.argmin(h))
    pair = (int(ids[pairs.a[q]]), int(ids[pairs.b[q]]))
    shown = float(ratio[q]) if math.isfinite(ratio[q]) else None
    return InstantFigures(error_max, error_rms, pair, float(h[q]), float(v[q]), shown)
