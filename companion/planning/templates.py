"""Route templates: the heading sequence of a synchronised route, its leg bounds and its LP.

A template leaves along the UAV's heading h, passes the key headings phi + 90*s, phi,
phi - 90*s (a transit heading phi with a lateral excursion to side s) and arrives along the
formation heading g; each change of heading is split into equal turns of at most beta_max.
For fixed headings the route's requirements are linear in the leg lengths (routes.py), so a
template is solved by a two-equation LP (`shortest_legs`) and lengthened along a `spreads`
vector that adds length without moving the end.

A start heading a hair past a 90-degree excursion (h = g + 0.01 deg, the excursion to the
side that turns 90.01 deg) would cost that side one more turn, so noise in h would decide the
excursion side. The *bent* variant turns by exactly beta_max onto a slightly tilted
excursion leg instead; its two excursion legs are then not exactly opposite, and the extra
length is spread over them and one more leg (`spreads`), which the caller checks for slack.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from itertools import pairwise

import numpy as np

from companion.planning.geometry import unit
from companion.planning.types import FloatArray, Kinematics

BEND_MAX_DEG = 15.0  # largest overshoot of a whole number of max turns that a bent template absorbs


@dataclass(frozen=True, slots=True)
class Template:
    """A heading sequence with its leg bounds; never mutated (templates are cached)."""

    headings: FloatArray  # (m + 1,) compass heading of each leg
    turns_deg: FloatArray  # (m,) unsigned turn at each corner
    lower_m: FloatArray  # (m + 1,) shortest allowed leg
    cut_m: float  # polyline length minus flown length
    name: str
    ux: tuple[float, ...] = ()  # unit vectors of the legs, as plain floats for the scalar LP
    uy: tuple[float, ...] = ()
    # per metre of extra length, what each leg gains (sums to 1, moves the end by 0); the first
    # whose negative entries the legs' slack covers is used
    spreads: tuple[tuple[float, ...], ...] = ()
    first_free: bool = True  # the first leg may take excess (it is not nearly parallel to the last)
    # the LP's fixed part, once per template: sum of u * lower per axis, and every pair of legs
    # that can be the free pair (not parallel) as (j, k, det, ux[j], uy[j], ux[k], uy[k])
    low_x: float = 0.0
    low_y: float = 0.0
    pairs: tuple[tuple[int, int, float, float, float, float, float], ...] = ()
    units: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))  # legs' unit vectors, (m + 1, 2)

    @property
    def turn_count(self) -> int:
        return len(self.turns_deg)


def wrap1(a: float) -> float:
    """geometry.wrap_deg for one float, without numpy (this runs many times per plan)."""
    return 180.0 - (180.0 - a) % 360.0


def _steps(a: float, b: float, max_turn_deg: float) -> int:
    diff = wrap1(b - a)
    return 0 if abs(diff) < 1e-9 else math.ceil(abs(diff) / max_turn_deg - 1e-9)


def _chain(a: float, b: float, max_turn_deg: float) -> list[float]:
    """Headings after a, ending at b, in equal steps of at most max_turn_deg (shorter way round)."""
    diff = wrap1(b - a)
    steps = _steps(a, b, max_turn_deg)
    return [a + diff * (k + 1) / steps for k in range(steps)]


def _bend(a: float, b: float, max_turn_deg: float) -> float:
    """b, or the heading a whole number of max turns from a toward b when b lies up to
    BEND_MAX_DEG beyond it (which would cost one more turn)."""
    diff = wrap1(b - a)
    k = math.floor(abs(diff) / max_turn_deg)
    if k >= 1 and abs(diff) - k * max_turn_deg <= BEND_MAX_DEG and _steps(a, b, max_turn_deg) > k:
        return a + math.copysign(k * max_turn_deg, diff)
    return b


def keys(h: float, g: float, phi: float, side: float, max_turn_deg: float, bent: bool = False) -> list[float]:
    """Key headings of a (phi, side) route: start, excursion out, transit, excursion back, arrival."""
    out, back = phi + 90.0 * side, phi - 90.0 * side
    if bent:
        out, back = _bend(h, out, max_turn_deg), _bend(g, back, max_turn_deg)
    return [h, out, phi, back, g]


@lru_cache(maxsize=4096)
def turn_count(h: float, g: float, phi: float, side: float, max_turn_deg: float, bent: bool = False) -> int:
    """Turns of a (phi, side) route; cached, since a swarm's routes share h, g and most phi."""
    return sum(_steps(a, b, max_turn_deg) for a, b in pairwise(keys(h, g, phi, side, max_turn_deg, bent)))


def snap(angle: float, to: float) -> float:
    """`to` if the two headings differ by less than the smallest turn we fly, else `angle`."""
    return to if abs(wrap1(angle - to)) < 1e-3 else angle


def _spreads(
    headings: list[float], ux: tuple[float, ...], uy: tuple[float, ...], o: int, b: int
) -> list[tuple[float, ...]]:
    """Ways to add 1 m without moving the end: half to each excursion leg when they are opposite,
    else the excursion legs and one more leg (latest first), solved for zero net displacement."""
    m = len(headings)
    if abs(wrap1(headings[o] - headings[b] + 180.0)) < 1e-9:
        v = [0.0] * m
        v[o] = v[b] = 0.5
        return [tuple(v)]
    out = []
    for c in reversed(range(m)):
        if c in (o, b):
            continue
        mat = np.array([[ux[o], ux[b], ux[c]], [uy[o], uy[b], uy[c]], [1.0, 1.0, 1.0]])
        if abs(np.linalg.det(mat)) < 1e-9:
            continue
        sol = np.linalg.solve(mat, np.array([0.0, 0.0, 1.0]))
        v = [0.0] * m
        v[o], v[b], v[c] = (float(x) for x in sol)
        out.append(tuple(v))
    return out


@lru_cache(maxsize=4096)
def template(h: float, g: float, phi: float, side: float, kin: Kinematics, bent: bool = False) -> Template:
    """The heading sequence of a (phi, side) route and its leg bounds; cached, since a swarm
    shares headings and most transit candidates."""
    seq = [h]
    marks: list[int] = []
    for a, b in pairwise(keys(h, g, phi, side, kin.max_turn_deg, bent)):
        seq += _chain(a, b, kin.max_turn_deg)
        marks.append(len(seq) - 1)
    headings = [a % 360.0 for a in seq]
    turns = [abs(wrap1(b - a)) for a, b in pairwise(headings)]
    radius = kin.turn_radius_m
    tangent = [radius * math.tan(math.radians(b) / 2.0) for b in turns]
    lower = [max(kin.min_leg_m, a + b) for a, b in zip([0.0, *tangent], [*tangent, 0.0], strict=True)]
    lower[0] = tangent[0] if tangent else 0.0
    lower[-1] = tangent[-1] if tangent else 0.0
    cut = sum(2.0 * t - radius * math.radians(b) for t, b in zip(tangent, turns, strict=True))
    name = f"phi={phi % 360:.1f} side={side:+.0f}" + (" bent" if bent else "")
    # extra length goes to the last legs on the two excursion headings: late in the route, so UAVs
    # starting together (a launch) stay in trail on a common prefix and part in nested paths
    out_leg = max(i for i, a in enumerate(headings) if abs(wrap1(a - headings[marks[0]])) < 1e-6)
    back_leg = max(i for i, a in enumerate(headings) if abs(wrap1(a - headings[marks[2]])) < 1e-6)
    ux = tuple(math.sin(math.radians(a)) for a in headings)
    uy = tuple(math.cos(math.radians(a)) for a in headings)
    spreads = tuple(_spreads(headings, ux, uy, out_leg, back_leg))
    first_free = abs(wrap1(headings[0] - headings[-1])) > BEND_MAX_DEG or len(headings) < 3
    arrays = np.array(headings), np.array(turns), np.array(lower)
    low_x = sum(a * b for a, b in zip(ux, lower, strict=True))
    low_y = sum(a * b for a, b in zip(uy, lower, strict=True))
    pairs = tuple(
        (j, k, det, ux[j], uy[j], ux[k], uy[k])
        for j in range(len(ux))
        for k in range(j + 1, len(ux))
        if abs(det := ux[j] * uy[k] - uy[j] * ux[k]) > 1e-9
    )
    u = unit(arrays[0])
    u.flags.writeable = False  # shared by every route of the template
    return Template(*arrays, cut, name, ux, uy, spreads, first_free, low_x, low_y, pairs, u)


def shortest_legs(tpl: Template, disp: FloatArray) -> FloatArray | None:
    """Leg lengths of the shortest polyline with the template's headings and net displacement.

    A two-equation LP in the excess x = legs - lower >= 0; its optimum is at a vertex with two
    free legs, so every pair is solved (Cramer) and the feasible one with the least excess wins.
    A first leg nearly parallel to the last (a start a few degrees off the formation heading)
    stays at its bound unless nothing else fits: with h == g the two are a face of the optimum
    and the later leg takes the excess; with noise in h the first leg would win by centimetres
    and the UAV would fly on along its noisy heading instead of turning with its neighbours.
    """
    legs = _vertex(tpl, disp, 0 if tpl.first_free else 1)
    return _vertex(tpl, disp, 0) if legs is None and not tpl.first_free else legs


def _vertex(tpl: Template, disp: FloatArray, first: int) -> FloatArray | None:
    """The least-excess vertex with free legs from index `first` on (see shortest_legs)."""
    rx = float(disp[0]) - tpl.low_x
    ry = float(disp[1]) - tpl.low_y
    tol = 1e-9 * (1.0 + math.hypot(float(disp[0]), float(disp[1])))
    best: tuple[float, int, int, float, float] | None = None
    for j, k, det, uxj, uyj, uxk, uyk in tpl.pairs:
        if j < first:
            continue
        xj = (rx * uyk - ry * uxk) / det
        xk = (uxj * ry - uyj * rx) / det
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


def spread_for(tpl: Template, legs: FloatArray, extra_m: float) -> FloatArray | None:
    """What each leg gains to make the route extra_m longer with the same end, or None when the
    legs that must shorten (bent templates) have too little slack above their bounds. The
    tolerance absorbs rounding only (1e-9 m, where rounding at kilometre lengths is 1e-12 m),
    so no leg ends below its bound by more than route_violations allows."""
    slack = legs - tpl.lower_m
    tol = 1e-9
    for v in tpl.spreads:
        add = extra_m * np.asarray(v)
        if np.all(slack + add >= -tol):
            return add
    return np.zeros(len(legs)) if abs(extra_m) <= tol else None


def clear_template_cache() -> None:
    """Forget cached route templates and turn counts (benchmarks time planning without the
    caches' help)."""
    template.cache_clear()
    turn_count.cache_clear()
