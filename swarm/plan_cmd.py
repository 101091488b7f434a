"""`swarm plan`: the plan of one timeline command, without flight, as the companions will plan it.

Planned by the companions' own planner (`companion.swarm_plan.plan_swarm`, with the scenario's
setup: kinematics, safety distance, launch) from where the swarm will be at the instant the
companions plan: a command issued at `issued_s` is planned `command_lead_s + plan_lead_s`
later (the swarm's `Schedule`). Command 1 is issued at scenario time 0 (`swarm run` issues it
at its first tick, 0.1 s); each later one when the one before is done (everyone on its slot,
settled `settle_s`) and held `HOLD_S` (swarm run's default), a drop no earlier than its `at_s`;
the swarm flies straight on meanwhile. The K-th command's plan is printed as the plan JSON of
docs/architecture.md (waypoints[0] is the aircraft's position when planned, the first leg leaves along its
heading, the last arrives on the formation heading, route lengths count the turn arcs; plus the
mission each companion uploads) or as a readable table. Planning time is measured here.
"""

from __future__ import annotations

import json
import math
import random
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from companion.flight import CONTINUE_M, mission_points
from companion.net.commands import Assemble, Avoid, Drop, Formation, Hold, Rtl
from companion.net.schedule import Schedule
from companion.planning.geometry import unit
from companion.planning.obstacles import AvoidanceInfeasible
from companion.planning.routes import RouteInfeasible
from companion.planning.separation import layer_offset_m
from companion.planning.types import Kinematics, Pose
from companion.rounds import flood_rounds
from companion.swarm_plan import TRACKING_MARGIN_M, SwarmPlan, Task, fence_of, plan_swarm
from station.scenario import Scenario, ScenarioError, load_scenario

HOLD_S = 60.0  # swarm run's default hold of each formation before the next command
SCHEDULE = Schedule()


class PlanError(ValueError):
    """A command that cannot be planned; the message is one line."""


@dataclass(frozen=True, slots=True)
class SwarmState:
    """Aircraft ids, their poses at `time_s` (scenario s), length already committed (launch),
    and when the next command may be issued."""

    ids: list[int]
    poses: list[Pose]
    time_s: float
    offsets_m: list[float]
    formation: Formation | None = None
    next_issue_s: float = 0.0


@dataclass(frozen=True, slots=True)
class CommandPlan:
    """One planned command: its plan JSON (without planning_ms) and the state it leaves."""

    index: int
    command: str
    doc: dict[str, object]
    end: SwarmState
    notes: list[str] = field(default_factory=list)


def kinematics(scn: Scenario) -> Kinematics:
    a = scn.aircraft
    return Kinematics(a.speed_mps, a.turn_radius_m, a.max_turn_deg)


def initial_state(scn: Scenario) -> SwarmState:
    """Launch: all at the launch point, waiting on the catapult; initial: where the file says."""
    a = scn.aircraft
    ids = list(range(1, a.count + 1))
    if a.launch is not None:
        p = Pose(a.launch.point[0], a.launch.point[1], a.launch.heading_deg)
        offsets = [k * a.launch.interval_s * a.speed_mps for k in range(a.count)]
        return SwarmState(ids, [p] * a.count, 0.0, offsets)
    assert a.initial is not None
    h = a.initial.heading_deg
    heads = h if isinstance(h, list) else [h] * a.count
    poses = [Pose(x, y, hd) for (x, y), hd in zip(a.initial.positions, heads, strict=True)]
    return SwarmState(ids, poses, 0.0, [0.0] * a.count)


def planning_instant_s(issued_s: float, schedule: Schedule = SCHEDULE) -> float:
    """When the companions plan a command issued at `issued_s`."""
    return issued_s + schedule.command_lead_s + schedule.plan_lead_s


def _propagate(state: SwarmState, to_s: float, speed_mps: float, airborne: bool) -> SwarmState:
    """Everyone flown straight on to `to_s` (aircraft on the catapult stay there)."""
    dt = to_s - state.time_s
    if dt <= 0 or not airborne:
        return replace(state, time_s=max(to_s, state.time_s))
    moved = [(p.xy + speed_mps * dt * unit(p.heading_deg), p.heading_deg) for p in state.poses]
    poses = [Pose(float(xy[0]), float(xy[1]), h) for xy, h in moved]
    return replace(state, poses=poses, time_s=to_s, offsets_m=[0.0] * len(poses))


def _finite(value: float) -> float | None:
    """A distance for JSON: rounded to mm, None when there is none (one aircraft, no obstacle)."""
    return round(value, 3) if math.isfinite(value) else None


def _task(scn: Scenario, formation: Formation, cmd: object, launching: bool) -> Task:
    setup = scn.setup()
    return Task(
        formation=formation,
        kin=kinematics(scn),
        safe_distance_m=setup.safe_distance_m,
        vertical_separation_m=setup.vertical_separation_m,
        reference_xy=cmd.point if isinstance(cmd, Assemble) else None,
        launch=setup.launch if launching else None,
        avoid=cmd if isinstance(cmd, Avoid) else None,
        **fence_of(setup),
    )


def _aircraft_doc(scn: Scenario, plan: SwarmPlan, planned_s: float, task: Task) -> list[dict[str, Any]]:
    r = plan.routes
    v = task.kin.speed_mps
    fp = plan.formation
    owner = {m: s.id for s in plan.avoidance.subformations for m in s.members} if plan.avoidance else {}
    rows = []
    for k, aircraft_id in enumerate(r.ids):
        route = r.routes[k]
        mission = mission_points(
            r.flown(k), r.settled_slot(k), r.heading_deg, scn.aircraft.altitude_m, layer_offset_m(r.layers[k])
        )
        row: dict[str, Any] = {
            "id": aircraft_id,
            "waypoints": np.round(route.waypoints, 6).tolist(),
            "route_length_m": round(route.length_m, 6),
            "arrival_s": round((route.length_m + r.offsets_m[k]) / v, 3),
            "subformation": owner.get(k, 0),
            "start_delay_s": round(r.offsets_m[k] / v, 3),
            "altitude_layer": r.layers[k],
            "mission": [[round(x, 3), round(y, 3), round(alt, 3)] for x, y, alt in mission],
        }
        if fp is not None:
            row.update(slot=plan.estimate.slots[aircraft_id], turns=fp.uavs[k].route.meta.get("turns"))
        rows.append(row)
    return rows


def _plan_one(scn: Scenario, k: int, before: SwarmState) -> CommandPlan:
    """Plan command k (0-based) issued as soon as `before` allows."""
    cmd = scn.timeline[k]
    kin = kinematics(scn)
    if isinstance(cmd, Rtl | Hold):
        raise PlanError(
            f"command {k + 1} ({cmd.command}): no formation plan; every member flies its vehicle's"
            " own layer and circle (docs/autopilot.md)"
        )
    issued = max(before.next_issue_s, cmd.at_s if isinstance(cmd, Drop) else 0.0)
    planned_s = planning_instant_s(issued)
    airborne = not (isinstance(cmd, Assemble))
    state = _propagate(before, planned_s, kin.speed_mps, airborne)
    if isinstance(cmd, Drop):
        gone = sorted(set(cmd.aircraft) - set(state.ids))
        if gone:
            raise PlanError(f"command {k + 1} (drop): aircraft {gone} are no longer in the swarm")
        keep = [i for i, a in enumerate(state.ids) if a not in cmd.aircraft]
        if not keep:
            raise PlanError(f"command {k + 1} (drop): drop removes every aircraft")
        state = replace(state, ids=[state.ids[i] for i in keep], poses=[state.poses[i] for i in keep])
    formation = cmd.final_formation if not isinstance(cmd, Drop) else (cmd.formation or state.formation)
    if formation is None:
        raise PlanError(f"command {k + 1} (drop): drop needs a formation: none given and none flown before")
    task = _task(scn, formation, cmd, launching=isinstance(cmd, Assemble))
    try:
        plan = plan_swarm(task, dict(zip(state.ids, state.poses, strict=True)))
    except RouteInfeasible as exc:
        raise PlanError(
            f"command {k + 1} ({cmd.command}): aircraft {state.ids[exc.uav_index]}: {exc.reason}"
        ) from None
    except (AvoidanceInfeasible, ValueError) as exc:
        raise PlanError(f"command {k + 1} ({cmd.command}): {exc}") from None
    doc, notes = _doc(scn, cmd, plan, task, state, planned_s)
    r = plan.routes
    flown_m = max(rt.length_m + r.settle_m + off for rt, off in zip(r.routes, r.offsets_m, strict=True))
    arrival_s = planned_s + flown_m / kin.speed_mps  # everyone on its slot, settling leg flown
    slots = [r.settled_slot(i) for i in range(len(r.ids))]
    end_poses = [Pose(float(x), float(y), r.heading_deg) for x, y in slots]
    next_issue_s = arrival_s + SCHEDULE.settle_s + HOLD_S
    end = SwarmState(r.ids, end_poses, arrival_s, [0.0] * len(r.ids), formation, next_issue_s)
    return CommandPlan(k, cmd.command, doc, end, notes)


def _doc(
    scn: Scenario, cmd: object, plan: SwarmPlan, task: Task, state: SwarmState, planned_s: float
) -> tuple[dict[str, object], list[str]]:
    fp, av = plan.formation, plan.avoidance
    notes = list(fp.notes if fp is not None else av.notes if av is not None else [])
    losses = [*scn.network.loss_by_round, scn.network.loss]
    rounds = flood_rounds(len(state.ids), losses, random.Random(0), SCHEDULE.max_rounds)
    doc: dict[str, object] = {
        "command": getattr(cmd, "command", ""),
        "start_s": round(planned_s, 3),
        "aircraft": _aircraft_doc(scn, plan, planned_s, task),
        "common_length_m": round(plan.estimate.common_length_m, 3),
        "comm_rounds": rounds,
        "min_separation_m": _finite(plan.separation.min_m),
        "settle_m": plan.routes.settle_m,
        "slot_line_m": CONTINUE_M,
    }
    if av is not None:
        doc["subformations"] = [
            {
                "id": s.id,
                "members": [state.ids[m] for m in s.members],
                "channel": np.round(s.channel, 3).tolist(),
            }
            for s in av.subformations
        ]
        doc.update(min_clearance_m=_finite(av.min_clearance_m), obstacle_violations=av.obstacle_violations)
    else:
        assert fp is not None
        doc["subformations"] = [{"id": 0, "members": state.ids, "channel": []}]
        doc["formation"] = {
            "shape": task.spec.shape,
            "spacing_m": task.spec.spacing_m,
            "heading_deg": plan.estimate.heading_deg,
        }
        layered = any(plan.routes.layers)
        doc.update(
            forward_m=fp.forward_m,
            formation_error_max_m=fp.formation_error_max_m,
            separation_resolution="altitude_layers" if layered else fp.resolution,
        )
        if layered:
            pairs, layers = len(plan.separation.conflicts), max(plan.routes.layers) + 1
            within = task.safe_distance_m + TRACKING_MARGIN_M
            notes.append(f"{pairs} pairs closer than {within:g} m: on {layers} layers")
        notes += plan.routes.notes  # pairs the layers leave closer than 30 m vertically
    if isinstance(cmd, Drop):
        doc["dropped"] = sorted(cmd.aircraft)
    return doc, notes


def plan_timeline(scn: Scenario, upto: int) -> list[CommandPlan]:
    """Plan commands 0 .. upto (0-based) in order, each from the end state of the one before."""
    state = initial_state(scn)
    out: list[CommandPlan] = []
    for k in range(min(upto + 1, len(scn.timeline))):
        out.append(_plan_one(scn, k, state))
        state = out[-1].end
    return out


def plan_command(scn: Scenario, number: int) -> dict[str, Any]:
    """The plan JSON of command `number` (1-based), with planning_ms for that command alone."""
    if not scn.timeline:
        raise PlanError("the scenario's timeline has no commands")
    if not 1 <= number <= len(scn.timeline):
        raise PlanError(f"--command {number}: the timeline has commands 1..{len(scn.timeline)}")
    before = plan_timeline(scn, number - 2)
    state = before[-1].end if before else initial_state(scn)
    t0 = time.perf_counter()
    plan = _plan_one(scn, number - 1, state)
    ms = (time.perf_counter() - t0) * 1e3
    return {"planning_ms": round(ms, 3), "index": number, **plan.doc, "notes": plan.notes}


def _summary(doc: dict[str, object]) -> Table:
    """The readable form: one row per aircraft."""
    table = Table(title=f"command {doc['index']}: {doc['command']} (planned in {doc['planning_ms']} ms)")
    for col in ("id", "sub", "slot", "layer", "turns", "waypoints", "route m", "arrival s"):
        table.add_column(col, justify="right")
    rows = doc["aircraft"]
    assert isinstance(rows, list)
    for a in rows:
        table.add_row(
            str(a["id"]),
            str(a.get("subformation", "")),
            str(a.get("slot", "")),
            str(a.get("altitude_layer", "")),
            str(a.get("turns", "")),
            str(len(a["waypoints"])),
            f"{a['route_length_m']:.1f}",
            f"{a['arrival_s']:.1f}",
        )
    return table


def run_plan(path: str, as_json: bool, command: int, console: Console) -> int:
    """The `swarm plan` command: 0 on success, 1 for a bad file or unplannable command, 2 for a
    --command out of range. Errors are one line on stderr."""
    errors = Console(stderr=True)
    try:
        doc = plan_command(load_scenario(path), command)
    except (ScenarioError, PlanError) as exc:
        errors.print(f"swarm plan: {exc}", style="red", markup=False, highlight=False, soft_wrap=True)
        return 2 if isinstance(exc, PlanError) and str(exc).startswith("--command") else 1
    except Exception as exc:  # a bug, but the user still gets one line, not a traceback
        msg = f"swarm plan: internal error ({type(exc).__name__}: {exc}); please report it"
        errors.print(msg, style="red", markup=False, highlight=False, soft_wrap=True)
        return 1
    if as_json:
        text = json.dumps(doc, allow_nan=False)  # strict JSON: no Infinity or NaN
        console.print_json(text) if console.is_terminal else print(text)
        return 0
    console.print(_summary(doc))
    facts = [
        f"common length {doc['common_length_m']} m",
        f"comm rounds {doc.get('comm_rounds')}",
        f"min separation {doc.get('min_separation_m')} m ({doc.get('separation_resolution', 'n/a')})",
    ]
    if "forward_m" in doc:
        facts.append(f"forward distance D {doc['forward_m']} m")
    if "min_clearance_m" in doc:
        facts.append(f"min obstacle clearance {doc['min_clearance_m']} m")
    console.print("; ".join(facts), markup=False, highlight=False)
    for note in doc.get("notes") or []:
        console.print(f"note: {note}", markup=False, highlight=False)
    return 0
