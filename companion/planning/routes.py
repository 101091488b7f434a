"""Time-synchronised local routes: every UAV flies the same flown length C to its formation waypoint.

A route is a heading sequence with leg lengths. It leaves along the UAV's heading h and arrives
along the formation heading g; between them it passes the key headings phi + 90*s, phi, phi - 90*s
(a transit heading phi with a lateral excursion to side s, the paper's four-turn design when
h = g = phi), each change of heading split into turns of at most beta_max. For a fixed heading
sequence the requirements are linear in the leg lengths l_j:

    sum_j l_j u_j = target - start            (net displacement, 2 equations)
    sum_j l_j - sum_corners cut(beta) = L     (flown length with arcs, cut = 2R tan(b/2) - R b)
    l_first >= t_1, l_last >= t_m, interior l_j >= d_s = 2R tan(beta_max/2)

The shortest feasible L is a two-equation linear programme solved exactly by enumerating its
vertices (pairs of free legs); longer L adds equal length to the last legs on the two opposite
excursion headings, which changes nothing else. The common length C is the longest need (with
the committed offsets) plus a margin; each UAV then takes the template with the common number
of turns where it can.
The printed eq. 12-13 of the paper do not close and are not used (see docs/method.md).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from itertools import combinations, pairwise

import numpy as np
from numpy.typing import NDArray

from companion.planning.geometry import flown_length, signed_turns_deg, unit, wrap_deg
from companion.planning.types import FloatArray, Kinematics, Pose, Route


class RouteInfeasible(ValueError):
    """No route satisfies the constraints for one UAV; names the UAV (0-based index) and why."""

    def __init__(self, uav_index: int, reason: str) -> None:
        super().__init__(f"UAV index {uav_index}: {reason}")
        self.uav_index = uav_index
        self.reason = reason


@dataclass(frozen=True, slots=True)
class SyncPlan:
    """Routes of equal flown length (offset included) and the common length C, metres."""

    routes: list[Route]
    common_length_m: float
    needs_m: FloatArray = field(default_factory=lambda: np.zeros(0))


@dataclass(frozen=True, slots=True)
class _Template:
    headings: FloatArray  # (m + 1,) compass heading of each leg
    turns_deg: FloatArray  # (m,) unsigned turn at each corner
    lower_m: FloatArray  # (m + 1,) shortest allowed leg
    cut_m: float  # polyline length minus flown length
    stretch: tuple[int, int]  # the two opposite excursion legs that absorb extra length
    name: str
    ux: tuple[float, ...] = ()  # unit vectors of the legs, as plain floats for the scalar LP
    uy: tuple[float, ...] = ()

    @property
    def turn_count(self) -> int:
        return len(self.turns_deg)


def _wrap(a: float) -> float:
    """wrap_deg for one float, without numpy (this runs many times per plan)."""
    return 180.0 - (180.0 - a) % 360.0


def _steps(a: float, b: float, max_turn_deg: float) -> int:
    diff = _wrap(b - a)
    return 0 if abs(diff) < 1e-9 else math.ceil(abs(diff) / max_turn_deg - 1e-9)


def _chain(a: float, b: float, max_turn_deg: float) -> list[float]:
    """Headings after a, ending at b, in equal steps of at most max_turn_deg (shorter way round)."""
    diff = _wrap(b - a)
    steps = _steps(a, b, max_turn_deg)
    return [a + diff * (k + 1) / steps for k in range(steps)]


def _keys(h: float, g: float, phi: float, side: float) -> list[float]:
    return [h, phi + 90.0 * side, phi, phi - 90.0 * side, g]


def _turn_count(h: float, g: float, phi: float, side: float, max_turn_deg: float) -> int:
    return sum(_steps(a, b, max_turn_deg) for a, b in pairwise(_keys(h, g, phi, side)))


@lru_cache(maxsize=64)
def _pairs(legs: int) -> NDArray[np.int_]:
    return np.array(list(combinations(range(legs), 2)))


def _snap(angle: float, to: float) -> float:
    """`to` if the two headings differ by less than the smallest turn we fly, else `angle`."""
    return to if abs(_wrap(angle - to)) < 1e-3 else angle


@lru_cache(maxsize=4096)
def _template(h: float, g: float, phi: float, side: float, kin: Kinematics) -> _Template:
    """The heading sequence of a (phi, side) route and its leg bounds; cached, since a swarm
    shares headings and most transit candidates (templates are never mutated)."""
    seq = [h]
    marks: list[int] = []
    for a, b in pairwise(_keys(h, g, phi, side)):
        seq += _chain(a, b, kin.max_turn_deg)
        marks.append(len(seq) - 1)
    headings = [a % 360.0 for a in seq]
    turns = [abs(_wrap(b - a)) for a, b in pairwise(headings)]
    radius = kin.turn_radius_m
    tangent = [radius * math.tan(math.radians(b) / 2.0) for b in turns]
    lower = [max(kin.min_leg_m, a + b) for a, b in zip([0.0, *tangent], [*tangent, 0.0], strict=True)]
    lower[0] = tangent[0] if tangent else 0.0
    lower[-1] = tangent[-1] if tangent else 0.0
    cut = sum(2.0 * t - radius * math.radians(b) for t, b in zip(tangent, turns, strict=True))
    name = f"phi={phi % 360:.1f} side={side:+.0f}"
    # extra length goes to the last legs on the two excursion headings: late in the route, so UAVs
    # starting together (a launch) stay in trail on a common prefix and part in nested paths
    out_leg = max(i for i, a in enumerate(headings) if abs(_wrap(a - headings[marks[0]])) < 1e-6)
    back_leg = max(i for i, a in enumerate(headings) if abs(_wrap(a - headings[marks[2]])) < 1e-6)
    ux = tuple(math.sin(math.radians(a)) for a in headings)
    uy = tuple(math.cos(math.radians(a)) for a in headings)
    arrays = np.array(headings), np.array(turns), np.array(lower)
    return _Template(*arrays, cut, (out_leg, back_leg), name, ux, uy)


def _shortest_legs(tpl: _Template, disp: FloatArray) -> FloatArray | None:
    """Leg lengths of the shortest polyline with the template's headings and net displacement.

    A two-equation LP in the excess x = legs - lower >= 0; its optimum is at a vertex with two
    free legs, so every pair is solved (Cramer) and the feasible one with the least excess wins.
    """
    ux, uy = tpl.ux, tpl.uy
    low = tpl.lower_m.tolist()
    rx = float(disp[0]) - sum(a * b for a, b in zip(ux, low, strict=True))
    ry = float(disp[1]) - sum(a * b for a, b in zip(uy, low, strict=True))
    tol = 1e-9 * (1.0 + math.hypot(float(disp[0]), float(disp[1])))
    best: tuple[float, int, int, float, float] | None = None
    m = len(ux)
    for j in range(m):
        for k in range(j + 1, m):
            det = ux[j] * uy[k] - uy[j] * ux[k]
            if abs(det) <= 1e-9:
                continue
            xj = (rx * uy[k] - ry * ux[k]) / det
            xk = (ux[j] * ry - uy[j] * rx) / det
            if xj < -tol or xk < -tol:
                continue
            total = max(xj, 0.0) + max(xk, 0.0)
            # the optimum is often a whole face (parallel legs); take its vertex with the latest free
            # legs, so slack goes to the end of the route and UAVs keep their places while turning
            if best is None or total < best[0] - 1e-6 * (1.0 + best[0]):
                best = (total, j, k, xj, xk)
            elif total <= best[0] + 1e-6 * (1.0 + best[0]) and (k, j) > (best[2], best[1]):
                best = (min(total, best[0]), j, k, xj, xk)
    if best is None:
        return None
    legs = tpl.lower_m.copy()
    legs[best[1]] += max(best[3], 0.0)
    legs[best[2]] += max(best[4], 0.0)
    return legs


_Spec = tuple[int, float, float, float, float]  # (turn count, h, g, phi, side)


def _candidates(
    start: Pose, target: Pose, kin: Kinematics, side: float | None = None, wide: bool = False
) -> list[_Spec]:
    """Template specs in preference order: fewest turns first, transit on the formation heading first.

    The first tier tries the formation heading, the start heading and the bearing to the target;
    `wide` adds 11 more transit headings 30 degrees apart for geometries the first tier misses.
    """
    h, g = start.heading_deg % 360.0, target.heading_deg % 360.0
    dx, dy = target.x_m - start.x_m, target.y_m - start.y_m
    bearing = math.degrees(math.atan2(dx, dy)) if math.hypot(dx, dy) > 1e-6 else g
    gr = math.radians(g)
    lateral = dx * math.cos(gr) - dy * math.sin(gr)  # to the right of the target heading
    first = (1.0 if lateral >= 0 else -1.0) if side is None else (1.0 if side >= 0 else -1.0)
    phis = [g + 30.0 * k for k in range(1, 12)] if wide else [g, h, bearing]
    out: list[_Spec] = []
    seen: set[tuple[float, float]] = set()
    for phi_raw in phis:
        for sd in (first, -first):
            phi = _snap(_snap(phi_raw, h - 90.0 * sd), g + 90.0 * sd)
            key = (round(phi % 360.0, 6), sd)
            if key not in seen:
                seen.add(key)
                out.append((_turn_count(h, g, phi, sd, kin.max_turn_deg), h, g, phi, sd))
    order = sorted(range(len(out)), key=lambda i: (out[i][0], i))
    return [out[i] for i in order]


@dataclass(slots=True)
class _Option:
    tpl: _Template
    legs: FloatArray  # shortest polyline legs
    need_m: float  # shortest flown length


class _UavOptions:
    """One UAV's feasible templates grouped by turn count, solved lazily level by level."""

    def __init__(self, start: Pose, target: Pose, kin: Kinematics, side: float | None = None) -> None:
        self._disp = target.xy - start.xy
        self._kin = kin
        self._by_turns: dict[int, list[_Spec]] = {}
        self._solved: dict[int, list[_Option]] = {}
        self._add(_candidates(start, target, kin, side))
        if self.fewest_turns() is None:  # the first tier misses: widen the transit headings
            self._add(_candidates(start, target, kin, side, wide=True))

    def _add(self, specs: list[_Spec]) -> None:
        for spec in specs:
            self._by_turns.setdefault(spec[0], []).append(spec)
        self._solved.clear()

    def level(self, turns: int) -> list[_Option]:
        """Feasible options with exactly `turns` turns, shortest need first."""
        if turns not in self._solved:
            opts = []
            for _, h, g, phi, sd in self._by_turns.get(turns, []):
                tpl = _template(h, g, phi, sd, self._kin)
                legs = _shortest_legs(tpl, self._disp)
                if legs is not None:
                    opts.append(_Option(tpl, legs, float(legs.sum()) - tpl.cut_m))
            opts.sort(key=lambda o: round(o.need_m, 6))  # stable: ties keep the preferred side
            self._solved[turns] = opts
        return self._solved[turns]

    def fewest_turns(self) -> int | None:
        """The smallest turn count with a feasible route, or None."""
        return next((k for k in sorted(self._by_turns) if self.level(k)), None)

    def all_levels(self) -> list[int]:
        return sorted(self._by_turns)


def shortest_need_m(start: Pose, target: Pose, kin: Kinematics) -> float:
    """Shortest flown length of a constraint-satisfying route (fewest turns); inf if none."""
    opts = _UavOptions(start, target, kin)
    k = opts.fewest_turns()
    return math.inf if k is None else opts.level(k)[0].need_m


def _build(option: _Option, start: Pose, target: Pose, length_m: float, kin: Kinematics) -> Route:
    tpl = option.tpl
    extra = length_m - option.need_m
    legs = option.legs.copy()
    legs[tpl.stretch[0]] += extra / 2.0
    legs[tpl.stretch[1]] += extra / 2.0
    steps = legs[:, None] * unit(tpl.headings)
    wps = np.vstack([start.xy, start.xy + np.cumsum(steps, axis=0)])
    wps[-1] = target.xy
    flown = float(legs.sum()) - tpl.cut_m  # legs respect their bounds by construction (the LP)
    meta: dict[str, object] = {"turns": tpl.turn_count, "template": tpl.name, "extra_m": float(extra)}
    return Route(waypoints=wps, length_m=flown, meta=meta)


def plan_synchronised_routes(
    starts: Sequence[Pose],
    targets: Sequence[Pose],
    kin: Kinematics,
    offsets_m: Sequence[float] | None = None,
    margin_m: float | None = None,
    sides: Sequence[float] | None = None,
) -> SyncPlan:
    """Routes from each start to its target with offsets_m[i] + length_i == C for every UAV.

    offsets_m[i] is length already committed before starts[i] (launch delay * V, or a path flown
    first); margin_m (default d_s / 10) is added to the longest need. sides[i] (+1 right of the
    target heading, -1 left) is the preferred side of UAV i's excursion among equally short
    ones (default: the side of its target). Raises RouteInfeasible.
    """
    n = len(starts)
    if len(targets) != n:
        raise ValueError(f"{n} starts but {len(targets)} targets")
    if n == 0:
        return SyncPlan([], 0.0, np.zeros(0))
    off = np.zeros(n) if offsets_m is None else np.asarray(offsets_m, dtype=float)
    if off.shape != (n,) or not np.all(np.isfinite(off)):
        raise ValueError(f"offsets_m must be {n} finite numbers")
    margin = kin.min_leg_m / 10.0 if margin_m is None else float(margin_m)
    if margin < 0:
        raise ValueError("margin_m must be >= 0")
    pref = [None] * n if sides is None else list(sides)
    if len(pref) != n:
        raise ValueError(f"sides must have {n} entries")
    options = [_UavOptions(s, t, kin, pref[i]) for i, (s, t) in enumerate(zip(starts, targets, strict=True))]
    fewest = [o.fewest_turns() for o in options]
    for i, k in enumerate(fewest):
        if k is None:
            raise RouteInfeasible(i, "no route with turns <= max_turn_deg and legs >= d_s reaches the target")
    levels = [int(k) for k in fewest if k is not None]
    needs = np.array([o.level(k)[0].need_m for o, k in zip(options, levels, strict=True)])
    common = float(np.max(needs + off)) + margin
    common_turns = max(levels)
    routes = []
    for i, opts in enumerate(options):
        budget = common - off[i]
        order = [common_turns] + [k for k in opts.all_levels() if k != common_turns]
        fits = next(([o] for k in order for o in opts.level(k) if o.need_m <= budget + 1e-9), [])
        if not fits:
            raise RouteInfeasible(
                i, f"needs {needs[i]:.1f} m but only {budget:.1f} m is left after its offset"
            )
        route = _build(fits[0], starts[i], targets[i], budget, kin)
        route.meta["offset_m"] = float(off[i])
        routes.append(route)
    return SyncPlan(routes, common, needs)


def route_violations(
    route: Route, start: Pose, target: Pose, kin: Kinematics, tol_m: float = 1e-6
) -> list[str]:
    """What (if anything) breaks the contract: ends, departure/arrival headings, turns, legs, length."""
    w = np.asarray(route.waypoints, dtype=float)
    bad: list[str] = []
    if np.hypot(*(w[0] - start.xy)) > tol_m:
        bad.append("does not start at the start position")
    if np.hypot(*(w[-1] - target.xy)) > tol_m:
        bad.append("does not end at the target")
    legs = np.diff(w, axis=0)
    length = np.hypot(legs[:, 0], legs[:, 1])
    if abs(float(wrap_deg(np.degrees(np.arctan2(*legs[0])) - start.heading_deg))) > 1e-6:
        bad.append("first leg does not leave along the start heading")
    if abs(float(wrap_deg(np.degrees(np.arctan2(*legs[-1])) - target.heading_deg))) > 1e-6:
        bad.append("last leg does not arrive on the target heading")
    turns = np.abs(signed_turns_deg(w))
    if np.any(turns > kin.max_turn_deg + 1e-6):
        bad.append(f"turn of {turns.max():.2f} deg exceeds {kin.max_turn_deg}")
    if len(length) > 2 and np.any(length[1:-1] < kin.min_leg_m - tol_m):
        bad.append(f"interior leg {length[1:-1].min():.2f} m shorter than d_s {kin.min_leg_m:.2f} m")
    try:
        if abs(flown_length(w, kin.turn_radius_m) - route.length_m) > 1e-6 * max(1.0, route.length_m):
            bad.append("length_m is not the flown length")
    except ValueError as exc:
        bad.append(str(exc))
    return bad


def forward_route_exists(start: Pose, target: Pose, kin: Kinematics) -> bool:
    """Whether the forward family (transit on the target heading, one excursion) reaches the target."""
    h, g = start.heading_deg % 360.0, target.heading_deg % 360.0
    disp = target.xy - start.xy
    for side in (1.0, -1.0):
        phi = _snap(_snap(g, h - 90.0 * side), g + 90.0 * side)
        if _shortest_legs(_template(h, g, phi, side, kin), disp) is not None:
            return True
    return False


def min_forward_m(start: Pose, target: Pose, kin: Kinematics) -> float:
    """Smallest D >= 0 with which the forward family reaches `target` moved D along its heading.

    An LP in (excess legs, D): D = 0 if the target is reachable already, else a vertex with D and
    one leg free (Cramer per leg); inf if no D helps.
    """
    h, g = start.heading_deg % 360.0, target.heading_deg % 360.0
    disp = target.xy - start.xy
    gx, gy = math.sin(math.radians(g)), math.cos(math.radians(g))
    best = math.inf
    for side in (1.0, -1.0):
        phi = _snap(_snap(g, h - 90.0 * side), g + 90.0 * side)
        tpl = _template(h, g, phi, side, kin)
        if _shortest_legs(tpl, disp) is not None:
            return 0.0
        u = unit(tpl.headings)
        r = disp - u.T @ tpl.lower_m
        for ux, uy in u:
            det = ux * (-gy) - uy * (-gx)
            if abs(det) <= 1e-9:
                continue
            x = (r[0] * (-gy) - r[1] * (-gx)) / det
            d = (ux * r[1] - uy * r[0]) / det
            if x >= -1e-9 and d >= -1e-9:
                best = min(best, max(d, 0.0))
    return best


def clear_template_cache() -> None:
    """Forget cached route templates (benchmarks time planning without the cache's help)."""
    _template.cache_clear()
