"""Run figures computed from true aircraft positions, independently of what companions say.

Formation error and the mean ground track live in `station.figures` (the ground station's
live figures and replay use the same); what only runs need is here.
"""

from __future__ import annotations

import numpy as np

from companion.planning.types import FloatArray


def min_pair_distance(positions: FloatArray) -> float:
    """Smallest distance between any two of the given points (2-D or 3-D); inf for fewer than 2."""
    p = np.asarray(positions, dtype=float)
    if len(p) < 2:
        return float("inf")
    d = p[:, None, :] - p[None, :, :]
    dist = np.sqrt((d * d).sum(axis=2))
    iu = np.triu_indices(len(p), 1)
    return float(dist[iu].min())
