"""One command planned for the whole swarm from exact poses: what a complete member computes and
what `swarm plan` previews, so the two cannot differ.

A formation command (assemble, switch, a drop's re-form) takes slots, the adaptive forward
distance D, heading and excursion sides from the planner's `plan_formation`; the routes are
then planned for that agreed estimate (`member_routes`), which a member that adopted someone
else's estimate can also do for itself alone. `avoid` goes through the obstacle planner.

Every route is flown on past its slot by a settling leg of `SETTLE_M`, so the aircraft is
established on its slot line before the formation counts as formed; the mission then goes on
along the slot line (`companion.flight.mission_points`). Routes are checked for separation
as flown, settling leg included; pairs closer than the safety distance plus a tracking
margin are put on altitude layers for the transit and the settling leg, apart vertically
while they are close (`companion.planning.separation.altitude_layers`).

With a geofence, a plan whose route of any member leaves it as flown (turn arcs and settling
leg included) or whose altitude (formation altitude plus layer) is outside its band is refused
with `FenceRefused`, naming the aircraft and where: every complete member and `swarm plan`
plan through `plan_swarm`, so they refuse alike (`companion.planning.fence`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from companion.net.commands import Avoid, Formation, Geofence, LaunchOrder, Setup
from companion.planning.fence import FenceZone
from companion.planning.formations import FormationSpec, slot_offsets, to_plane
from companion.planning.geometry import unit
from companion.planning.obstacles.avoidance import AvoidancePlan, plan_avoidance
from companion.planning.obstacles.model import Area, Circle
from companion.planning.plan import FormationPlan, mean_heading_deg, plan_formation
from companion.planning.routes import plan_synchronised_routes
from companion.planning.separation import (
    VERTICAL_MIN_M,
    ClimbOut,
    Separation,
    altitude_layers,
    layer_offset_m,
    route_separation,
)
from companion.planning.types import FloatArray, Kinematics, Pose, Route
from companion.rounds import Estimate

SETTLE_M = 300.0
# Every pose and target of one plan lies within this distance of each other: a fixed-wing
# formation's work is kilometres, and the planner's time grows with the routes' length, so a
# pose or point from a bad clock or a typo (1e6 m blocks a companion for seconds) is refused.
MAX_PLAN_SPAN_M = 50_000.0
TRACKING_MARGIN_M = 40.0  # routes are planned this much further apart than the safety distance


def formation_spec(formation: Formation) -> FormationSpec:
    """The planning core's slot geometry of a command's formation."""
    offsets = tuple((float(a), float(b)) for a, b in (formation.offsets or ()))
    return FormationSpec(formation.shape, formation.spacing_m, formation.half_angle_deg, offsets)


@dataclass(frozen=True, slots=True)
class Task:
    """What a command asks the planner, beside the poses: the formation to end in, how the
    aircraft fly, the separation to keep, and (assembly) where and when they leave."""

    formation: Formation
    kin: Kinematics
    safe_distance_m: float = 50.0
    vertical_separation_m: float = VERTICAL_MIN_M  # or this far apart vertically (the layers)
    reference_xy: tuple[float, float] | None = None  # assembly: the formation's slot 0 here
    launch: LaunchOrder | None = None  # assembly: launch order and interval
    avoid: Avoid | None = None  # an obstacle crossing
    geofence: Geofence | None = None  # routes must stay inside it
    altitude_m: float = 300.0  # formation altitude above home (the fence's altitude check)

    @property
    def spec(self) -> FormationSpec:
        return formation_spec(self.formation)

    def offsets_m(self, ids: list[int]) -> list[float]:
        """Length committed before each member's route starts: launch delay * V (0 unless assembling)."""
        if self.launch is None:
            return [0.0] * len(ids)
        return [self.launch.order.index(i) * self.launch.interval_s * self.kin.speed_mps for i in ids]


def fence_of(setup: Setup | None) -> dict[str, Any]:
    """The Task fields (`geofence`, `altitude_m`) of a command setup's geofence; none without one."""
    if setup is None or setup.geofence is None:
        return {}
    if setup.altitude_m is None:
        raise ValueError("a geofence needs the formation altitude (altitude_m) in the command's setup")
    return {"geofence": setup.geofence, "altitude_m": setup.altitude_m}


class FenceRefused(ValueError):
    """A plan refused because a route leaves the geofence; the message names aircraft and place."""


@dataclass(frozen=True, slots=True)
class SwarmRoutes:
    """Every member's route (member order = ids), flown on by `settle_m`, its slot and layer."""

    ids: list[int]
    routes: list[Route]  # as planned, ending at the slot
    slots_xy: FloatArray  # where each route ends
    heading_deg: float
    layers: list[int]
    offsets_m: list[float]
    settle_m: float = SETTLE_M
    notes: tuple[str, ...] = ()  # what the layer assignment could not do (pairs left short)
    short: int = 0  # pairs the layers leave closer than the vertical minimum in their conflict

    @property
    def common_length_m(self) -> float:
        """Every member's committed length plus its route (equal for all: synchronised)."""
        return self.offsets_m[0] + self.routes[0].length_m if self.routes else 0.0

    def flown(self, k: int) -> Route:
        """Member k's route with its settling leg: what its mission flies."""
        return extended(self.routes[k], self.settle_m * unit(self.heading_deg))

    def settled_slot(self, k: int) -> FloatArray:
        return self.slots_xy[k] + self.settle_m * unit(self.heading_deg)


@dataclass(frozen=True, slots=True)
class SwarmPlan:
    """A command's plan: the estimate members agree on, every route, and the planner's figures."""

    estimate: Estimate
    routes: SwarmRoutes
    separation: Separation
    formation: FormationPlan | None = None
    avoidance: AvoidancePlan | None = None


def formation_heading_deg(task: Task, poses: dict[int, Pose]) -> float:
    """The formation's heading, else the swarm's circular mean heading to the whole degree: a
    formation flown on by telemetry a few hundredths of a degree off must not tilt the next one
    (30 km of slot line at 0.03 deg is 16 m), and every member, and the preview, round alike."""
    if task.formation.heading_deg is not None:
        return task.formation.heading_deg % 360.0
    if task.reference_xy is not None and task.launch is not None:
        return task.launch.heading_deg % 360.0  # an assembly flies on the launch heading
    return float(round(mean_heading_deg([p.heading_deg for p in poses.values()])) % 360)


def plan_swarm(task: Task, poses: dict[int, Pose], complete: bool = True) -> SwarmPlan:
    """Plan the command for every member in `poses` (ValueError, RouteInfeasible or
    AvoidanceInfeasible when it cannot be planned, with the reason)."""
    check_span(task, poses)
    plan = (
        _plan_avoid(task, poses, complete)
        if task.avoid is not None
        else _plan_formation(task, poses, complete)
    )
    check_fence(task, plan.routes)
    return plan


def check_span(task: Task, poses: dict[int, Pose]) -> None:
    """ValueError unless every pose and target of the plan (the assembly point, the avoidance
    area's corners) is finite and all lie within `MAX_PLAN_SPAN_M` of each other."""
    points = [(p.x_m, p.y_m) for p in poses.values()]
    if task.reference_xy is not None:
        points.append(task.reference_xy)
    if task.avoid is not None:
        area = task.avoid.area
        (cx, cy), half = area.center, (area.length_m / 2.0, area.width_m / 2.0)
        points += [(cx - half[0], cy - half[1]), (cx + half[0], cy + half[1])]
    xy = np.asarray(points, dtype=float).reshape(-1, 2)
    if not np.isfinite(xy).all():
        raise ValueError("a pose or target of the plan is not a finite position")
    span = float(np.hypot(*(xy.max(axis=0) - xy.min(axis=0)))) if len(xy) else 0.0
    if span > MAX_PLAN_SPAN_M:
        raise ValueError(
            f"the poses and targets of the plan span {span / 1000.0:.0f} km; "
            f"the planner plans within {MAX_PLAN_SPAN_M / 1000.0:.0f} km"
        )


def check_fence(task: Task, routes: SwarmRoutes) -> None:
    """FenceRefused when a member's route as flown (arcs, settling leg) leaves the task's
    geofence (shrunk by its margin) or its altitude is outside the fence's band."""
    fence = task.geofence
    if fence is None:
        return
    circle = None if fence.circle is None else (fence.circle.center, fence.circle.radius_m)
    zone = FenceZone.of(fence.polygon, circle, fence.min_alt_m, fence.max_alt_m, fence.margin_m)
    for k, aircraft_id in enumerate(routes.ids):
        alt_m = task.altitude_m + layer_offset_m(routes.layers[k])
        problem = zone.altitude_problem(alt_m)
        if problem:
            raise FenceRefused(f"route of aircraft {aircraft_id} leaves the geofence: altitude {problem}")
        out = zone.first_outside(routes.flown(k).waypoints, task.kin.turn_radius_m)
        if out is not None:
            where = f"({out[0]:.0f}, {out[1]:.0f})"
            raise FenceRefused(f"route of aircraft {aircraft_id} leaves the geofence at {where}")


def _plan_formation(task: Task, poses: dict[int, Pose], complete: bool) -> SwarmPlan:
    ids = sorted(poses)
    fp = plan_formation(
        ids,
        [poses[i] for i in ids],
        task.spec,
        task.kin,
        heading_deg=formation_heading_deg(task, poses),
        assignment=task.formation.assignment,
        reference_xy=None if task.reference_xy is None else np.asarray(task.reference_xy, dtype=float),
        offsets_m=task.offsets_m(ids),
        safe_distance_m=task.safe_distance_m,
        vertical_separation_m=task.vertical_separation_m,
        assign_layers=False,
    )
    rel = to_plane(slot_offsets(task.spec, len(ids)), fp.heading_deg)
    ref = np.mean([u.target.xy - rel[u.slot] for u in fp.uavs], axis=0)
    est = Estimate(
        ref, fp.heading_deg, fp.forward_m, fp.common_length_m, {u.id: u.slot for u in fp.uavs}, complete
    )
    if fp.sides is not None:  # the sides the planner chose to keep routes apart
        est.sides = {u.id: float(v) for u, v in zip(fp.uavs, fp.sides, strict=True)}
    routes, separation = member_routes(task, est, poses)
    if routes.short and climb_out(task, routes.offsets_m) is not None:
        est, routes, separation = _climb_out_order(task, est, poses, (routes, separation))
    est.layers = dict(zip(routes.ids, routes.layers, strict=True))
    return SwarmPlan(est, routes, separation, formation=fp)


def alternating_orders(rel: FloatArray, heading_deg: float) -> list[list[int]]:
    """Slot orders for a launch (the k-th launched takes slot order[k]) in which consecutive
    launches take slots on opposite sides of the formation's centre line wherever the slots
    allow: by along offset (both ways), each next slot the first of the rest on the other side
    (a slot on the line counts as either), and the slot index order and its reverse."""
    lateral = np.sign(np.round(rel @ unit(heading_deg + 90.0), 6))
    along = rel @ unit(heading_deg)
    out: list[list[int]] = []
    for key in (-along, along):
        rest = [int(k) for k in np.argsort(key, kind="stable")]
        order: list[int] = []
        while rest:
            side = lateral[order[-1]] if order else 0.0
            pick = next((k for k in rest if side == 0.0 or lateral[k] != side), rest[0])
            order.append(pick)
            rest.remove(pick)
        out.append(order)
    n = len(rel)
    return [*out, list(range(n)), list(range(n))[::-1]]


def _climb_out_order(
    task: Task, est: Estimate, poses: dict[int, Pose], planned: tuple[SwarmRoutes, Separation]
) -> tuple[Estimate, SwarmRoutes, Separation]:
    """An assembly whose climb-out leaves pairs closer than the vertical minimum: aircraft
    launched one interval apart climb too close together for any layers to part them (one
    interval at the climb rate), so where their routes meet in the climb the launch order must
    change. The `alternating_orders` are tried; the plan with the fewest pairs left short, then
    the shortest common length, is flown (the planner's own order first on ties)."""
    assert task.launch is not None
    launched = [i for i in task.launch.order if i in est.slots]
    rel = to_plane(slot_offsets(task.spec, len(est.slots)), est.heading_deg)
    best = (planned[0].short, planned[0].common_length_m, est, *planned)
    for order in alternating_orders(rel, est.heading_deg):
        slots = {i: order[k] for k, i in enumerate(launched)}
        trial = Estimate(est.reference_xy, est.heading_deg, est.forward_m, 0.0, slots, est.complete)
        routes, separation = member_routes(task, trial, poses)
        trial.common_length_m = routes.common_length_m
        if (routes.short, routes.common_length_m) < best[:2]:
            best = (routes.short, routes.common_length_m, trial, routes, separation)
    return best[2], best[3], best[4]


def member_routes(
    task: Task, est: Estimate, poses: dict[int, Pose], only: int | None = None
) -> tuple[SwarmRoutes, Separation]:
    """Every member's route for `est`, and altitude layers (the estimate's if it has them).

    With `only` and an estimate that carries every member's layer (an agreed plan), just that
    member's route is planned, to exactly the agreed common length: peers' poses as this
    member knows them may be stale, and must not change its length or layers.
    """
    ids = [i for i in sorted(est.slots) if i in poses]
    if only is not None and est.layers and all(i in est.layers for i in est.slots):
        ids = [only]
    rel = to_plane(slot_offsets(task.spec, len(est.slots)), est.heading_deg)
    slot_xy = np.array([est.reference_xy + rel[est.slots[i]] for i in ids])
    targets = [Pose(float(x), float(y), est.heading_deg) for x, y in slot_xy]
    starts = [poses[i] for i in ids]
    offsets = task.offsets_m(ids)
    if est.sides and all(i in est.sides for i in ids):
        sides = [est.sides[i] for i in ids]
    else:  # excursions outward from the formation centre cross fewer routes (the planner's default)
        sides = np.sign((slot_xy - slot_xy.mean(axis=0)) @ unit(est.heading_deg + 90.0)).tolist()
    sync = plan_synchronised_routes(starts, targets, task.kin, offsets, sides=sides)
    if est.common_length_m > sync.common_length_m + 1e-6:
        margin = est.common_length_m - float((sync.needs_m + np.asarray(offsets)).max())
        sync = plan_synchronised_routes(starts, targets, task.kin, offsets, margin_m=margin, sides=sides)
    planned = SwarmRoutes(ids, list(sync.routes), slot_xy, est.heading_deg, [0] * len(ids), offsets)
    separation = _separation(task, planned)
    notes: tuple[str, ...] = ()
    short = 0
    if est.layers and all(i in est.layers for i in ids):
        layers = [est.layers[i] for i in ids]
    else:  # from where each member is now: a layer it cannot reach in time keeps no one apart
        alts = [p.alt_offset_m for p in starts]
        climb = climb_out(task, offsets)
        vmin = task.vertical_separation_m
        assigned = altitude_layers(len(ids), separation.windows, alts, vertical_min_m=vmin, climb_out=climb)
        layers, notes, short = assigned.layers, tuple(assigned.notes(ids)), len(assigned.short)
    routes = SwarmRoutes(
        ids, planned.routes, slot_xy, est.heading_deg, layers, offsets, notes=notes, short=short
    )
    return routes, separation


def climb_out(task: Task, offsets_m: list[float]) -> ClimbOut | None:
    """An assembly's climb-out from the catapult (each member from its launch, the offsets'
    delays after the plan starts), when the launch says how high the formation flies."""
    launch = task.launch
    if launch is None or launch.climb_m is None:
        return None
    return ClimbOut(tuple(o / task.kin.speed_mps for o in offsets_m), -launch.climb_m)


def _separation(task: Task, routes: SwarmRoutes) -> Separation:
    """Separation of the routes as flown, settling leg included, against safety + tracking margin."""
    flown = [routes.flown(k) for k in range(len(routes.ids))]
    start_s = np.asarray(routes.offsets_m) / task.kin.speed_mps
    threshold = task.safe_distance_m + TRACKING_MARGIN_M
    return route_separation(flown, task.kin.turn_radius_m, task.kin.speed_mps, threshold, start_s=start_s)


def _plan_avoid(task: Task, poses: dict[int, Pose], complete: bool) -> SwarmPlan:
    ids = sorted(poses)
    avoid = task.avoid
    assert avoid is not None
    plan = plan_avoidance(
        [poses[i] for i in ids],
        Area(avoid.area.center, avoid.area.length_m, avoid.area.width_m),
        [Circle(o.center, o.radius_m) for o in avoid.obstacles],
        task.spec,
        task.kin,
        spacing_m=task.formation.spacing_m,
        safety_m=task.safe_distance_m,
        heading_deg=formation_heading_deg(task, poses),
    )
    ends = np.array([r.waypoints[-1] for r in plan.routes], dtype=float)
    last = plan.routes[0].waypoints[-1] - plan.routes[0].waypoints[-2]
    heading = float(np.degrees(np.arctan2(last[0], last[1])) % 360.0)
    routes = SwarmRoutes(
        ids, list(plan.routes), ends, heading, [0] * len(ids), [0.0] * len(ids), settle_m=0.0
    )
    slots = {i: k for k, i in enumerate(ids)}
    est = Estimate(np.zeros(2), heading, 0.0, plan.common_length_m, slots, complete)
    separation = Separation(plan.min_separation_m, None, 0.0)
    return SwarmPlan(est, routes, separation, avoidance=plan)


def extended(route: Route, ahead_xy: FloatArray) -> Route:
    """The route with its last leg lengthened straight on by `ahead_xy`."""
    w = np.array(route.waypoints, dtype=float)
    w[-1] = w[-1] + ahead_xy
    return Route(w, route.length_m + float(np.hypot(*ahead_xy)), dict(route.meta))
