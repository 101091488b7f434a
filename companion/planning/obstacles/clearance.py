"""Safety checks on routes as they are flown (tangent arcs of radius R included).

Obstacle clearance: least distance from any flown point to any circle's edge, exact, from
the flown path's straight pieces and arcs. Separation:
every UAV starts its route at the same moment and flies it at the same constant speed, so at
time t each one is at arc length V t; routes are sampled on one arc-length grid (after its
end a route continues straight on, as geometry.FlownPath does) and the least pairwise
distance is found on the segments between samples (exact to the chord error, step^2 / 8R).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.spatial import cKDTree

from companion.planning.geometry import FlownPath
from companion.planning.types import FloatArray


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def flown_pieces(waypoints: FloatArray, turn_radius_m: float) -> tuple[FloatArray, FloatArray]:
    """The flown path as straight pieces (s x 2 x 2: ends) and arcs (a x 3 x 2: centre, from, to).

    Corner i is cut by its tangent length t = R tan(beta/2) on both legs and flown as the arc
    of radius R tangent to them (the same geometry as geometry.FlownPath).
    """
    w = np.asarray(waypoints, dtype=float)
    d = np.diff(w, axis=0)
    u = d / np.hypot(d[:, 0], d[:, 1])[:, None]
    cross = _cross(u[:-1], u[1:])
    beta = np.arctan2(np.abs(cross), np.einsum("ij,ij->i", u[:-1], u[1:]))
    t = turn_radius_m * np.tan(beta / 2.0)
    a_pts = w[1:-1] - t[:, None] * u[:-1]  # tangent point on the incoming leg
    b_pts = w[1:-1] + t[:, None] * u[1:]  # tangent point on the outgoing leg
    left = np.stack([-u[:-1, 1], u[:-1, 0]], axis=1)
    normal = np.where((cross > 0)[:, None], left, -left)
    centre = a_pts + turn_radius_m * normal
    starts = np.vstack([w[:1], b_pts])
    ends = np.vstack([a_pts, w[-1:]])
    turning = beta > 1e-12
    arcs = np.stack([centre, a_pts, b_pts], axis=1)[turning]
    return np.stack([starts, ends], axis=1), arcs


def flown_clearance_m(waypoints: FloatArray, circles: FloatArray, turn_radius_m: float) -> float:
    """Exact least distance (m) of the flown path from any circle edge; inf without circles."""
    if len(circles) == 0:
        return math.inf
    segs, arcs = flown_pieces(waypoints, turn_radius_m)
    c = circles[:, :2][None]
    a, b = segs[:, None, 0], segs[:, None, 1]
    d = b - a
    dd = np.maximum(np.einsum("sij,sij->si", d, d), 1e-18)
    t = np.clip(np.einsum("smj,smj->sm", c - a, np.broadcast_to(d, (len(segs), len(circles), 2))) / dd, 0, 1)
    best = float((np.hypot(*(a + t[..., None] * d - c).transpose(2, 0, 1)) - circles[:, 2]).min())
    if len(arcs):
        o, p0, p1 = arcs[:, None, 0], arcs[:, None, 1], arcs[:, None, 2]
        rel = c - o
        s = np.sign(_cross(p0 - o, p1 - o))
        inside = (_cross(p0 - o, rel) * s >= 0) & (_cross(rel, p1 - o) * s >= 0)
        radial = np.abs(np.hypot(rel[..., 0], rel[..., 1]) - turn_radius_m)
        ends = np.minimum(np.hypot(*(c - p0).transpose(2, 0, 1)), np.hypot(*(c - p1).transpose(2, 0, 1)))
        best = min(best, float((np.where(inside, radial, ends) - circles[:, 2]).min()))
    return best


def min_clearance_m(routes: Sequence[FloatArray], circles: FloatArray, turn_radius_m: float) -> float:
    """Least clearance (m) from any circle edge along the flown routes; inf without obstacles."""
    if len(circles) == 0 or not routes:
        return math.inf
    return min(flown_clearance_m(w, circles, turn_radius_m) for w in routes)


def synchronised_positions(routes: Sequence[FloatArray], turn_radius_m: float, step_m: float) -> FloatArray:
    """(samples x UAVs x 2) positions on a common arc-length grid (same start, same speed)."""
    paths = [FlownPath(np.asarray(w, dtype=float), turn_radius_m) for w in routes]
    longest = max(p.length_m for p in paths)
    s = np.linspace(0.0, longest, max(2, math.ceil(longest / step_m) + 1))
    return np.stack([p.at(s) for p in paths], axis=1)


def _segment_min(r0: FloatArray, r1: FloatArray) -> FloatArray:
    """Least |r| on each segment r0 -> r1 (relative positions between two samples)."""
    d = r1 - r0
    dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-18)
    t = np.clip(-np.einsum("ij,ij->i", r0, d) / dd, 0.0, 1.0)
    return np.hypot(*(r0 + t[:, None] * d).T)


def pair_separations(
    routes: Sequence[FloatArray], turn_radius_m: float, step_m: float, within_m: float
) -> tuple[FloatArray, FloatArray]:
    """UAV pairs (k x 2) that come within `within_m` at a sample, and each one's least distance.

    Between two samples the relative position is taken as linear (each UAV is off its chord
    by at most step^2 / 8R, 4 cm for 10 m steps at R = 300 m), so the least distance is the
    closest point of a segment, not just the closest sample.
    """
    if len(routes) < 2:
        return np.zeros((0, 2), dtype=int), np.zeros(0)
    pos = synchronised_positions(routes, turn_radius_m, step_m)
    n_s, n_u = pos.shape[:2]
    lift = np.repeat(np.arange(n_s, dtype=float) * 4.0 * within_m, n_u)[:, None]
    pts = np.hstack([pos.reshape(-1, 2), lift])
    hits = cKDTree(pts).query_pairs(within_m, output_type="ndarray")
    if len(hits) == 0:
        return np.zeros((0, 2), dtype=int), np.zeros(0)
    k, a, b = hits[:, 0] // n_u, hits[:, 0] % n_u, hits[:, 1] % n_u
    best = np.full(len(hits), np.inf)
    for lo, hi in ((k - 1, k), (k, k + 1)):
        lo, hi = np.clip(lo, 0, n_s - 1), np.clip(hi, 0, n_s - 1)
        seg = _segment_min(pos[lo, a] - pos[lo, b], pos[hi, a] - pos[hi, b])
        best = np.minimum(best, seg)
    key = np.minimum(a, b).astype(np.int64) * n_u + np.maximum(a, b)
    uniq, inv = np.unique(key, return_inverse=True)
    least = np.full(len(uniq), np.inf)
    np.minimum.at(least, inv.reshape(-1), best)
    return np.stack([uniq // n_u, uniq % n_u], axis=1), least


def close_pairs(
    routes: Sequence[FloatArray], turn_radius_m: float, step_m: float, within_m: float
) -> tuple[FloatArray, FloatArray]:
    """UAV index pairs (k x 2) that come closer than within_m while flying together, and how close."""
    pairs, least = pair_separations(routes, turn_radius_m, step_m, within_m + step_m)
    return pairs[least < within_m], least[least < within_m]


def min_separation_m(
    routes: Sequence[FloatArray], turn_radius_m: float, step_m: float = 10.0, near_m: float = 120.0
) -> float:
    """Least distance (m) between two UAVs flying their routes together; inf for fewer than two.

    Pairs closer than near_m are found with a k-d tree over (x, y, time); when no pair ever
    comes that close, the minimum over samples is computed pair by pair.
    """
    if len(routes) < 2:
        return math.inf
    _, least = pair_separations(routes, turn_radius_m, step_m, near_m)
    if len(least):
        return float(least.min())
    pos = synchronised_positions(routes, turn_radius_m, step_m)  # nobody within near_m: any pair
    best = math.inf
    for i in range(pos.shape[1] - 1):
        d = np.hypot(*(pos[:, i + 1 :, :] - pos[:, i : i + 1, :]).transpose(2, 0, 1))
        best = min(best, float(d.min()))
    return best
