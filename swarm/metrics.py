"""Run figures computed from true aircraft positions, independently of what companions say.

Formation error (docs/architecture.md): the distance of each aircraft from its slot, the slots placed by
the least-squares fit of the target shape to the swarm. The fit here: the shape is oriented
on the swarm's mean ground track, each aircraft is matched to a slot by the optimal
assignment, and the translation is the mean residual (the least-squares optimum for a rigid
shape with fixed orientation).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from companion.planning.formations import FormationSpec, slot_offsets, to_plane
from companion.planning.types import FloatArray


def mean_track_deg(velocities_xy: FloatArray) -> float:
    """Compass heading of the mean ground velocity."""
    v = np.asarray(velocities_xy, dtype=float).mean(axis=0)
    return float(np.degrees(np.arctan2(v[0], v[1])) % 360.0)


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


def min_pair_distance(positions: FloatArray) -> float:
    """Smallest distance between any two of the given points (2-D or 3-D); inf for fewer than 2."""
    p = np.asarray(positions, dtype=float)
    if len(p) < 2:
        return float("inf")
    d = p[:, None, :] - p[None, :, :]
    dist = np.sqrt((d * d).sum(axis=2))
    iu = np.triu_indices(len(p), 1)
    return float(dist[iu].min())
