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
from companion.planning.obstacles.paths import drop_collinear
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
_CANDIDATES = [(same, out, *setup) for same in (True, False) for setup in _SETUPS for out in (False, True)]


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
    handoffs: dict[bool, tuple[list[FloatArray], FloatArray, FloatArray]] = {}
    for same_time, outward, stretch, side, lateral in _CANDIDATES:
        if same_time not in handoffs:
            transit = [frame.to_local(p) for p in _handoff(paths, kin, same_time)]
            offsets = np.array([flown_length(p, kin.turn_radius_m) for p in transit])
            handoffs[same_time] = (transit, offsets, frame.to_travel(np.array([p[-1] for p in transit])))
        transit, offsets, exits = handoffs[same_time]
        span = float(exits[:, 1].max() - exits[:, 1].min())
        y = (ref_y, float(exits[:, 1].max()) + span, float(exits[:, 1].min()) - span)[side]
        try:
            tails, common = _reform(exits, heading, reform, kin, offsets, y, frame, stretch, lateral, outward)
        except RouteInfeasible as exc:
            notes.append(f"re-forming {stretch}x downstream: {exc}")
            continue
        routes = [_join(t, tail, kin) for t, tail in zip(transit, tails, strict=True)]
        wps = [r.waypoints for r in routes]
        # the crossing is verified up to its exit line; what follows is checked here
        after = [frame.to_local(p[-1:]) for p in paths]
        legs = [np.vstack([a, t[-1:]]) for a, t in zip(after, transit, strict=True) if _moved(a[0], t[-1])]
        clear_ok = _clear(legs, [t.waypoints for t in tails], circles, kin, safety_m)
        _, closest = close_pairs(wps, kin.turn_radius_m, 2.0 * step_m, safety_m)
        if clear_ok and len(closest) == 0:
            return routes, common, min_separation_m(wps, kin.turn_radius_m, 2.0 * step_m), offsets, notes
        sep = float(closest.min()) if len(closest) else min_separation_m(wps, kin.turn_radius_m, 2.0 * step_m)
        score = (clear_ok, sep)
        if best is None or score > best[0]:
            best = (score, routes, common, sep, offsets)
    if best is None:
        raise AvoidanceInfeasible("; ".join(notes) or "no re-forming route")
    _, routes, common, sep, offsets = best
    notes.append("no re-forming set-up kept every safety distance; the closest is reported")
    return routes, common, sep, offsets, notes


def _moved(a: FloatArray, b: FloatArray) -> bool:
    return bool(np.hypot(*(b - a)) > 1e-6)


def _clear(
    legs: list[FloatArray],
    tails: list[FloatArray],
    circles: FloatArray,
    kin: Kinematics,
    safety_m: float,
) -> bool:
    """True when the hand-over legs and the flown tails keep safety_m from every obstacle."""
    pts = np.vstack([*legs, *tails])
    lo, hi = pts.min(axis=0), pts.max(axis=0)  # flown arcs stay inside their corners
    gap = np.hypot(*np.maximum(np.maximum(lo - circles[:, :2], circles[:, :2] - hi), 0.0).T)
    near = circles[gap < circles[:, 2] + safety_m]
    if len(near) == 0:
        return True
    return min_clearance_m([*legs, *tails], near, kin.turn_radius_m) >= safety_m - 1e-6


def _handoff(paths: list[FloatArray], kin: Kinematics, same_time: bool) -> list[FloatArray]:
    """Transit paths (travel frame) ending where re-forming starts.

    same_time: every UAV flies on along +x until all have flown the longest transit, so all
    hand over at the same moment; the re-forming tails then differ little and move together.
    """
    out = [p.copy() for p in paths]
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
