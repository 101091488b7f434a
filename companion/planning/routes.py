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
excursion headings, which changes nothing else (templates.py). The common length C is the
longest need (with the committed offsets) plus a margin; each UAV then takes the template with
the common number of turns where it can.

A swarm that has just flown a formation reports headings a few degrees (or centidegrees) off
the formation heading and positions some metres off its slots. Where the noiseless case is a
tie (both excursion sides as short, h == g), noise must not break it: a start heading just
past a 90-degree excursion gets a bent template (same turn count, templates.py), options
within d_s / 2 of the shortest go in preference order (transit on the formation heading,
preferred side), and a target within STRAIGHT_AHEAD_M of straight ahead counts as ahead.
The printed eq. 12-13 of the paper do not close and are not used (see docs/method.md).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from companion.planning.geometry import flown_length, signed_turns_deg, wrap_deg
from companion.planning.templates import (
    BEND_MAX_DEG,
    Template,
    clear_template_cache,
    shortest_legs,
    snap,
    spread_for,
    template,
    turn_count,
    wrap1,
)
from companion.planning.types import FloatArray, Kinematics, Pose, Route

__all__ = [
    "RouteInfeasible",
    "SyncPlan",
    "clear_template_cache",
    "forward_route_exists",
    "min_forward_m",
    "plan_synchronised_routes",
    "route_violations",
]


TURN_WORTH_CIRCLES = 1.0  # a turn saved is worth at most this many turn circles (2 pi R) of route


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
    # how much farther ahead along their heading the targets (all on one heading) would have to be
    # for every UAV to fly its preferred route (plan.py moves the formation that much forward)
    ahead_m: float = 0.0


STRAIGHT_AHEAD_M = 25.0  # lateral offset of a target still counted as straight ahead (position noise)

_Spec = tuple[int, float, float, float, float, bool]  # (turn count, h, g, phi, side, bent)


def _candidates(
    start: Pose, target: Pose, kin: Kinematics, side: float | None = None, wide: bool = False
) -> list[_Spec]:
    """Template specs in preference order: fewest turns first, transit on the formation heading first.

    The first tier tries the formation heading, the start heading and the bearing to the target;
    `wide` adds 11 more transit headings 30 degrees apart for geometries the first tier misses.
    Where a start heading just past a 90-degree excursion would cost a turn, the bent variant
    (templates.py) comes first, so such noise does not choose the excursion side.
    """
    h, g = start.heading_deg % 360.0, target.heading_deg % 360.0
    dx, dy = target.x_m - start.x_m, target.y_m - start.y_m
    bearing = math.degrees(math.atan2(dx, dy)) if math.hypot(dx, dy) > 1e-6 else g
    gr = math.radians(g)
    lateral = dx * math.cos(gr) - dy * math.sin(gr)  # to the right of the target heading
    # a target about straight ahead (both sides are as short) excurses right, so that position
    # noise does not pick the side
    right = lateral >= -STRAIGHT_AHEAD_M
    first = (1.0 if right else -1.0) if side is None else (1.0 if side >= 0 else -1.0)
    phis = [g + 30.0 * k for k in range(1, 12)] if wide else [g, h, bearing]
    # bent variants only for a start nearly on the formation heading, transit on either heading
    bendable = 0 if wide or abs(wrap1(h - g)) > BEND_MAX_DEG else 2
    out: list[_Spec] = []
    seen: set[tuple[float, float]] = set()
    for j, phi_raw in enumerate(phis):
        for sd in (first, -first):
            phi = snap(snap(phi_raw, h - 90.0 * sd), g + 90.0 * sd)
            key = (round(phi % 360.0, 6), sd)
            if key not in seen:
                seen.add(key)
                turns = turn_count(h, g, phi, sd, kin.max_turn_deg)
                bent = turn_count(h, g, phi, sd, kin.max_turn_deg, bent=True) if j < bendable else turns
                if bent < turns:
                    out.append((bent, h, g, phi, sd, True))
                out.append((turns, h, g, phi, sd, False))
    order = sorted(range(len(out)), key=lambda i: (out[i][0], i))
    return [out[i] for i in order]


@dataclass(slots=True)
class _Option:
    tpl: Template
    legs: FloatArray  # shortest polyline legs
    need_m: float  # shortest flown length
    order: int = 0  # place in the candidate list (preference order)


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
        """Feasible options with exactly `turns` turns, the preferred one first (see _prefer)."""
        if turns not in self._solved:
            opts = []
            for c, (_, h, g, phi, sd, bent) in enumerate(self._by_turns.get(turns, [])):
                tpl = template(h, g, phi, sd, self._kin, bent)
                legs = shortest_legs(tpl, self._disp)
                if legs is not None:
                    opts.append(_Option(tpl, legs, float(legs.sum()) - tpl.cut_m, c))
            opts.sort(key=lambda o: round(o.need_m, 6))  # stable: ties keep the preferred side
            self._solved[turns] = _prefer(opts, self._kin.min_leg_m / 2.0)
        return self._solved[turns]

    def fewest_turns(self) -> int | None:
        """The smallest turn count with a feasible route that is not longer than a route with more
        turns by more than one turn circle (2 pi R) per turn saved; None if no route is feasible.

        Fewer turns is a preference, not worth any length: a start heading a fraction of a degree
        off a key heading gives a template a sliver turn whose only solution pairs two nearly
        opposite legs, each about (lateral residual) / sin(sliver) long, 158 km for 0.3 deg.
        """
        best = [(k, opts[0].need_m) for k in sorted(self._by_turns) if (opts := self.level(k))]
        worth_m = TURN_WORTH_CIRCLES * 2.0 * math.pi * self._kin.turn_radius_m
        for k, need in best:
            if all(need <= other + (more - k) * worth_m for more, other in best if more > k):
                return k
        return None

    def all_levels(self) -> list[int]:
        return sorted(self._by_turns)

    def pick(self, first_level: int, budget_m: float) -> tuple[_Option, FloatArray] | None:
        """The first option (first_level, then the others) that stretches to budget_m exactly."""
        for k in [first_level] + [k for k in self.all_levels() if k != first_level]:
            for o in self.level(k):
                if o.need_m <= budget_m + 1e-9:
                    add = spread_for(o.tpl, o.legs, budget_m - o.need_m)
                    if add is not None:
                        return o, add
        return None

    def ahead_m(self, turns: int, budget_m: float, chosen: _Option, target: Pose) -> float:
        """Least distance the target (and the budget) must move ahead along the target heading for
        the most preferred template of `turns` turns to fit and stretch; 0 if it is flown already
        or moving ahead does not help (within d_s). A bent template needs the room: its excursion
        legs lean forward, so lengthening them must shorten a leg along the formation heading."""
        specs = self._by_turns.get(turns, [])
        if not specs:
            return 0.0
        _, h, g, phi, sd, bent = specs[0]
        tpl = template(h, g, phi, sd, self._kin, bent)
        if chosen.tpl is tpl:
            return 0.0
        step = target.direction

        def fits(x: float) -> bool:
            legs = shortest_legs(tpl, self._disp + x * step)
            if legs is None:
                return False
            spare = budget_m + x - (float(legs.sum()) - tpl.cut_m)
            return spare >= -1e-9 and spread_for(tpl, legs, spare) is not None

        lo, hi = 0.0, self._kin.min_leg_m
        if fits(lo) or not fits(hi):
            return 0.0
        while hi - lo > 0.05:
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if fits(mid) else (mid, hi)
        return hi


def _prefer(opts: list[_Option], tol_m: float) -> list[_Option]:
    """Shortest first, except that the most preferred option (candidate order: transit on the
    formation heading, preferred side) within tol_m of the shortest goes ahead: noise in the
    start makes equally good options differ by centimetres to tens of metres, and that must
    not choose the excursion side or the transit heading (neighbours would cross)."""
    if len(opts) < 2:
        return opts
    head = opts[0]
    near = [o for o in opts if o.need_m <= head.need_m + tol_m]
    best = min(near, key=lambda o: o.order)
    return [best, *(o for o in opts if o is not best)]


def _build(option: _Option, add: FloatArray, start: Pose, target: Pose, extra_m: float) -> Route:
    tpl = option.tpl
    legs = option.legs + add
    steps = legs[:, None] * tpl.units
    wps = np.vstack([start.xy, start.xy + np.cumsum(steps, axis=0)])
    wps[-1] = target.xy
    flown = float(legs.sum()) - tpl.cut_m  # legs respect their bounds by construction (the LP)
    meta: dict[str, object] = {"turns": tpl.turn_count, "template": tpl.name, "extra_m": float(extra_m)}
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
    for i, p in enumerate([*starts, *targets]):
        if not np.all(np.isfinite([p.x_m, p.y_m, p.heading_deg])):
            raise ValueError(f"{'start' if i < n else 'target'} {i % n} is not a finite pose: {p}")
    options = [_UavOptions(s, t, kin, pref[i]) for i, (s, t) in enumerate(zip(starts, targets, strict=True))]
    fewest = [o.fewest_turns() for o in options]
    for i, k in enumerate(fewest):
        if k is None:
            dist = float(np.hypot(*(targets[i].xy - starts[i].xy)))
            raise RouteInfeasible(
                i,
                f"no route with turns <= {kin.max_turn_deg:g} deg and legs >= d_s {kin.min_leg_m:.0f} m "
                f"reaches the target {dist:.0f} m away (heading {starts[i].heading_deg:.2f} -> "
                f"{targets[i].heading_deg:.2f} deg)",
            )
    levels = [int(k) for k in fewest if k is not None]
    needs = np.array([o.level(k)[0].need_m for o, k in zip(options, levels, strict=True)])
    common = float(np.max(needs + off)) + margin
    common_turns = max(levels)
    routes = []
    ahead = 0.0
    for i, opts in enumerate(options):
        budget = common - off[i]
        picked = opts.pick(common_turns, budget)
        if picked is None:
            raise RouteInfeasible(
                i, f"needs {needs[i]:.1f} m but only {budget:.1f} m is left after its offset"
            )
        option, add = picked
        ahead = max(ahead, opts.ahead_m(common_turns, budget, option, targets[i]))
        route = _build(option, add, starts[i], targets[i], budget - option.need_m)
        route.meta["offset_m"] = float(off[i])
        routes.append(route)
    return SyncPlan(routes, common, needs, ahead)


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
        phi = snap(snap(g, h - 90.0 * side), g + 90.0 * side)
        if shortest_legs(template(h, g, phi, side, kin), disp) is not None:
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
        phi = snap(snap(g, h - 90.0 * side), g + 90.0 * side)
        tpl = template(h, g, phi, side, kin)
        if shortest_legs(tpl, disp) is not None:
            return 0.0
        u = tpl.units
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
