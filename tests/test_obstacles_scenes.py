"""plan_avoidance on the paper's scenes (section 6.2, Tables 3-5) and on the awkward cases.

Every plan is checked independently of the planner's own metrics: routes sampled as flown
(arcs included) every 5 m against every obstacle, UAV pairs compared at equal flown distance,
the route contract checked by routes.route_violations, arrival in the V formation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.planning.formations import FormationSpec, slot_positions
from companion.planning.geometry import FlownPath, sample_flown_path
from companion.planning.obstacles import (
    Area,
    AvoidanceInfeasible,
    AvoidancePlan,
    Circle,
    plan_avoidance,
)
from companion.planning.routes import route_violations
from companion.planning.types import Kinematics, Pose

KIN = Kinematics(speed_mps=30.0, turn_radius_m=300.0, max_turn_deg=90.0)
AREA = Area((7000.0, 5000.0), 10000.0, 10000.0)
V = FormationSpec("v", 100.0, 45.0)
TABLE4_Y = [3000, 6500, 3500, 6000, 4000, 5500, 4500, 5000]
STARTS = [Pose(1000.0, float(y), 90.0) for y in TABLE4_Y]
TABLE3 = [(3000, 7000, 500), (4000, 3000, 500), (6500, 5000, 500), (11000, 3000, 900), (11000, 6000, 600)]
TABLE5 = [(3000, 5000, 700), (6000, 14000, 1000), (6500, 5000, 700), (7000, 8500, 1300), (11000, 4000, 900)]
SAFETY = 50.0


def circles(rows: list[tuple[float, float, float]]) -> list[Circle]:
    return [Circle((float(x), float(y)), float(r)) for x, y, r in rows]


def independent_clearance(plan: AvoidancePlan, obs: list[Circle]) -> float:
    if not obs:
        return math.inf
    c = np.array([[o.center[0], o.center[1], o.radius_m] for o in obs])
    worst = math.inf
    for r in plan.routes:
        p = sample_flown_path(r.waypoints, KIN.turn_radius_m, 5.0)
        d = np.hypot(p[:, None, 0] - c[None, :, 0], p[:, None, 1] - c[None, :, 1]) - c[None, :, 2]
        worst = min(worst, float(d.min()))
    return worst


def independent_separation(plan: AvoidancePlan) -> float:
    paths = [FlownPath(r.waypoints, KIN.turn_radius_m) for r in plan.routes]
    s = np.arange(0.0, max(p.length_m for p in paths), 2.0)
    pos = np.stack([p.at(s) for p in paths], axis=1)
    worst = math.inf
    for i in range(len(paths)):
        for j in range(i + 1, len(paths)):
            worst = min(worst, float(np.hypot(*(pos[:, i] - pos[:, j]).T).min()))
    return worst


def check_plan(plan: AvoidancePlan, starts: list[Pose], obs: list[Circle]) -> None:
    n = len(starts)
    assert len(plan.routes) == n
    members = sorted(m for s in plan.subformations for m in s.members)
    assert members == list(range(n))  # the split covers the swarm exactly
    for start, route in zip(starts, plan.routes, strict=True):
        end = Pose(float(route.waypoints[-1, 0]), float(route.waypoints[-1, 1]), start.heading_deg)
        assert route_violations(route, start, end, KIN) == []
        assert route.length_m == pytest.approx(plan.common_length_m, abs=1e-6)  # synchronised arrival
    # the arrival points are the slots of the V, apex ahead, translated somewhere past the area
    ends = np.array([r.waypoints[-1] for r in plan.routes])
    rel = slot_positions(V, n, np.zeros(2), starts[0].heading_deg)
    shift = ends[np.argmax(ends[:, 0])] - rel[0]
    assert sorted(map(tuple, np.round(ends - shift, 6))) == sorted(map(tuple, np.round(rel, 6)))
    assert ends[:, 0].min() > AREA.center[0] + AREA.length_m / 2
    clear = independent_clearance(plan, obs)
    assert plan.obstacle_violations == 0
    assert clear >= SAFETY - 0.05
    assert plan.min_clearance_m == pytest.approx(clear, abs=1.0) if obs else math.isinf(plan.min_clearance_m)
    sep = independent_separation(plan)
    assert plan.separation_violations == 0
    assert sep >= SAFETY - 0.05
    assert plan.min_separation_m == pytest.approx(sep, abs=1.0)


@pytest.mark.parametrize("table", [TABLE3, TABLE5], ids=["table3", "table5"])
def test_paper_scene_has_channels_split_and_reassembly_without_violations(table) -> None:
    obs = circles(table)
    plan = plan_avoidance(STARTS, AREA, obs, V, KIN, spacing_m=100.0, safety_m=SAFETY)
    check_plan(plan, STARTS, obs)
    assert plan.passable and plan.channels_found >= 3
    assert any(s.kind == "hull" for s in plan.subformations)  # some UAVs fly between obstacles
    for s in plan.subformations:
        assert s.channel.ndim == 2 and s.channel.shape[1] == 2


def test_table5_splits_the_swarm_into_sub_formations() -> None:
    plan = plan_avoidance(STARTS, AREA, circles(TABLE5), V, KIN)
    assert len(plan.subformations) >= 2
    assert sum(len(s.members) for s in plan.subformations) == len(STARTS)


def test_small_omega_sends_the_excess_around_the_area() -> None:
    obs = circles(TABLE3)
    plan = plan_avoidance(STARTS, AREA, obs, V, KIN, omega=0.05)
    kinds = [s.kind for s in plan.subformations]
    around = sum(len(s.members) for s in plan.subformations if s.kind.startswith("around"))
    assert around >= 1 and any(not k.startswith("around") for k in kinds)
    check_plan(plan, STARTS, obs)


def test_zero_obstacles_fly_straight_through() -> None:
    plan = plan_avoidance(STARTS, AREA, [], V, KIN)
    assert [s.kind for s in plan.subformations] == ["open"]
    check_plan(plan, STARTS, [])


def test_no_passage_sends_everyone_around() -> None:
    obs = circles([(7000, 5000, 5000)])  # touches both side walls
    plan = plan_avoidance(STARTS, AREA, obs, V, KIN)
    assert not plan.passable and plan.notes
    assert all(s.kind.startswith("around") for s in plan.subformations)
    check_plan(plan, STARTS, obs)


def test_overlapping_and_boundary_touching_obstacles() -> None:
    obs = circles(
        [(5000, 400, 900), (5200, 1500, 700), (8000, 9800, 800), (8000, 5000, 600), (9000, 5600, 600)]
    )
    plan = plan_avoidance(STARTS, AREA, obs, V, KIN)
    check_plan(plan, STARTS, obs)


def test_another_travel_direction() -> None:
    # the Table 3 scene rotated to fly north: x -> y, y -> -x
    starts = [Pose(-float(y), 1000.0, 0.0) for y in TABLE4_Y]
    area = Area((-5000.0, 7000.0), 10000.0, 10000.0)
    obs = [Circle((-float(y), float(x)), float(r)) for x, y, r in TABLE3]
    plan = plan_avoidance(starts, area, obs, V, KIN)
    assert plan.obstacle_violations == 0 and plan.separation_violations == 0
    assert independent_clearance(plan, obs) >= SAFETY - 0.05
    for start, route in zip(starts, plan.routes, strict=True):
        end = Pose(float(route.waypoints[-1, 0]), float(route.waypoints[-1, 1]), 0.0)
        assert route_violations(route, start, end, KIN) == []


def test_bad_inputs_raise_clear_errors() -> None:
    with pytest.raises(ValueError, match="upstream"):
        plan_avoidance([Pose(5000.0, 5000.0, 90.0)], AREA, [], V, KIN)
    with pytest.raises(ValueError, match="common heading"):
        plan_avoidance([Pose(0.0, 0.0, 90.0), Pose(0.0, 500.0, 0.0)], AREA, [], V, KIN)
    with pytest.raises(ValueError, match="at least one"):
        plan_avoidance([], AREA, [], V, KIN)
    with pytest.raises(ValueError, match="radius_m"):
        Circle((0.0, 0.0), -5.0)
    with pytest.raises(ValueError, match="length_m"):
        Area((0.0, 0.0), 0.0, 10.0)


def test_starts_touching_an_obstacle_have_no_safe_plan() -> None:
    obs = circles([(7000, 5000, 5000), (1000, 11000, 1500), (1000, -1000, 1500)])
    with pytest.raises(AvoidanceInfeasible):
        plan_avoidance(STARTS, AREA, obs, V, KIN)
