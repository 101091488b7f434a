"""The separation rule in an assembly's climb-out: aircraft launched from one catapult climb
from the ground to their layers, so the layers that part crossing routes must be planned with
the climb (companion.planning.separation.ClimbOut), and aircraft launched one interval apart
(closer vertically than any layers can make them while both climb) must not meet in it
(companion.swarm_plan's launch orders). Planned with the companions' planner, flown in the
kinematic lockstep."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import companion.swarm_plan as swarm_plan
from companion.planning.separation import altitude_profile, layer_offset_m, positions_over_time
from companion.planning.types import Kinematics, Pose
from companion.swarm_plan import Estimate, SwarmRoutes, Task, member_routes, plan_swarm
from station.scenario import Scenario, load_scenario
from swarm.lockstep import LockstepRun, RunOptions
from swarm.report import build_report

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "safety" / "catapult-12-separation.yaml"
MEASURED_CLIMB_MPS = 4.0  # JSBSim and the kinematic airframe: TECS's clip, after the first 30 m in 10 s


def _assembly() -> tuple[Scenario, Task, dict[int, Pose]]:
    scn = load_scenario(SCENARIO)
    setup, cmd, ac = scn.setup(), scn.timeline[0], scn.aircraft
    assert cmd.command == "assemble" and setup.launch is not None
    task = Task(
        formation=cmd.formation,
        kin=Kinematics(ac.speed_mps, ac.turn_radius_m, ac.max_turn_deg),
        safe_distance_m=setup.safe_distance_m,
        vertical_separation_m=setup.vertical_separation_m,
        reference_xy=cmd.point,
        launch=setup.launch,
    )
    poses = {i: Pose(*setup.launch.point, setup.launch.heading_deg) for i in range(1, ac.count + 1)}
    return scn, task, poses


def _violations(task: Task, routes: SwarmRoutes, climb_m: float) -> list[tuple[int, int, float]]:
    """Pairs (ids, time) that the routes as flown bring within the safe distance horizontally
    while the climb at the measured rate has them closer than the vertical minimum: an
    altitude model of its own (a 2 s take-off lag, then 4 m/s to the layer), not the planner's."""
    kin = task.kin
    flown = [routes.flown(k) for k in range(len(routes.ids))]
    start = np.asarray(routes.offsets_m) / kin.speed_mps
    t = np.arange(0.0, float(start.max()) + 200.0, 0.5)
    xy = positions_over_time(flown, kin.turn_radius_m, kin.speed_mps, t, start)
    layer = np.array([layer_offset_m(k) for k in routes.layers])
    z = altitude_profile(t[None, :] - start[:, None], -climb_m, layer[:, None], 2.0, MEASURED_CLIMB_MPS)
    out = []
    for a in range(len(flown)):
        for b in range(a + 1, len(flown)):
            h = np.hypot(*(xy[a] - xy[b]).T)
            close = (h < task.safe_distance_m) & (np.abs(z[a] - z[b]) < task.vertical_separation_m)
            if close.any():
                out.append((routes.ids[a], routes.ids[b], float(t[np.argmax(close)])))
    return out


def test_the_assembly_keeps_every_pair_apart_in_the_climb_out() -> None:
    scn, task, poses = _assembly()
    plan = plan_swarm(task, poses)
    assert plan.routes.short == 0 and not plan.routes.notes
    assert _violations(task, plan.routes, scn.aircraft.altitude_m) == []
    # the formation is the one commanded: every slot taken once, at the assembly point
    assert sorted(plan.estimate.slots.values()) == list(range(scn.aircraft.count))


def test_the_planners_own_launch_order_meets_in_the_climb_negative_control() -> None:
    """What the assembly flew before: the launch order the 2-D planner chose, its layers planned
    as if every aircraft started at the formation altitude. The check above finds its violations."""
    scn, task, poses = _assembly()
    plan = plan_swarm(task, poses)
    fp = plan.formation
    assert fp is not None
    slots = {u.id: u.slot for u in fp.uavs}
    assert slots != plan.estimate.slots  # the climb-out changed the launch order
    est = Estimate(plan.estimate.reference_xy, fp.heading_deg, 0.0, fp.common_length_m, slots, True)
    assert task.launch is not None
    unplanned = replace(task, launch=task.launch.model_copy(update={"climb_m": None}))
    flat = member_routes(unplanned, est, poses)[0]
    assert _violations(task, flat, scn.aircraft.altitude_m)
    climbing = member_routes(task, est, poses)[0]  # the climb planned, the order kept: short pairs
    assert climbing.short > 0 and "closer than 30 m vertically" in " ".join(climbing.notes)


@pytest.mark.parametrize("planned_climb", [True, False])
def test_the_kinematic_lockstep_assembly_keeps_the_rule(
    planned_climb: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The assembly flown (kinematic airframes: the same climb as JSBSim's); without the
    climb-out planned (negative control) the aircraft meet in it, as they did before."""
    scn = load_scenario(SCENARIO)
    scn = scn.model_copy(update={"timeline": scn.timeline[:1]})
    if not planned_climb:
        monkeypatch.setattr(swarm_plan, "climb_out", lambda task, offsets_m: None)
    run = LockstepRun(scn, RunOptions(airframe="kinematic", hold_s=10.0))
    run.run()
    report = build_report(run, scn.name, 0.0)
    assert report["commands"][0]["status"] == "done"
    sep = report["separation"]
    if planned_climb:
        assert sep["violations"] == 0 and sep["ratio"] >= 1.0
    else:
        assert sep["violations"] > 0 and sep["ratio"] < 0.5
