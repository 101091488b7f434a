"""`swarm plan`: the plan of one timeline command, from the scenario's initial state, without flight.

Commands are planned in order; each starts from the planned end state of the one before
(everyone on its slot at the common arrival time, then straight on). The K-th command's plan is
printed as the plan JSON of DESIGN.md (waypoints[0] is the aircraft's position when planned,
the first leg leaves along its heading, the last arrives on the formation heading, route
lengths count the turn arcs) or as a readable table. Planning time is measured here, at the
edge; the planning core reads no clock.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from companion.net.commands import Assemble, Avoid, Drop, Formation, Switch
from companion.plan_runs import formation_spec
from companion.planning.consensus import Fill
from companion.planning.geometry import unit
from companion.planning.plan import FormationPlan, mean_heading_deg, plan_formation
from companion.planning.routes import RouteInfeasible
from companion.planning.types import Kinematics, Pose
from swarm.scenario import Scenario, ScenarioError, load_scenario


class PlanError(ValueError):
    """A command that cannot be planned; the message is one line."""


@dataclass(frozen=True, slots=True)
class SwarmState:
    """Aircraft ids, their poses, the scenario time (s) and length already committed (launch)."""

    ids: list[int]
    poses: list[Pose]
    time_s: float
    offsets_m: list[float]
    formation: Formation | None = None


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
    """Launch: all at the launch point, UAV k waiting k * interval; initial: where the file says."""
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


def _propagate(state: SwarmState, to_s: float, speed_mps: float) -> SwarmState:
    dt = to_s - state.time_s
    if dt <= 0:
        return state
    poses = []
    for p in state.poses:
        x, y = p.xy + speed_mps * dt * unit(p.heading_deg)
        poses.append(Pose(float(x), float(y), p.heading_deg))
    return replace(state, poses=poses, time_s=to_s, offsets_m=[0.0] * len(poses))


def _finite(value: float) -> float | None:
    """A distance for JSON: rounded to mm, None when there is none (one aircraft, no obstacle)."""
    return round(value, 3) if math.isfinite(value) else None


def _formation_doc(plan: FormationPlan, ids: list[int], speed_mps: float) -> dict[str, object]:
    return {
        "aircraft": [
            {
                "id": u.id,
                "waypoints": np.round(u.route.waypoints, 6).tolist(),
                "route_length_m": round(u.route.length_m, 6),
                "arrival_s": round(u.arrival_s, 3),
                "subformation": 0,
                "slot": u.slot,
                "turns": u.route.meta.get("turns"),
                "start_delay_s": round(u.offset_m / speed_mps, 3),
                "altitude_layer": u.altitude_layer,
            }
            for u in plan.uavs
        ],
        "subformations": [{"id": 0, "members": ids, "channel": []}],
        "formation": {
            "shape": plan.spec.shape,
            "spacing_m": plan.spec.spacing_m,
            "heading_deg": plan.heading_deg,
        },
        "common_length_m": round(plan.common_length_m, 3),
        "comm_rounds": plan.comm_rounds,
        "forward_m": plan.forward_m,
        "formation_error_max_m": plan.formation_error_max_m,
        "min_separation_m": _finite(plan.separation.min_m),
        "separation_resolution": plan.resolution,
    }


def _plan_formation_command(
    scn: Scenario, state: SwarmState, formation: Formation, reference: tuple[float, float] | None
) -> tuple[dict[str, object], SwarmState, list[str]]:
    kin = kinematics(scn)
    heading = formation.heading_deg
    if heading is None:
        heading = mean_heading_deg([p.heading_deg for p in state.poses])
    net = scn.network
    fill: Fill = "last_known" if net.dead_reckoning else "drop"
    try:
        plan = plan_formation(
            state.ids,
            state.poses,
            formation_spec(formation),
            kin,
            heading_deg=heading,
            reference_xy=None if reference is None else np.array(reference, dtype=float),
            offsets_m=state.offsets_m,
            assignment=formation.assignment,
            losses=[*net.loss_by_round, net.loss],
            fill=fill,
            prior_xy=np.array([p.xy for p in state.poses]) if net.dead_reckoning else None,
            safe_distance_m=scn.aircraft.safe_distance_m,
            range_m=net.range_m if net.topology == "range" else None,
        )
    except RouteInfeasible as exc:
        raise PlanError(f"aircraft {state.ids[exc.uav_index]}: {exc.reason}") from None
    end = SwarmState(
        state.ids, plan.end_poses(), state.time_s + plan.uavs[0].arrival_s, [0.0] * len(state.ids)
    )
    return _formation_doc(plan, state.ids, kin.speed_mps), replace(end, formation=formation), plan.notes


def _plan_avoid(
    scn: Scenario, state: SwarmState, cmd: Avoid
) -> tuple[dict[str, object], SwarmState, list[str]]:
    from companion.planning.obstacles import Area, AvoidanceInfeasible, Circle, plan_avoidance

    kin = kinematics(scn)
    area = Area(cmd.area.center, cmd.area.length_m, cmd.area.width_m)
    circles = [Circle(o.center, o.radius_m) for o in cmd.obstacles]
    try:
        plan = plan_avoidance(
            state.poses,
            area,
            circles,
            formation_spec(cmd.reform),
            kin,
            spacing_m=cmd.reform.spacing_m,
            safety_m=scn.aircraft.safe_distance_m,
        )
    except AvoidanceInfeasible as exc:
        raise PlanError(f"avoid: {exc}") from None
    heading = mean_heading_deg([p.heading_deg for p in state.poses])
    arrival = plan.common_length_m / kin.speed_mps
    owner = {m: s.id for s in plan.subformations for m in s.members}
    doc: dict[str, object] = {
        "aircraft": [
            {
                "id": state.ids[i],
                "waypoints": np.round(r.waypoints, 6).tolist(),
                "route_length_m": round(r.length_m, 6),
                "arrival_s": round(arrival, 3),
                "subformation": owner.get(i),
            }
            for i, r in enumerate(plan.routes)
        ],
        "subformations": [
            {
                "id": s.id,
                "members": [state.ids[m] for m in s.members],
                "channel": np.round(s.channel, 3).tolist(),
            }
            for s in plan.subformations
        ],
        "common_length_m": round(plan.common_length_m, 3),
        "min_clearance_m": _finite(plan.min_clearance_m),
        "min_separation_m": _finite(plan.min_separation_m),
        "obstacle_violations": plan.obstacle_violations,
        "comm_rounds": 1,
    }
    poses = [Pose(float(r.waypoints[-1, 0]), float(r.waypoints[-1, 1]), heading) for r in plan.routes]
    end = SwarmState(state.ids, poses, state.time_s + arrival, [0.0] * len(poses), cmd.reform)
    return doc, end, list(plan.notes)


def _plan_one(scn: Scenario, k: int, state: SwarmState) -> CommandPlan:
    """Plan command k (0-based) from `state`."""
    cmd = scn.timeline[k]
    try:
        if isinstance(cmd, Assemble):
            doc, end, notes = _plan_formation_command(scn, state, cmd.formation, cmd.point)
        elif isinstance(cmd, Switch):
            doc, end, notes = _plan_formation_command(scn, state, cmd.formation, None)
        elif isinstance(cmd, Avoid):
            doc, end, notes = _plan_avoid(scn, state, cmd)
        else:
            doc, end, notes = _plan_drop(scn, state, cmd)
    except (PlanError, ValueError) as exc:
        raise PlanError(f"command {k + 1} ({cmd.command}): {exc}") from None
    doc = {"command": cmd.command, "index": k + 1, "start_s": round(state.time_s, 3), **doc, "notes": notes}
    return CommandPlan(k, cmd.command, doc, end, notes)


def _plan_drop(
    scn: Scenario, state: SwarmState, cmd: Drop
) -> tuple[dict[str, object], SwarmState, list[str]]:
    formation = cmd.formation or state.formation
    if formation is None:
        raise PlanError("drop needs a formation: none given and none flown before")
    keep = [i for i, a in enumerate(state.ids) if a not in cmd.aircraft]
    if not keep:
        raise PlanError("drop removes every aircraft")
    gone = sorted(set(cmd.aircraft) - set(state.ids))
    if gone:
        raise PlanError(f"aircraft {gone} are no longer in the swarm")
    moved = _propagate(state, cmd.at_s, scn.aircraft.speed_mps)
    rest = replace(
        moved,
        ids=[moved.ids[i] for i in keep],
        poses=[moved.poses[i] for i in keep],
        offsets_m=[0.0] * len(keep),
    )
    doc, end, notes = _plan_formation_command(scn, rest, formation, None)
    doc["dropped"] = sorted(cmd.aircraft)
    return doc, end, notes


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
    return {"planning_ms": round(ms, 3), **plan.doc}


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
