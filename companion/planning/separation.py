"""Separation along planned routes flown at constant speed, and altitude layers that resolve conflicts.

Each UAV flies its route at speed V starting at its own start time (a launch delay; before it
the UAV is not airborne and is left out) and after arrival continues straight on the formation
heading. The minimum horizontal distance over all pairs and sampled times is the reported
separation. Pairs closer than the safety distance are put on different altitude layers by a
greedy colouring of the conflict graph (largest degree first, deterministic).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from companion.planning.geometry import FlownPath
from companion.planning.types import FloatArray, Route


@dataclass(frozen=True, slots=True)
class Separation:
    """Minimum horizontal distance (m) between any two airborne UAVs, which pair and when (s)."""

    min_m: float
    pair: tuple[int, int] | None
    time_s: float
    conflicts: list[tuple[int, int]] = field(default_factory=list)


def positions_over_time(
    routes: Sequence[Route], turn_radius_m: float, speed_mps: float, times_s: FloatArray, start_s: FloatArray
) -> FloatArray:
    """(n x T x 2) positions; NaN where a UAV has not started yet."""
    out = np.full((len(routes), len(times_s), 2), np.nan)
    for i, r in enumerate(routes):
        path = FlownPath(r.waypoints, turn_radius_m)
        s = speed_mps * (times_s - start_s[i])
        live = s >= 0
        out[i, live] = path.at(s[live])
    return out


def route_separation(
    routes: Sequence[Route],
    turn_radius_m: float,
    speed_mps: float,
    safe_distance_m: float,
    start_s: FloatArray | Sequence[float] | None = None,
    step_s: float = 0.5,
    tail_s: float = 10.0,
) -> Separation:
    """Minimum separation along the routes from the first start to tail_s after the last arrival."""
    n = len(routes)
    if n < 2:
        return Separation(float("inf"), None, 0.0)
    start = np.zeros(n) if start_s is None else np.asarray(start_s, dtype=float)
    end = float(np.max(start + np.array([r.length_m for r in routes]) / speed_mps)) + tail_s
    times = np.arange(float(start.min()), end + step_s, step_s)
    p = positions_over_time(routes, turn_radius_m, speed_mps, times, start)
    best, pair, when = np.inf, (0, 1), 0.0
    conflicts = []
    for i in range(n - 1):
        d = np.hypot(p[i + 1 :, :, 0] - p[i, :, 0], p[i + 1 :, :, 1] - p[i, :, 1])
        d = np.where(np.isnan(d), np.inf, d)  # ((n - i - 1) x T)
        per_pair = d.min(axis=1)
        conflicts += [(i, i + 1 + int(q)) for q in np.flatnonzero(per_pair < safe_distance_m)]
        q = int(np.argmin(per_pair))
        if per_pair[q] < best:
            best, pair, when = float(per_pair[q]), (i, i + 1 + q), float(times[int(np.argmin(d[q]))])
    return Separation(best, pair, when, conflicts)


def altitude_layers(n: int, conflicts: Sequence[tuple[int, int]]) -> list[int]:
    """Layer index per UAV (0 = the nominal altitude) so that no conflicting pair shares a layer."""
    adj: list[set[int]] = [set() for _ in range(n)]
    for a, b in conflicts:
        adj[a].add(b)
        adj[b].add(a)
    layer: dict[int, int] = {}
    for i in sorted(range(n), key=lambda i: (-len(adj[i]), i)):
        used = {layer[j] for j in adj[i] if j in layer}
        layer[i] = next(k for k in range(n + 1) if k not in used)
    return [layer[i] for i in range(n)]
