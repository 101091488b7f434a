"""Separation along planned routes flown at constant speed, and altitude layers that resolve conflicts.

Each UAV flies its route at speed V starting at its own start time (a launch delay; before it
the UAV is not airborne and is left out) and after arrival continues straight on the formation
heading. The minimum horizontal distance over all pairs and sampled times is the reported
separation; every pair closer than the safety distance is a conflict, with the time window it
is that close in. Only the pairs a spatial index per time slice says can come that close, or
as close as the least distance, are compared sample by sample (`near_pairs`): the same figures
as over all pairs, in time about linear in the swarm's size.

Conflicting pairs are put on altitude layers (`altitude_layers`) so that they are vertically
apart over the whole window, given where each aircraft starts and how fast it really changes
altitude (`altitude_profile`): an aircraft cannot be on its layer the moment the plan starts.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from companion.planning.geometry import FlownPaths
from companion.planning.near_pairs import compared_pairs
from companion.planning.types import FloatArray, Route

LAYER_STEP_M = 45.0  # between layers: 0, +45, -45, +90, ... (one step is more than VERTICAL_MIN_M)
# A conflicting pair must be this far apart vertically while horizontally in conflict: the
# separation rule's vertical minimum (scenario `aircraft.vertical_separation_m`, default 30 m;
# the paper's targets, the fault tests' invariant). Layers are LAYER_STEP_M apart, so a minimum
# above that is met only by layers two or more steps apart.
VERTICAL_MIN_M = 30.0
# The altitude model of the autopilot stepping its demand at a waypoint (docs/planning.md):
CLIMB_MPS = 3.0  # rate planned with: TECS clips its demand at 4 m/s; the airframe sinks ~3 m/s at idle
ALT_TIME_CONST_S = 5.0  # TECS's altitude time constant: the last metres are a first-order approach
ALT_LAG_S = 1.5  # from the new demand to the aircraft's altitude starting to move (pitch response)
# The climb-out from a catapult (docs/planning.md, "Climb-out"): TECS climbs at its 4 m/s clip
# after the take-off's first 30 m; the rates the planner checks the vertical distances at, the
# same for every aircraft of a swarm (one airframe), the least distance over them counting.
CLIMB_OUT_RATES_MPS = (3.5, 4.0)
ALT_SNAP_M = 5.0  # a start this close to a layer is on it: MAVLink quantisation, a few m of tracking
ROUNDING_M = 1e-6  # vertical distances this close count as equal (floating-point rounding)
LAYER_NODE_BUDGET = 10_000  # search nodes per assignment (<= ~30 ms): bounds planning time on every member

Pair = tuple[int, int]
Window = tuple[float, float]  # first and last sample time (s from the plan start) of a conflict


@dataclass(frozen=True, slots=True)
class Separation:
    """Minimum horizontal distance (m) between any two airborne UAVs, which pair and when (s);
    every pair closer than the threshold, and per pair its conflict window."""

    min_m: float
    pair: tuple[int, int] | None
    time_s: float
    conflicts: list[Pair] = field(default_factory=list)
    windows: dict[Pair, Window] = field(default_factory=dict)


def positions_over_time(
    routes: Sequence[Route], turn_radius_m: float, speed_mps: float, times_s: FloatArray, start_s: FloatArray
) -> FloatArray:
    """(n x T x 2) positions; NaN where a UAV has not started yet. All routes in one pass
    (`FlownPaths`): per route, the numpy calls on a few pieces cost more than the samples."""
    start = np.asarray(start_s, dtype=float)
    s = speed_mps * (np.asarray(times_s, dtype=float)[None, :] - start[:, None])
    out = FlownPaths([r.waypoints for r in routes], turn_radius_m).at(s)
    out[~(s >= 0)] = np.nan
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
    # only the pairs that can come that close (a spatial index per time slice), then exactly
    cand = compared_pairs(p, safe_distance_m, speed_mps * step_s)
    a, b = cand[:, 0], cand[:, 1]
    d = np.hypot(p[b, :, 0] - p[a, :, 0], p[b, :, 1] - p[a, :, 1])
    d = np.where(np.isnan(d), np.inf, d)  # (pairs x T)
    per_pair = d.min(axis=1)
    windows: dict[Pair, Window] = {}
    for c in np.flatnonzero(per_pair < safe_distance_m):
        close = np.flatnonzero(d[c] < safe_distance_m)
        windows[(int(a[c]), int(b[c]))] = (float(times[close[0]]), float(times[close[-1]]))
    if len(cand) == 0 or not np.isfinite(per_pair.min()):  # never two airborne at once
        return Separation(np.inf, (0, 1), 0.0)
    q = int(np.argmin(per_pair))  # the first of equals: the lowest pair, as over all pairs
    pair, when = (int(a[q]), int(b[q])), float(times[int(np.argmin(d[q]))])
    return Separation(float(per_pair[q]), pair, when, list(windows), windows)


def layer_offset_m(layer: int) -> float:
    """Altitude offset of a layer: 0, +45, -45, +90, -90, ... metres."""
    return LAYER_STEP_M * ((layer + 1) // 2) * (1 if layer % 2 else -1)


def snap_altitude_m(alt_m: float) -> float:
    """An altitude within `ALT_SNAP_M` of a layer's offset is that offset (else unchanged)."""
    on = LAYER_STEP_M * round(alt_m / LAYER_STEP_M)
    return float(on) if abs(alt_m - on) <= ALT_SNAP_M else float(alt_m)


def altitude_profile(
    t_s: FloatArray | float,
    start_m: FloatArray | float,
    target_m: FloatArray | float,
    lag_s: float = ALT_LAG_S,
    climb_mps: float = CLIMB_MPS,
) -> FloatArray:
    """Altitude t_s after the demand steps from start_m to target_m (arrays broadcast): held for
    `lag_s`, then a climb or sink at `climb_mps` until within climb_mps * tau of the target, then
    the first-order approach with tau = `ALT_TIME_CONST_S` (TECS demands clip(error / tau, +-rate))."""
    t = np.maximum(np.asarray(t_s, dtype=float) - lag_s, 0.0)
    target = np.asarray(target_m, dtype=float)
    start = np.asarray(start_m, dtype=float)
    size = np.abs(target - start)
    knee = climb_mps * ALT_TIME_CONST_S
    ramp_s = np.maximum(size - knee, 0.0) / climb_mps
    tail = np.minimum(size, knee) * np.exp(-np.maximum(t - ramp_s, 0.0) / ALT_TIME_CONST_S)
    out: FloatArray = target - np.sign(target - start) * np.where(t < ramp_s, size - climb_mps * t, tail)
    return out


@dataclass(frozen=True, slots=True)
class ClimbOut:
    """An assembly's climb-out: aircraft i leaves the catapult `start_s[i]` after the plan
    starts, `from_m` (negative: the formation altitude above the catapult) below the formation
    altitude, and climbs to its layer at one of `rates_mps` (the same for all)."""

    start_s: tuple[float, ...]
    from_m: float
    rates_mps: tuple[float, ...] = CLIMB_OUT_RATES_MPS


def _vertical_m(
    t_s: FloatArray,
    sides: tuple[NDArray[np.int_], NDArray[np.int_]],
    start: Sequence[float],
    offsets: FloatArray,
    climb: ClimbOut | None,
) -> FloatArray:
    """(layers x layers x samples) vertical distance of each sample's aircraft `sides[0]` on a
    layer and `sides[1]` on a layer at the sample times `t_s`."""
    if climb is None:
        ha, hb = (altitude_profile(t_s, np.asarray(start)[i], offsets[:, None]) for i in sides)
        out: FloatArray = np.abs(ha[:, None, :] - hb[None, :, :])
        return out
    since = [t_s - np.asarray(climb.start_s)[i] for i in sides]
    least = np.full((len(offsets), len(offsets), len(t_s)), np.inf)
    for rate in climb.rates_mps:
        ha, hb = (altitude_profile(dt, climb.from_m, offsets[:, None], climb_mps=rate) for dt in since)
        least = np.minimum(least, np.abs(ha[:, None, :] - hb[None, :, :]))
    return least


@dataclass(frozen=True, slots=True)
class LayerAssignment:
    """A layer per UAV and, per conflicting pair, its least vertical distance over its window."""

    layers: list[int]
    margins_m: dict[Pair, float] = field(default_factory=dict)
    kept: bool = True  # every pair vertical_min_m apart, or as far apart as the climb allows yet
    exhausted: bool = False  # the node budget ran out: the best layers found, not proven best
    vertical_min_m: float = VERTICAL_MIN_M  # the vertical minimum the layers were chosen for

    @property
    def short(self) -> dict[Pair, float]:
        """The pairs closer than `vertical_min_m` vertically at some time in their window."""
        return {p: m for p, m in self.margins_m.items() if m < self.vertical_min_m}

    def notes(self, ids: Sequence[int]) -> list[str]:
        """What the planner's notes say about the layers (nothing when every pair is kept apart)."""
        out = ["altitude layers: the search stopped at its node budget"] if self.exhausted else []
        if self.short:
            pairs = ", ".join(f"{ids[a]} and {ids[b]} {m:.1f} m" for (a, b), m in sorted(self.short.items()))
            why = "as far apart as the climb allows" if self.kept else "no layers keep every pair apart"
            out.append(f"altitude layers: closer than {self.vertical_min_m:g} m vertically ({why}): {pairs}")
        return out


def altitude_layers(
    n: int,
    windows: Mapping[Pair, Window],
    start_alt_m: Sequence[float] | None = None,
    step_s: float = 0.5,
    budget: int = LAYER_NODE_BUDGET,
    vertical_min_m: float = VERTICAL_MIN_M,
    climb_out: ClimbOut | None = None,
) -> LayerAssignment:
    """Layers (0 = the formation altitude) that keep every conflicting pair `vertical_min_m`
    (the scenario's `vertical_separation_m`) apart vertically over its conflict window (times
    from the plan start), each flying `altitude_profile` from its start altitude (m above the
    formation altitude, snapped to a layer within `ALT_SNAP_M`). Where a window starts before
    any layers could have the pair that far apart, the pair must be as far apart as any layers
    could have it then. With `climb_out` (an assembly) every aircraft flies the climb from the
    catapult instead, from its launch; the layers are still preferred by `start_alt_m`.

    A pure function of its arguments, so every member computes the same layers. UAVs in no
    conflict stay on 0. The others prefer the layer nearest their start altitude, then the
    smaller |offset|, then the lower layer index, and are placed largest conflict degree first
    (then index), so a swarm at the formation altitude whose conflicts are late gets the greedy
    colouring 0, +45, -45, ...; the search backtracks where first-fit dead-ends, one connected
    group of conflicts at a time. When no layers keep every pair apart (`kept` False), the
    ones that maximise the least share of that distance (`short` lists the pairs)."""
    start = [snap_altitude_m(a) for a in (start_alt_m if start_alt_m is not None else [0.0] * n)]
    adj: list[set[int]] = [set() for _ in range(n)]
    for a, b in windows:
        adj[a].add(b)
        adj[b].add(a)
    busy = [i for i in range(n) if adj[i]]
    layers = [0] * n
    if not busy:
        return LayerAssignment(layers, vertical_min_m=vertical_min_m)
    offsets = np.array([layer_offset_m(k) for k in range(candidate_layers(adj, start) + 1)])
    # every window's samples side by side (one profile per side for all pairs at once), then the
    # least over each window by segment: (layer of a, layer of b, pair)
    pairs = list(windows)
    times = [np.arange(t0, t1 + step_s / 2.0, step_s) for t0, t1 in windows.values()]
    t = np.concatenate(times)
    counts = [len(x) for x in times]
    sides = (np.repeat([p[0] for p in pairs], counts), np.repeat([p[1] for p in pairs], counts))
    dv = _vertical_m(t, sides, start, offsets, climb_out)
    need = np.minimum(dv.max(axis=(0, 1)), vertical_min_m)  # the minimum, or as far apart as can be yet
    due = need > ROUNDING_M  # (a pair at one altitude before the lag: nothing is due yet)
    got = np.where(due, (dv + ROUNDING_M) / np.where(due, need, 1.0), np.inf)
    cuts = np.cumsum([0] + [len(x) for x in times[:-1]])
    vertical = np.minimum.reduceat(dv, cuts, axis=2)  # least vertical distance per layer pair
    shares = np.minimum(np.minimum.reduceat(got, cuts, axis=2), 1.0)  # the same, as a share of need
    share: dict[Pair, list[list[float]]] = {}
    for q, (a, b) in enumerate(pairs):
        share[(a, b)], share[(b, a)] = shares[:, :, q].tolist(), shares[:, :, q].T.tolist()
    order = sorted(busy, key=lambda i: (-len(adj[i]), i))
    prefs = {
        i: sorted(range(len(offsets)), key=lambda k: (abs(offsets[k] - start[i]), abs(offsets[k]), k))
        for i in busy
    }
    left, kept, exhausted = budget, True, False
    for comp in _components(order, adj):
        search = _Search(comp, prefs, adj, share)
        found = search.first_fit(1.0, left // 2)  # half for the maximin if this fails
        if found is None:
            found, kept = search.maximin(left), False
        left -= search.nodes
        exhausted |= search.exhausted
        for i, k in found.items():
            layers[i] = k
    margins = {(a, b): float(vertical[layers[a], layers[b], q]) for q, (a, b) in enumerate(pairs)}
    return LayerAssignment(layers, margins, kept, exhausted, vertical_min_m)


def candidate_layers(adj: Sequence[set[int]], start_alt_m: Sequence[float]) -> int:
    """The highest layer tried: the largest conflict degree + 1 (a spare beyond what a colouring
    needs), or the layer a conflicting UAV starts nearest to if higher, but never above the number
    of conflicting UAVs (however low a start, say climbing out, no layer goes further away)."""
    busy = [i for i, a in enumerate(adj) if a]
    k = [round(start_alt_m[i] / LAYER_STEP_M) for i in busy]
    nearest = max(2 * j - 1 if j > 0 else -2 * j for j in k)
    return min(max(max(len(adj[i]) for i in busy) + 1, nearest), len(busy))


def _components(order: list[int], adj: list[set[int]]) -> list[list[int]]:
    """The conflict graph's connected components, each in `order` (searched independently)."""
    seen: set[int] = set()
    out = []
    for root in order:
        if root in seen:
            continue
        comp, todo = set(), [root]
        while todo:
            i = todo.pop()
            if i not in comp:
                comp.add(i)
                todo += adj[i] - comp
        seen |= comp
        out.append([i for i in order if i in comp])
    return out


class _Search:
    """Depth-first search over one component's layers, in preference order, counting nodes."""

    def __init__(
        self,
        order: list[int],
        prefs: dict[int, list[int]],
        adj: list[set[int]],
        margin: dict[Pair, list[list[float]]],
    ) -> None:
        rank = {i: r for r, i in enumerate(order)}
        self.order, self.prefs, self.margin = order, prefs, margin
        self.earlier = {i: [j for j in adj[i] if j in rank and rank[j] < rank[i]] for i in order}
        self.nodes, self.exhausted = 0, False
        # no layers keep a pair further apart than its best layer pair: floors above are infeasible
        self.bound = min(
            (max(map(max, margin[(i, j)])) for i in order for j in self.earlier[i]), default=np.inf
        )

    def _fits(self, i: int, k: int, assign: dict[int, int], floor: float) -> bool:
        return all(self.margin[(i, j)][k][assign[j]] >= floor for j in self.earlier[i])

    def first_fit(self, floor: float, budget: int) -> dict[int, int] | None:
        """The first assignment in preference order keeping every pair >= floor apart, or None
        (there is none, or this search's nodes reached `budget`: `exhausted`)."""
        if floor > self.bound:
            return None
        order, pos, d = self.order, [0] * len(self.order), 0
        assign: dict[int, int] = {}
        while 0 <= d < len(order):
            i, prefs = order[d], self.prefs[order[d]]
            while pos[d] < len(prefs):
                k = prefs[pos[d]]
                pos[d] += 1
                self.nodes += 1
                if self.nodes > budget:
                    self.exhausted = True
                    return None
                if self._fits(i, k, assign, floor):
                    assign[i] = k
                    break
            else:  # every layer of i fails: back to the one before
                pos[d], d = 0, d - 1
                if d >= 0:
                    del assign[order[d]]
                continue
            d += 1
        return assign if d == len(order) else None

    def maximin(self, budget: int) -> dict[int, int]:
        """The layers that maximise the least share of the component's pairs (when none keeps them
        all apart): a greedy start, raised by bisecting for the highest floor that still fits,
        each probe with an equal part of the nodes left below `budget` (one that runs out counts
        as not fitting)."""
        best: dict[int, int] = {}
        for i in self.order:
            dist = [
                min((self.margin[(i, j)][k][best[j]] for j in self.earlier[i]), default=np.inf)
                for k in self.prefs[i]
            ]
            best[i] = self.prefs[i][int(np.argmax(dist))]
        value = min(
            (self.margin[(i, j)][best[i]][best[j]] for i in self.order for j in self.earlier[i]),
            default=np.inf,
        )
        floors = sorted(
            {m for i in self.order for j in self.earlier[i] for row in self.margin[(i, j)] for m in row}
        )
        floors = [f for f in floors if value < f <= self.bound and f < 1.0]
        lo, hi = 0, len(floors) - 1
        while lo <= hi:
            mid = (lo + hi) // 2
            probes = math.ceil(math.log2(hi - lo + 2))  # bisection steps still to come, this one included
            found = self.first_fit(floors[mid], self.nodes + max(budget - self.nodes, 0) // probes)
            if found is None:
                hi = mid - 1
            else:
                best, lo = found, mid + 1
        return best
