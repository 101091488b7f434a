"""Which UAV takes which formation slot: optimal (minimum total distance) or the paper's index order.

The optimal assignment solves the linear assignment problem on the distance matrix (scipy's
Hungarian-type solver). A formed swarm offers many exact ties (a mirrored pair of wings costs
the same), which a few centimetres of telemetry noise would break at random, each way giving
other routes: so when the index order is within `INDEX_TOLERANCE_M` per UAV of the optimum it
is taken, and otherwise remaining ties are broken toward index order by 1e-8 m per squared
index step away from the diagonal (far below a millimetre in all; strictly convex, so it also
separates swaps a linear term would leave tied).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from companion.planning.types import FloatArray

METHODS = ("optimal", "index")
INDEX_TOLERANCE_M = 1.0  # per UAV: index order within this of the least total distance is taken


def assign_slots(
    positions: FloatArray, slots: FloatArray, method: str = "optimal", cost_m: FloatArray | None = None
) -> NDArray[np.int_]:
    """Slot index per UAV (length n). `cost_m` (n x m) replaces the straight-line distance if given."""
    p = np.asarray(positions, dtype=float).reshape(-1, 2)
    s = np.asarray(slots, dtype=float).reshape(-1, 2)
    n, m = len(p), len(s)
    if m < n:
        raise ValueError(f"{n} UAVs but only {m} slots")
    if method == "index":
        return np.arange(n)
    if method != "optimal":
        raise ValueError(f"unknown assignment method {method!r}; expected one of {', '.join(METHODS)}")
    cost = (
        np.hypot(p[:, None, 0] - s[None, :, 0], p[:, None, 1] - s[None, :, 1]) if cost_m is None else cost_m
    )
    cost = np.asarray(cost, dtype=float)
    if cost.shape != (n, m):
        raise ValueError(f"cost_m must be {n} x {m}")
    tie = 1e-8 * np.square(np.arange(n)[:, None] - np.arange(m)[None, :])
    rows, cols = linear_sum_assignment(cost + tie)
    best_m = float(cost[rows, cols].sum())
    if float(np.trace(cost[:, :n])) <= best_m + n * INDEX_TOLERANCE_M:
        return np.arange(n)
    out = np.empty(n, dtype=np.int_)
    out[rows] = cols
    return out
