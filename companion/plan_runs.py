"""What a plan run computes: the first estimate from poses, and this aircraft's own route.

Glue between the agent's rounds and `companion.swarm_plan` (the one planning of a command for
the whole swarm, shared with `swarm plan`): a run's order becomes a planning `Task` (the
order's formation, setup kinematics, safety distance and launch), a complete member plans the
swarm from the round-0 poses and flies its own part of that plan; a member that adopted
another's estimate plans its own route for it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from companion.net.commands import Assemble, Avoid, Formation, LaunchOrder, Order
from companion.planning.obstacles.avoidance import AvoidanceInfeasible
from companion.planning.routes import RouteInfeasible
from companion.planning.separation import VERTICAL_MIN_M, layer_offset_m
from companion.planning.types import FloatArray, Kinematics, Pose, Route
from companion.rounds import PlanRun
from companion.shared_work import SharedWork
from companion.swarm_plan import (
    SwarmPlan,
    SwarmRoutes,
    Task,
    check_fence,
    fence_of,
    formation_spec,
    member_routes,
    plan_swarm,
)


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


def launching(run: PlanRun, now_s: float) -> bool:
    """Whether an assembly still has aircraft on the catapult (the last launch, plus one interval
    to climb away): a re-plan then would route them as if airborne and they would never launch."""
    if run.kind != "assemble":
        return False
    launch = _launch(run)
    return now_s < run.plan_at_s + len(launch.order) * launch.interval_s


@dataclass(frozen=True, slots=True)
class PlanOutcome:
    """This aircraft's part of an agreed plan: its route, when it arrives, its slot, how to fly it."""

    route: Route
    arrival_s: float
    slot_xy: FloatArray
    heading_deg: float
    kin: Kinematics
    altitude_offset_m: float = 0.0


def outcome(routes: SwarmRoutes, own_id: int, plan_at_s: float, kin: Kinematics) -> PlanOutcome:
    """Member `own_id`'s part of the routes: flown with its settling leg, arriving when its
    route (started after its committed launch delay) is done."""
    if own_id not in routes.ids:
        raise ValueError(f"aircraft {own_id} has no slot in the agreed plan")
    k = routes.ids.index(own_id)
    flown = routes.flown(k)
    arrival = plan_at_s + (flown.length_m + routes.offsets_m[k]) / kin.speed_mps
    slot, layer = routes.settled_slot(k), layer_offset_m(routes.layers[k])
    return PlanOutcome(flown, arrival, slot, routes.heading_deg, kin, layer)


def task_of(run: PlanRun) -> Task:
    """What the run's order asks the planner."""
    spec, setup = run.order.spec, run.order.setup
    assemble = isinstance(spec, Assemble)
    if assemble and (setup is None or setup.launch is None):
        raise ValueError("assemble needs the launch (the scenario's aircraft.launch) in the command's setup")
    return Task(
        formation=run.formation,
        kin=run.kin,
        safe_distance_m=50.0 if setup is None else setup.safe_distance_m,
        vertical_separation_m=VERTICAL_MIN_M if setup is None else setup.vertical_separation_m,
        reference_xy=spec.point if isinstance(spec, Assemble) else None,
        launch=setup.launch if assemble and setup is not None else None,
        avoid=spec if isinstance(spec, Avoid) else None,
        **fence_of(setup),
    )


class PlanExecutor:
    """Creates plan runs and computes their estimates and routes for one companion.

    With `shared` (lockstep: one per run, see companion/shared_work.py) the swarm's plan from
    given inputs is computed once for every companion of the run; without, it is planned here."""

    def __init__(self, kin: Kinematics, timer: Callable[[], float], shared: SharedWork | None = None) -> None:
        self.kin = kin
        self.timer = timer
        self.shared = shared
        self._plans: dict[int, tuple[dict[int, Pose], SwarmPlan | None]] = {}  # plan id -> (poses, plan)

    def new_run(self, *, order: Order, formation: Formation, **kw: Any) -> PlanRun:
        """A run of `order` into `formation` (the command's, or the last one flown for a drop),
        planned with the order's setup (the scenario's kinematics), else this companion's own."""
        setup = order.setup
        kin = (
            self.kin
            if setup is None
            else Kinematics(setup.speed_mps, setup.turn_radius_m, setup.max_turn_deg)
        )
        return PlanRun(order=order, formation=formation, spec=formation_spec(formation), kin=kin, **kw)

    def first_estimate(self, run: PlanRun, poses: dict[int, Pose], own_id: int, complete: bool) -> str:
        """Plan the swarm from these round-0 poses; returns an error text, or "" on success."""
        t = self.timer()
        try:
            task = task_of(run)
            if self.shared is None:
                plan = plan_swarm(task, poses, complete)
                planning_s = self.timer() - t
            else:
                plan, planning_s = self.shared.plan_swarm(task, poses, complete, self.timer)
        except (RouteInfeasible, AvoidanceInfeasible, ValueError) as exc:
            run.planning_ms += (self.timer() - t) * 1e3
            return str(exc)
        run.planning_ms += planning_s * 1e3
        run.estimate = plan.estimate
        self._plans[run.plan_id] = (dict(poses), plan)
        return ""

    def own_route(self, run: PlanRun, own: Pose, own_id: int) -> PlanOutcome | str:
        """This aircraft's route for the agreed estimate, or an error text."""
        est = run.estimate
        assert est is not None
        poses, plan = self._plans.pop(run.plan_id, ({}, None))
        poses = {**run.poses0, **poses, own_id: own}
        t = self.timer()
        try:
            task = task_of(run)
            if plan is not None and plan.estimate.same_plan(est):
                routes = plan.routes  # the estimate we planned is the one agreed: fly its routes
            elif task.avoid is not None:  # another member's crossing: plan it from what we hold
                routes = plan_swarm(task, poses, est.complete).routes
            else:
                routes, _ = member_routes(task, est, poses, only=own_id)
                check_fence(task, routes)  # an adopted estimate: our own route as we fly it
            return outcome(routes, own_id, run.plan_at_s, run.kin)
        except (RouteInfeasible, AvoidanceInfeasible, ValueError) as exc:
            return str(exc)
        finally:
            run.planning_ms += (self.timer() - t) * 1e3
