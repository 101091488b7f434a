"""Which pairs of sampled tracks can come near each other, without comparing every pair at every sample.

Comparing all n (n - 1) / 2 pairs at all T samples grows with n^2 T: 250 aircraft over a
12 km switch are 31 000 pairs at 1 000 samples. Aircraft fly at a bounded speed, so a pair far
apart at one sample stays apart for a while: a KD-tree of the positions every k-th sample (a
slice), queried with the distance wanted plus what two aircraft can close in half a slice,
finds every pair that can be that close at any sample. The caller computes the exact
distances of those pairs only, so its figures are the same as over all pairs.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from companion.planning.types import FloatArray

IntArray = NDArray[np.int_]

# How far two aircraft may close on each other between a slice and a sample next to it: slices
# are as far apart as that allows. Larger: fewer trees, more candidate pairs to check exactly.
SLICE_CLOSING_M = 120.0
_TOL_M = 1e-6  # the tree's distances and the caller's may differ by rounding
# Up to this many pairs (30 aircraft) every pair is compared: a tree per slice costs more than
# all pairs' distances there (docs/performance.md, "Planning at scale").
ALL_PAIRS_MAX = 435


def compared_pairs(tracks: FloatArray, within_m: float, step_m: float) -> IntArray:
    """The pairs (i < j, sorted) to compare sample by sample: every pair of a small swarm (at
    most `ALL_PAIRS_MAX`), else `candidate_pairs`; either gives the same separation figures."""
    n = len(tracks)
    return all_pairs(n) if n * (n - 1) // 2 <= ALL_PAIRS_MAX else candidate_pairs(tracks, within_m, step_m)


def all_pairs(n: int) -> IntArray:
    """Every index pair (i < j) of n tracks, sorted."""
    i, j = np.triu_indices(n, 1)
    return np.stack([i, j], axis=1)


def candidate_pairs(tracks: FloatArray, within_m: float, step_m: float) -> IntArray:
    """Index pairs (i < j, sorted) that include every pair closer than `within_m` at some sample
    and every pair as close as the least distance over all samples (the swarm's separation).

    `tracks` is (n x T x 2), NaN before an aircraft is airborne (then airborne to the end);
    `step_m` bounds how far one aircraft moves from one sample to the next (speed * step).
    """
    n, count = tracks.shape[:2]
    live = ~np.isnan(tracks[:, :, 0])
    first = np.where(live.any(axis=1), live.argmax(axis=1), count)
    k = max(1, int(SLICE_CLOSING_M // max(step_m, 1e-9)))
    half = k // 2  # every sample is at most this many samples from a slice
    slices = np.unique(np.append(np.arange(0, count, k), count - 1))
    # airborne at the slice, or soon enough to be near someone by a sample the slice stands for
    # (held where it takes off: it moves no further than flying would take it)
    trees, least = [], np.inf
    for t in slices:
        members = np.flatnonzero(first <= t + half)
        if len(members) < 2:
            continue
        tree = cKDTree(tracks[members, np.maximum(first[members], t)])
        trees.append((members, tree))
        airborne = first[members] <= t
        if airborne.all():
            least = min(least, _least_m(tree))
        elif airborne.sum() >= 2:
            least = min(least, _least_m(cKDTree(tracks[members[airborne], t])))
    if not np.isfinite(least):  # no slice has two aircraft airborne: keep every pair
        return all_pairs(n)
    radius = max(within_m, least) + 2.0 * half * step_m + _TOL_M
    keys = [np.empty(0, dtype=np.int64)]
    for members, tree in trees:
        pairs = members[tree.query_pairs(radius, output_type="ndarray")]
        keys.append(pairs[:, 0].astype(np.int64) * n + pairs[:, 1])
    unique = np.unique(np.concatenate(keys))
    return np.stack([unique // n, unique % n], axis=1)


def _least_m(tree: cKDTree) -> float:
    """The least distance between two of the tree's points: an upper bound of the separation."""
    return float(tree.query(tree.data, k=2)[0][:, 1].min())
