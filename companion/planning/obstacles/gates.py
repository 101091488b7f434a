"""Gates: the free passages between neighbouring obstacles, from a triangulation of the centres.

The paper joins every pair of centres and erases crossing segments (a greedy triangulation);
a Delaunay triangulation gives the same kind of non-crossing gate set in O(m log m). A gate
is the part of a centre-to-centre segment outside both discs and inside the area (the edge
of the area bounds hull gates). A gate crossed by a third obstacle is blocked (paper Alg. 2).
Hull edges whose outward normal faces upstream (-x in the travel frame) are entry gates, the
ones facing downstream exit gates: the paper's SECP split by the mid line between the
extreme centres. Collinear centres (including two obstacles) have no triangles: each gap
between neighbours along the line is both an entry and an exit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import Delaunay, cKDTree

from companion.planning.obstacles.model import Scene
from companion.planning.types import FloatArray

IntArray = NDArray[np.int_]
BoolArray = NDArray[np.bool_]

# A hull edge within this angle of the travel direction is a side edge, neither entry nor exit.
# Noise in the start headings turns the travel frame (their mean) by up to the noise, 3 deg in
# the tests, and must not make an edge along the flight (Table 3's y = 3000 edge) an entry;
# the paper's scenes have no other hull edge closer to the flight than 7.1 deg.
SIDE_EDGE_DEG = 3.5


@dataclass(frozen=True, slots=True)
class GateSet:
    """Gates of one scene (travel frame). Arrays are indexed by gate number."""

    ends: IntArray  # (g x 2): obstacle indices (into Scene.relevant) of each gate
    free: FloatArray  # (g x 2 x 2): the free part's two end points
    free_length_m: FloatArray  # (g,), 0 for a blocked gate
    entry: BoolArray  # (g,)
    exit: BoolArray  # (g,)
    triangles: list[tuple[int, int, int]] = field(default_factory=list)  # gate numbers per triangle

    @property
    def midpoints(self) -> FloatArray:
        return self.free.mean(axis=1)

    def __len__(self) -> int:
        return len(self.free_length_m)


def _clip_params(p: FloatArray, q: FloatArray, scene: Scene) -> tuple[FloatArray, FloatArray]:
    """Liang-Barsky: the parameter range [t0, t1] of segments p->q inside the area box."""
    d = q - p
    t0 = np.zeros(len(p))
    t1 = np.ones(len(p))
    lo = np.array([scene.x_min_m, scene.y_min_m])
    hi = np.array([scene.x_max_m, scene.y_max_m])
    for k in range(2):
        with np.errstate(divide="ignore", invalid="ignore"):
            a = (lo[k] - p[:, k]) / d[:, k]
            b = (hi[k] - p[:, k]) / d[:, k]
        par = np.abs(d[:, k]) < 1e-12
        inside = (p[:, k] >= lo[k]) & (p[:, k] <= hi[k])
        enter = np.where(par, np.where(inside, 0.0, np.inf), np.minimum(a, b))
        leave = np.where(par, np.where(inside, 1.0, -np.inf), np.maximum(a, b))
        t0 = np.maximum(t0, enter)
        t1 = np.minimum(t1, leave)
    return t0, t1


def _blocked_by_third(free: FloatArray, ends: IntArray, circles: FloatArray) -> BoolArray:
    """True where a circle other than the gate's own two cuts the gate's free part.

    Candidates come from a k-d tree (centres within half the gate plus the largest radius of
    its midpoint), so the test costs O(gates x neighbours), not O(gates x obstacles).
    """
    a, b = free[:, 0], free[:, 1]
    mid, half = (a + b) / 2.0, np.hypot(*(b - a).T) / 2.0
    near = cKDTree(circles[:, :2]).query_ball_point(mid, half + circles[:, 2].max())
    gate = np.repeat(np.arange(len(free)), [len(n) for n in near])
    circ = np.fromiter((c for n in near for c in n), dtype=int, count=len(gate))
    keep = (circ != ends[gate, 0]) & (circ != ends[gate, 1])
    gate, circ = gate[keep], circ[keep]
    d = b[gate] - a[gate]
    dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-12)
    rel = circles[circ, :2] - a[gate]
    t = np.clip(np.einsum("ij,ij->i", rel, d) / dd, 0.0, 1.0)
    dist = np.hypot(*(a[gate] + t[:, None] * d - circles[circ, :2]).T)
    out = np.zeros(len(free), dtype=bool)
    out[gate[dist < circles[circ, 2]]] = True
    return out


def _free_parts(ends: IntArray, scene: Scene) -> tuple[FloatArray, FloatArray]:
    """Free part (end points) and free length of each centre-to-centre segment."""
    circ = scene.relevant
    if len(ends) == 0:
        return np.zeros((0, 2, 2)), np.zeros(0)
    p, q = circ[ends[:, 0], :2], circ[ends[:, 1], :2]
    dist = np.hypot(*(q - p).T)
    t0, t1 = _clip_params(p, q, scene)
    t0 = np.maximum(t0, circ[ends[:, 0], 2] / dist)
    t1 = np.minimum(t1, 1.0 - circ[ends[:, 1], 2] / dist)
    length = np.maximum(t1 - t0, 0.0) * dist
    t0 = np.clip(t0, 0.0, 1.0)  # an empty free part (length 0) still gets finite end points
    t1 = np.clip(np.maximum(t1, t0), 0.0, 1.0)
    free = np.stack([p + t0[:, None] * (q - p), p + t1[:, None] * (q - p)], axis=1)
    blocked = _blocked_by_third(free, ends, circ) if len(circ) > 2 else np.zeros(len(ends), bool)
    return free, np.where(blocked, 0.0, length)


def _collinear(centres: FloatArray) -> bool:
    if len(centres) < 3:
        return True
    s = np.linalg.svd(centres - centres.mean(axis=0), compute_uv=False)
    return bool(s[1] <= 1e-9 * max(s[0], 1.0))


def _line_gates(scene: Scene) -> GateSet:
    """Collinear centres: gaps between neighbours along the line, each an entry and an exit."""
    c = scene.relevant[:, :2]
    if len(c) < 2:
        z = np.zeros(0, dtype=bool)
        return GateSet(np.zeros((0, 2), int), np.zeros((0, 2, 2)), np.zeros(0), z, z)
    axis = np.linalg.svd(c - c.mean(axis=0))[2][0]
    order = np.argsort(c @ axis)
    ends = np.stack([order[:-1], order[1:]], axis=1)
    free, length = _free_parts(ends, scene)
    # a line along the travel axis (within SIDE_EDGE_DEG) has no passage across it
    crosses = np.abs(axis[1]) > np.sin(np.radians(SIDE_EDGE_DEG))
    flag = np.full(len(ends), crosses)
    return GateSet(ends, free, length, flag, flag.copy())


def build_gates(scene: Scene) -> GateSet:
    """Delaunay gates of the relevant obstacles, with their free lengths and entry/exit flags."""
    c = scene.relevant[:, :2]
    if _collinear(c):
        return _line_gates(scene)
    tri = Delaunay(c)
    simp = tri.simplices
    edges = np.sort(np.concatenate([simp[:, [0, 1]], simp[:, [1, 2]], simp[:, [2, 0]]]), axis=1)
    ends, inverse = np.unique(edges, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    nt = len(simp)
    triangles = [(int(inverse[t]), int(inverse[nt + t]), int(inverse[2 * nt + t])) for t in range(nt)]
    # hull edges appear in exactly one triangle; the third vertex lies inside
    count = np.bincount(inverse, minlength=len(ends))
    third = np.zeros(len(ends), dtype=int)
    for k, (a, b) in enumerate(((0, 1), (1, 2), (2, 0))):
        opposite = 3 - a - b
        third[inverse[k * nt : (k + 1) * nt]] = simp[:, opposite]
    d = c[ends[:, 1]] - c[ends[:, 0]]
    normal = np.stack([d[:, 1], -d[:, 0]], axis=1)
    inward = c[third] - c[ends[:, 0]]
    normal *= -np.sign(np.einsum("ij,ij->i", normal, inward))[:, None]
    nx = normal[:, 0] / np.maximum(np.hypot(*normal.T), 1e-12)
    hull = count == 1
    free, length = _free_parts(ends, scene)
    side = np.sin(np.radians(SIDE_EDGE_DEG))
    return GateSet(ends, free, length, hull & (nx < -side), hull & (nx > side), triangles)
