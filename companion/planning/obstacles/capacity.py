"""How many UAVs a gate, and so a channel, can carry (paper eq. 15, as corrected in the notes).

A gate of free length L (metres of the segment between two obstacles that is not inside
either) carries ceil(omega * (L - 2 d_safe) / d) + 1 UAVs, and nobody if L < 2 d_safe; a
channel carries what its narrowest gate carries. We fly a channel's sub-formation as a line
abreast across the gate, so the lanes must also fit: `lane_count` and `lane_spacing_m` keep
every lane >= d_safe from both obstacles and the lanes >= the separation from each other.
"""

from __future__ import annotations

import math

import numpy as np

from companion.planning.types import FloatArray


def _check(spacing_m: float, safety_m: float, omega: float) -> None:
    if not (spacing_m > 0 and math.isfinite(spacing_m)):
        raise ValueError(f"spacing_m must be positive, got {spacing_m!r}")
    if not (safety_m >= 0 and math.isfinite(safety_m)):
        raise ValueError(f"safety_m must be >= 0, got {safety_m!r}")
    if not (0 < omega <= 1):
        raise ValueError(f"omega must be in (0, 1] (paper eq. 15), got {omega!r}")


def gate_capacity(free_length_m: FloatArray, spacing_m: float, safety_m: float, omega: float) -> FloatArray:
    """Eq. 15 per gate: ceil(omega (L - 2 d_safe) / d) + 1, and 0 where L < 2 d_safe (int array)."""
    _check(spacing_m, safety_m, omega)
    length = np.asarray(free_length_m, dtype=float)
    usable = length - 2.0 * safety_m
    cap = np.ceil(omega * np.maximum(usable, 0.0) / spacing_m - 1e-9) + 1.0
    return np.where(usable >= 0.0, cap, 0.0).astype(int)


def channel_capacity(free_lengths_m: FloatArray, spacing_m: float, safety_m: float, omega: float) -> int:
    """Eq. 15 per channel: the minimum over its gates (0 for a channel with a blocked gate)."""
    caps = gate_capacity(free_lengths_m, spacing_m, safety_m, omega)
    return int(caps.min()) if caps.size else 0


def lane_count(
    narrowest_m: float, capacity: int, spacing_m: float, safety_m: float, separation_m: float
) -> int:
    """Lanes that fit the narrowest gate: <= capacity, and lanes >= separation_m apart."""
    usable = narrowest_m - 2.0 * safety_m
    if capacity <= 0 or usable < 0:
        return 0
    if separation_m <= 0:
        return capacity
    return int(min(capacity, math.floor(usable / separation_m + 1e-9) + 1))


def lane_spacing_m(narrowest_m: float, lanes: int, spacing_m: float, safety_m: float) -> float:
    """Spacing of `lanes` lanes: d, or tighter when eq. 15's ceil packs more lanes than d allows."""
    if lanes <= 1:
        return spacing_m
    return float(min(spacing_m, (narrowest_m - 2.0 * safety_m) / (lanes - 1)))


def lane_offsets_m(lanes: int, spacing: float) -> FloatArray:
    """Lateral offsets (m, + = left of travel) of `lanes` lanes centred on the channel."""
    return (np.arange(lanes, dtype=float) - (lanes - 1) / 2.0) * spacing
