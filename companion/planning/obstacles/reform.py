"""Re-forming after the crossing: synchronised tails into the target formation, chosen safe.

Each UAV's transit path is its offset for routes.plan_synchronised_routes (equal flown
lengths: synchronised arrival). The tails' turns can bring UAVs together, so a few set-ups
are tried in turn (below) and the first whose full routes keep the safety distance from every
obstacle and between UAVs is taken, else the best one (its figures say so). Handing over at
the same moment (every UAV flies on until all have flown the longest transit) makes the
tails nearly alike, so the swarm re-forms almost as a rigid body: that set-up comes first.
"""

from __future__ import annotations

import numpy as np

from companion.planning.assignment import assign_slots
from companion.planning.formations import FormationSpec, slot_offsets, slot_positions
from companion.planning.geometry import flown_length
from companion.planning.obstacles.clearance import close_pairs, min_clearance_m, min_separation_m
from companion.planning.obstacles.crossing import AvoidanceInfeasible
from companion.planning.obstacles.model import TravelFrame
from companion.planning.obstacles.paths import dogleg, drop_collinear
from companion.planning.routes import RouteInfeasible, plan_synchronised_routes
from companion.planning.types import FloatArray, Kinematics, Pose, Route

# re-forming set-ups tried in turn until one keeps clearance and separation: (distance
# factor, formation laterally at 0 the mean / 1 the high / 2 the low side, slots by lateral
# order instead of the optimal assignment), first handing over at the same moment, then not
_SETUPS = (
    (1.0, 0, False),
    (1.0, 0, True),
    (1.5, 0, False),
    (2.0, 0, False),
    (1.0, 1, False),
    (1.0, 2, False),
)
_CANDIDATES = [
    (same, False, out, *setup) for same in (True, False) for setup in _SETUPS for out in (False, True)
]
_CANDIDATES += [(True, True, out, *setup) for setup in _SETUPS[:2] for out in (False, True)]
_SPREAD = 2.0  # "spread" set-ups first widen the line abreast by this factor after the exit line
_SPREAD_MAX_DEG = 30.0  # gently: neighbours moving apart at <= 30 deg stay >= cos 30 their gap apart


def _reform(
    exits: FloatArray,
    heading: float,
    reform: FormationSpec,
    kin: Kinematics,
    offsets: FloatArray,
    ref_y: float,
    frame: TravelFrame,
    stretch: float,
    lateral_order: bool,
    outward: bool,
) -> tuple[list[Route], float]:
    """Synchronised routes from the exit line into `reform`, offsets = transit lengths."""
    n = len(exits)
    along = slot_offsets(reform, n)[:, 0]
    spread = float(np.max(np.abs(exits[:, 1] - ref_y)))
    depth = float(along.max() - along.min())
    ahead = stretch * max(4.0 * kin.min_leg_m, spread) + depth + float(along.max())
    ref_local = frame.to_local(np.array([[exits[:, 0].max() + ahead, ref_y]]))[0]
    slots = slot_positions(reform, n, ref_local, heading)
    exit_local = frame.to_local(exits)
    if lateral_order:  # k-th UAV from the right takes the k-th slot from the right: no crossing
        slot_of = np.empty(n, dtype=int)
        slot_of[np.argsort(exits[:, 1], kind="stable")] = np.argsort(
            frame.to_travel(slots)[:, 1], kind="stable"
        )
    else:
        slot_of = assign_slots(exit_local, slots)
    starts = [Pose(float(x), float(y), heading) for x, y in exit_local]
    targets = [Pose(float(slots[k, 0]), float(slots[k, 1]), heading) for k in slot_of]
    # outward: excursions away from the formation's centre line (+1 = right of travel), so
    # neighbours on either side never swing across each other
    sides = np.where(exits[:, 1] > ref_y, -1.0, 1.0).tolist() if outward else None
    plan = plan_synchronised_routes(starts, targets, kin, offsets_m=offsets.tolist(), sides=sides)
    return plan.routes, plan.common_length_m


def reform_after_crossing(
    paths: list[FloatArray],
    frame: TravelFrame,
    reform: FormationSpec,
    kin: Kinematics,
    circles: FloatArray,
    ref_y: float,
    safety_m: float,
    step_m: float,
) -> tuple[list[Route], float, float, FloatArray, list[str]]:
    """Full routes (local frame), common length, min separation, transit lengths, notes."""
    heading = frame.heading_deg
    notes: list[str] = []
    best: tuple[tuple[bool, float], list[Route], float, float, FloatArray] | None = None
    handoffs: dict[tuple[bool, bool], tuple[list[FloatArray], FloatArray, FloatArray, list[FloatArray]]] = {}
    for same_time, spread, outward, stretch, side, lateral in _CANDIDATES:
        if (same_time, spread) not in handoffs:
            travel = _handoff(paths, kin, same_time, spread)
            transit = [frame.to_local(p) for p in travel]
            offsets = np.array([flown_length(p, kin.turn_radius_m) for p in transit])
            exits = np.array([p[-1] for p in travel])
            # the crossing is verified up to its exit line; what follows is checked here
            post = [frame.to_local(_after(t, p[-1])) for t, p in zip(travel, paths, strict=True)]
            handoffs[same_time, spread] = (transit, offsets, exits, post)
        transit, offsets, exits, post = handoffs[same_time, spread]
        span = float(exits[:, 1].max() - exits[:, 1].min())
        y = (ref_y, float(exits[:, 1].max()) + span, float(exits[:, 1].min()) - span)[side]
        try:
            tails, common = _reform(exits, heading, reform, kin, offsets, y, frame, stretch, lateral, outward)
        except RouteInfeasible as exc:
            notes.append(f"re-forming {stretch}x downstream: {exc}")
            continue
        routes = [_join(t, tail, kin) for t, tail in zip(transit, tails, strict=True)]
        wps = [r.waypoints for r in routes]
        clear_ok = _clear(
            [p for p in post if len(p) > 1], [t.waypoints for t in tails], circles, kin, safety_m
        )
        _, closest = close_pairs(wps, kin.turn_radius_m, 2.0 * step_m, safety_m)
        if clear_ok and len(closest) == 0:
            return routes, common, min_separation_m(wps, kin.turn_radius_m, 2.0 * step_m), offsets, notes
        sep = float(closest.min()) if len(closest) else min_separation_m(wps, kin.turn_radius_m, 2.0 * step_m)
        score = (clear_ok, sep)
        if best is None or score > best[0]:
            best = (score, routes, common, sep, offsets)
    if best is None:
        more = f" (and {len(notes) - 1} more set-ups)" if len(notes) > 1 else ""
        raise AvoidanceInfeasible(f"no route re-forms the {reform.shape} after the area: {notes[0]}{more}")
    _, routes, common, sep, offsets = best
    notes.append("no re-forming set-up kept every safety distance; the closest is reported")
    return routes, common, sep, offsets, notes


def _after(path: FloatArray, exit_xy: FloatArray) -> FloatArray:
    """The part of a travel-frame path from the crossing's exit point on."""
    return np.vstack([exit_xy, path[path[:, 0] > exit_xy[0] + 1e-6]])


def _spread(paths: list[FloatArray], kin: Kinematics) -> list[FloatArray]:
    """Widen the line abreast at the exit line by _SPREAD around its middle, gently and in order.

    Every UAV starts its dogleg at the exit line; the farther out it is, the farther and
    (never less) steeply it moves out, so neighbours only draw apart.
    """
    ends = np.array([p[-1] for p in paths])
    mid = float(np.mean(ends[:, 1]))
    out = []
    for p, (x, y) in zip(paths, ends, strict=True):
        turns = dogleg(np.array([x, y]), (_SPREAD - 1.0) * (y - mid), kin, _SPREAD_MAX_DEG)
        if len(turns) == 0:
            out.append(p.copy())
            continue
        end = turns[-1] + np.array([kin.min_leg_m, 0.0])
        out.append(drop_collinear(np.vstack([p, turns, end])))
    return out


def _clear(
    post: list[FloatArray],
    tails: list[FloatArray],
    circles: FloatArray,
    kin: Kinematics,
    safety_m: float,
) -> bool:
    """True when the hand-over legs and the flown tails keep safety_m from every obstacle."""
    pts = np.vstack([*post, *tails])
    lo, hi = pts.min(axis=0), pts.max(axis=0)  # flown arcs stay inside their corners
    gap = np.hypot(*np.maximum(np.maximum(lo - circles[:, :2], circles[:, :2] - hi), 0.0).T)
    near = circles[gap < circles[:, 2] + safety_m]
    if len(near) == 0:
        return True
    return min_clearance_m([*post, *tails], near, kin.turn_radius_m) >= safety_m - 1e-6


def _handoff(paths: list[FloatArray], kin: Kinematics, same_time: bool, spread: bool) -> list[FloatArray]:
    """Transit paths (travel frame) ending where re-forming starts.

    same_time: every UAV flies on along +x until all have flown the longest transit, so all
    hand over at the same moment; the re-forming tails then differ little and move together.
    """
    out = _spread(paths, kin) if spread else [p.copy() for p in paths]
    if same_time:
        lengths = np.array([flown_length(p, kin.turn_radius_m) for p in out])
        for p, length in zip(out, lengths, strict=True):
            p[-1, 0] += float(lengths.max() - length)  # the last leg runs along +x
    return out


def _join(transit: FloatArray, tail: Route, kin: Kinematics) -> Route:
    """Transit path + re-forming tail as one route (the joint is straight, so lengths add)."""
    wps = drop_collinear(np.vstack([transit, tail.waypoints[1:]]))
    length = flown_length(wps, kin.turn_radius_m)
    meta: dict[str, object] = dict(tail.meta)
    return Route(waypoints=wps, length_m=length, meta=meta)
