"""What a plan run computes: the first estimate from poses, and this aircraft's own route.

Pure planning glue between the agent's rounds and the planning core. Formation commands
(switch, assemble) take their first estimate from the planner's `plan_formation` (slots,
adaptive D, heading); the own route is then planned for the agreed estimate, for every
member so that the common length, the excursion sides and the altitude layers come out the
same on every companion. `avoid` goes through the obstacle planner on the same poses.

Every route is extended by a settling leg of `SETTLE_M` straight on past the slot, so the
aircraft is established on its slot line before the formation counts as formed; the
formation reference moves forward by the same distance for everyone.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from companion.net.commands import Assemble, Avoid, Formation, LaunchOrder, Order
from companion.planning.formations import FormationSpec, slot_offsets, to_plane
from companion.planning.geometry import unit
from companion.planning.obstacles.avoidance import AvoidanceInfeasible, AvoidancePlan, plan_avoidance
from companion.planning.obstacles.model import Area, Circle
from companion.planning.plan import plan_formation
from companion.planning.routes import RouteInfeasible, plan_synchronised_routes
from companion.planning.separation import altitude_layers, route_separation
from companion.planning.types import FloatArray, Kinematics, Pose, Route
from companion.rounds import Estimate, PlanRun

SETTLE_M = 300.0
LAYER_STEP_M = 45.0  # altitude between layers that keep crossing routes apart (>= 30 m even mid-climb)


def _launch(run: PlanRun) -> LaunchOrder:
    launch = run.order.setup.launch if run.order.setup is not None else None
    if launch is None:
        raise ValueError("assemble needs the launch (the scenario's aircraft.launch) in the command's setup")
    return launch


def launch_pose(run: PlanRun) -> Pose:
    """Where an assembly's routes start: the catapult, on the launch heading."""
    launch = _launch(run)
    return Pose(float(launch.point[0]), float(launch.point[1]), float(launch.heading_deg))


def launch_order(run: PlanRun) -> list[int]:
    """Members in launch order."""
    return list(_launch(run).order)


def launch_at_s(run: PlanRun, aircraft_id: int) -> float | None:
    """When `aircraft_id` leaves the catapult in an assembly (None for other commands)."""
    if run.kind != "assemble":
        return None
    return run.plan_at_s + launch_order(run).index(aircraft_id) * _launch(run).interval_s


def launch_offsets_m(run: PlanRun, ids: list[int], speed_mps: float) -> list[float]:
    """Length committed before each member's route starts: launch delay * V (0 unless assembling)."""
    if run.kind != "assemble":
        return [0.0] * len(ids)
    launch = _launch(run)
    return [launch.order.index(i) * launch.interval_s * speed_mps for i in ids]


def layer_offset_m(layer: int) -> float:
    """Altitude offset of a layer: 0, +35, -35, +70, -70, ... metres."""
    return LAYER_STEP_M * ((layer + 1) // 2) * (1 if layer % 2 else -1)


@dataclass(frozen=True, slots=True)
class SwarmRoutes:
    """Every member's route for one agreed estimate (member order = ids)."""

    ids: list[int]
    routes: list[Route]
    slots_xy: FloatArray
    heading_deg: float
    layers: list[int]
    offsets_m: list[float]

    def outcome(self, own_id: int, plan_at_s: float, speed_mps: float) -> PlanOutcome:
        if own_id not in self.ids:
            raise ValueError(f"aircraft {own_id} has no slot in the agreed plan")
        k = self.ids.index(own_id)
        # A route with a committed offset (launch delay * V) starts that much later.
        arrival = plan_at_s + (self.routes[k].length_m + self.offsets_m[k]) / speed_mps
        return PlanOutcome(
            self.routes[k], arrival, self.slots_xy[k], self.heading_deg, layer_offset_m(self.layers[k])
        )


@dataclass(frozen=True, slots=True)
class PlanOutcome:
    route: Route
    arrival_s: float
    slot_xy: FloatArray
    heading_deg: float
    altitude_offset_m: float = 0.0


def formation_spec(formation: Formation) -> FormationSpec:
    """The planning core's slot geometry of a command's formation."""
    offsets = tuple((float(a), float(b)) for a, b in (formation.offsets or ()))
    return FormationSpec(formation.shape, formation.spacing_m, formation.half_angle_deg, offsets)


class PlanExecutor:
    """Creates plan runs and computes their estimates and routes for one companion."""

    def __init__(self, kin: Kinematics, timer: Callable[[], float]) -> None:
        self.kin = kin
        self.timer = timer
        self._poses: dict[int, dict[int, Pose]] = {}  # plan id -> poses the estimate used
        self._planned: dict[int, tuple[dict[str, Any], SwarmRoutes]] = {}  # plan id -> (estimate, routes)

    def new_run(self, *, order: Order, formation: Formation, **kw: Any) -> PlanRun:
        """A run of `order` into `formation` (the command's, or the last one flown for a drop)."""
        return PlanRun(order=order, formation=formation, spec=formation_spec(formation), **kw)

    def first_estimate(self, run: PlanRun, poses: dict[int, Pose], own_id: int, complete: bool) -> str:
        """Plan from the round-0 poses; returns an error text, or "" on success."""
        t = self.timer()
        self._poses[run.plan_id] = dict(poses)
        try:
            if run.kind == "avoid":
                plan = self._avoid(run, poses)
                ids = sorted(poses)
                run.estimate = Estimate(
                    np.zeros(2), 0.0, 0.0, plan.common_length_m, {i: k for k, i in enumerate(ids)}, complete
                )
            else:
                ids = sorted(poses)
                point = run.order.spec.point if isinstance(run.order.spec, Assemble) else None
                fp = plan_formation(
                    ids,
                    [poses[i] for i in ids],
                    run.spec,
                    self.kin,
                    heading_deg=run.formation.heading_deg,
                    assignment=run.formation.assignment,
                    reference_xy=None if point is None else np.asarray(point, dtype=float),
                    offsets_m=launch_offsets_m(run, ids, self.kin.speed_mps),
                )
                rel = to_plane(slot_offsets(run.spec, len(ids)), fp.heading_deg)
                ref = np.mean([u.target.xy - rel[u.slot] for u in fp.uavs], axis=0)
                slots = {u.id: u.slot for u in fp.uavs}
                est = Estimate(ref, fp.heading_deg, fp.forward_m, fp.common_length_m, slots, complete)
                if fp.sides is not None:  # the sides the planner chose to keep routes apart
                    est.sides = {u.id: float(v) for u, v in zip(fp.uavs, fp.sides, strict=True)}
                swarm = self._swarm_routes(run, est, poses)
                est.layers = dict(zip(swarm.ids, swarm.layers, strict=True))
                run.estimate = est
                self._planned[run.plan_id] = (est.to_body(), swarm)
        except (RouteInfeasible, AvoidanceInfeasible, ValueError) as exc:
            return str(exc)
        finally:
            run.planning_ms += (self.timer() - t) * 1e3
        return ""

    def own_route(self, run: PlanRun, own: Pose, own_id: int) -> PlanOutcome | str:
        """This aircraft's route for the agreed estimate, or an error text."""
        est = run.estimate
        assert est is not None
        poses = dict(self._poses.pop(run.plan_id, {}))
        poses[own_id] = own
        planned = self._planned.pop(run.plan_id, None)
        t = self.timer()
        try:
            if run.kind == "avoid":
                return self._own_avoid_route(run, poses, own_id)
            if planned is not None and planned[0] == est.to_body():
                swarm = planned[1]  # the estimate we planned is the one agreed: reuse its routes
            else:
                swarm = self._swarm_routes(run, est, poses, only=own_id)
            return swarm.outcome(own_id, run.plan_at_s, self.kin.speed_mps)
        except (RouteInfeasible, AvoidanceInfeasible, ValueError) as exc:
            return str(exc)
        finally:
            run.planning_ms += (self.timer() - t) * 1e3

    def _swarm_routes(
        self, run: PlanRun, est: Estimate, poses: dict[int, Pose], only: int | None = None
    ) -> SwarmRoutes:
        """Every member's extended route for `est`, and altitude layers (the estimate's if it has them).

        With `only` and an estimate that carries every member's layer (an agreed plan), just that
        member's route is planned, to exactly the agreed common length: peers' poses as this
        member knows them may be stale, and must not change its length or layers.
        """
        ids = [i for i in sorted(est.slots) if i in poses]
        if only is not None and est.layers and all(i in est.layers for i in est.slots):
            ids = [only]
        rel = to_plane(slot_offsets(run.spec, len(est.slots)), est.heading_deg)
        slot_xy = np.array([est.reference_xy + rel[est.slots[i]] for i in ids])
        targets = [Pose(float(x), float(y), est.heading_deg) for x, y in slot_xy]
        starts = [poses[i] for i in ids]
        offsets = launch_offsets_m(run, ids, self.kin.speed_mps)
        if est.sides and all(i in est.sides for i in ids):
            sides = [est.sides[i] for i in ids]
        else:  # excursions outward from the formation centre cross fewer routes (the planner's default)
            sides = np.sign((slot_xy - slot_xy.mean(axis=0)) @ unit(est.heading_deg + 90.0)).tolist()
        sync = plan_synchronised_routes(starts, targets, self.kin, offsets, sides=sides)
        if est.common_length_m > sync.common_length_m + 1e-6:
            margin = est.common_length_m - float((sync.needs_m + np.asarray(offsets)).max())
            sync = plan_synchronised_routes(starts, targets, self.kin, offsets, margin_m=margin, sides=sides)
        ahead = SETTLE_M * unit(est.heading_deg)
        routes = [_extended(r, ahead) for r in sync.routes]
        if est.layers and all(i in est.layers for i in ids):
            layers = [est.layers[i] for i in ids]
        else:
            start_s = np.asarray(offsets) / self.kin.speed_mps
            sep = route_separation(
                routes, self.kin.turn_radius_m, self.kin.speed_mps, 2.0 * LAYER_STEP_M, start_s=start_s
            )
            layers = altitude_layers(len(ids), sep.conflicts) if sep.conflicts else [0] * len(ids)
        return SwarmRoutes(ids, routes, slot_xy + ahead, est.heading_deg, layers, offsets)

    def _avoid(self, run: PlanRun, poses: dict[int, Pose]) -> AvoidancePlan:
        avoid = run.order.spec
        assert isinstance(avoid, Avoid)
        area = Area(avoid.area.center, avoid.area.length_m, avoid.area.width_m)
        circles = [Circle(o.center, o.radius_m) for o in avoid.obstacles]
        ids = sorted(poses)
        return plan_avoidance([poses[i] for i in ids], area, circles, run.spec, self.kin)

    def _own_avoid_route(self, run: PlanRun, poses: dict[int, Pose], own_id: int) -> PlanOutcome:
        plan = self._avoid(run, poses)
        ids = sorted(poses)
        route = plan.routes[ids.index(own_id)]
        arrival = run.plan_at_s + route.length_m / self.kin.speed_mps
        end = np.asarray(route.waypoints[-1], dtype=float)
        legs = np.diff(np.asarray(route.waypoints, dtype=float), axis=0)
        heading = float(np.degrees(np.arctan2(legs[-1][0], legs[-1][1])) % 360.0)
        return PlanOutcome(route, arrival, end, heading)


def _extended(route: Route, ahead_xy: FloatArray) -> Route:
    """The route with its last leg lengthened straight on by `ahead_xy`."""
    w = np.array(route.waypoints, dtype=float)
    w[-1] = w[-1] + ahead_xy
    return Route(w, route.length_m + float(np.hypot(*ahead_xy)), dict(route.meta))
