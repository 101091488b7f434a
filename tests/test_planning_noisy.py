"""The planners from the states a flying swarm reports: noisy, quantised, wrapping at 0/360 deg.

The paper's commands (scenarios/paper/*.yaml) are planned from their noiseless start and from
starts with heading noise <= 3 deg around a common heading (also around north, where the
reported headings wrap: 359.99, 0.00, 0.07), position noise <= 20 m and MAVLink quantisation
(GLOBAL_POSITION_INT: 1e-7 deg lat/lon, about 1 cm; hdg in centidegrees, 0..35999). The
noisy plans must keep the route contract of docs/planning.md, equal flown lengths, the
formation, and safety figures close to the noiseless plan's. Hypothesis runs derandomised and
without a database, so every run checks the same examples.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from companion.planning.assignment import assign_slots
from companion.planning.formations import FormationSpec, formation_error, slot_positions
from companion.planning.geometry import FlownPath, sample_flown_path
from companion.planning.obstacles import Area, AvoidanceInfeasible, AvoidancePlan, Circle, plan_avoidance
from companion.planning.plan import FormationPlan, mean_heading_deg, plan_formation
from companion.planning.routes import route_violations
from companion.planning.types import Kinematics, Pose
from vehicle.geo import LocalFrame

KIN = Kinematics(speed_mps=30.0, turn_radius_m=300.0, max_turn_deg=90.0)
SAFE_M = 50.0
ORIGIN = LocalFrame(47.0, 8.0)  # the paper scenarios' origin
NOISY = settings(
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

# the paper's frame flies +x (heading 90); the same scene flown toward these headings
headings = st.sampled_from([90.0, 0.0, 0.03, 359.97, 270.0])
noise = st.tuples(st.floats(-3.0, 3.0), st.floats(0.0, 20.0), st.floats(0.0, 2.0 * math.pi))


def rotate(x: float, y: float, heading_deg: float) -> tuple[float, float]:
    """A paper-frame point (flight toward +x) in a scene flown toward heading_deg."""
    a = math.radians(heading_deg - 90.0)
    return math.cos(a) * x + math.sin(a) * y, -math.sin(a) * x + math.cos(a) * y


def reported(x: float, y: float, heading_deg: float) -> Pose:
    """A pose as GLOBAL_POSITION_INT carries it: lat/lon in 1e-7 deg, hdg in centidegrees."""
    lat, lon = ORIGIN.to_geodetic(x, y)
    qx, qy = ORIGIN.to_local(round(lat * 1e7) / 1e7, round(lon * 1e7) / 1e7)
    return Pose(qx, qy, (round(heading_deg * 100.0) % 36000) / 100.0)


def noisy_starts(paper_xy: np.ndarray, heading_deg: float, noises: list) -> list[Pose]:
    out = []
    for (x, y), (dh, r, t) in zip(paper_xy, noises, strict=True):
        rx, ry = rotate(float(x), float(y), heading_deg)
        out.append(reported(rx + r * math.cos(t), ry + r * math.sin(t), heading_deg + dh))
    return out


def noise_for(n: int) -> st.SearchStrategy:
    return st.lists(noise, min_size=n, max_size=n)


# ---- formation commands ------------------------------------------------------------------

ASSEMBLED = np.array([0.0, 2000.0])  # the 6.1 scenes assemble here, flying +x


def formation_xy(shape: str, n: int = 12) -> np.ndarray:
    return slot_positions(FormationSpec(shape), n, ASSEMBLED, 90.0)


def layers(plan: FormationPlan) -> int:
    return max(u.altitude_layer for u in plan.uavs) + 1


@cache
def noiseless_switch(start_shape: str, shape: str, dropped: tuple[int, ...] = ()) -> FormationPlan:
    keep = [i for i in range(12) if i not in dropped]
    xy = formation_xy(start_shape)[keep]
    starts = [Pose(float(x), float(y), 90.0) for x, y in xy]
    return plan_formation([i + 1 for i in keep], starts, FormationSpec(shape), KIN)


def check_formation_plan(plan: FormationPlan, starts: list[Pose], shape: str, base: FormationPlan) -> None:
    """Route contract, synchronised arrival, the formation, safety close to the noiseless plan."""
    n = len(starts)
    assert plan.heading_deg == pytest.approx(mean_heading_deg([p.heading_deg for p in starts]), abs=1e-9)
    common = plan.common_length_m
    for u, s in zip(plan.uavs, starts, strict=True):
        assert u.start == s
        assert u.target.heading_deg == plan.heading_deg
        assert route_violations(u.route, s, u.target, KIN) == []
        assert abs(u.route.length_m - common) <= 1e-6 * common  # everyone arrives together
    rel = slot_positions(FormationSpec(shape), n, np.zeros(2), plan.heading_deg)
    ends = np.array([u.target.xy for u in plan.uavs])
    assert sorted(u.slot for u in plan.uavs) == list(range(n))
    assert formation_error(ends, rel[[u.slot for u in plan.uavs]]).max() < 1e-6
    assert plan.formation_error_max_m < 1e-6 and plan.comm_rounds == 1
    # a little longer at most: 20 m of position noise, the formation moved ahead for bent routes
    assert common <= 1.1 * base.common_length_m
    # separation as the noiseless plan's: no layers where it needs none, else at most one layer
    # and three conflicts more, and every pair closer than the safe distance on other layers
    if not base.separation.conflicts:
        assert plan.separation.conflicts == [] and plan.separation.min_m >= SAFE_M
        assert plan.resolution in ("none", "excursion_sides")
    else:
        assert layers(plan) <= layers(base) + 1
        assert len(plan.separation.conflicts) <= len(base.separation.conflicts) + 3
    layer = [u.altitude_layer for u in plan.uavs]
    assert all(layer[i] != layer[j] for i, j in plan.separation.conflicts)


@settings(NOISY, max_examples=40)
@given(
    heading=headings,
    noises=noise_for(12),
    switch=st.sampled_from([("inverted_v", "v"), ("v", "line_abreast"), ("inverted_v", "line_abreast")]),
)
def test_paper_switches_plan_from_noisy_quantised_starts(heading, noises, switch) -> None:
    """Paper 6.1: 12 UAVs assembled in an inverted V (or a V), 100 m spacing, switch shape."""
    start_shape, shape = switch
    starts = noisy_starts(formation_xy(start_shape), heading, noises)
    plan = plan_formation(range(1, 13), starts, FormationSpec(shape), KIN)
    check_formation_plan(plan, starts, shape, noiseless_switch(start_shape, shape))


@settings(NOISY, max_examples=25)
@given(heading=headings, noises=noise_for(8))
def test_drop_out_replan_from_noisy_starts(heading, noises) -> None:
    """Paper 6.3.1: 4 of 12 lost (ids 3, 6, 8, 11), the 8 left re-form a line abreast."""
    dropped = (2, 5, 7, 10)
    keep = [i for i in range(12) if i not in dropped]
    starts = noisy_starts(formation_xy("inverted_v")[keep], heading, noises)
    plan = plan_formation([i + 1 for i in keep], starts, FormationSpec("line_abreast"), KIN)
    assert [u.id for u in plan.uavs] == [i + 1 for i in keep]
    check_formation_plan(
        plan, starts, "line_abreast", noiseless_switch("inverted_v", "line_abreast", dropped)
    )


@settings(NOISY, max_examples=15)
@given(heading=headings, noises=noise_for(12), shape=st.sampled_from(["inverted_v", "v"]))
def test_assembly_from_a_noisy_launch_point(heading, noises, shape) -> None:
    """Paper 6.1: 12 UAVs launched 5 s apart from one point assemble at A; the reported launch
    positions scatter by up to 20 m, which must not hide that they share the launch point."""
    starts = noisy_starts(np.zeros((12, 2)), heading, noises)
    point = np.array(rotate(0.0, 2000.0, heading))
    offsets = [5.0 * k * KIN.speed_mps for k in range(12)]
    plan = plan_formation(
        range(1, 13),
        starts,
        FormationSpec(shape),
        KIN,
        reference_xy=point,
        offsets_m=offsets,
        heading_deg=heading,
    )
    slots = slot_positions(FormationSpec(shape), 12, point, heading)
    for u, s, off in zip(plan.uavs, starts, offsets, strict=True):
        assert route_violations(u.route, s, u.target, KIN) == []
        assert u.target.xy == pytest.approx(slots[u.slot], abs=1e-9)
        assert abs(off + u.route.length_m - plan.common_length_m) <= 1e-6 * plan.common_length_m
    layer = [u.altitude_layer for u in plan.uavs]
    assert all(layer[i] != layer[j] for i, j in plan.separation.conflicts)
    assert layers(plan) <= 2  # the noiseless assembly needs none


def test_headings_either_side_of_north_make_one_formation_heading() -> None:
    starts = [Pose(100.0 * k, 0.0, h) for k, h in enumerate([359.99, 0.0, 0.07, 359.95])]
    plan = plan_formation(range(4), starts, FormationSpec("line_abreast"), KIN)
    assert plan.heading_deg == pytest.approx(0.0025, abs=1e-6)  # the circular mean
    for u in plan.uavs:
        assert route_violations(u.route, u.start, u.target, KIN) == []
    assert plan_formation(range(4), starts, FormationSpec("v"), KIN, heading_deg=-1e-15).heading_deg == 0.0


def test_unplannable_formation_inputs_say_why_in_one_line() -> None:
    good = [Pose(0.0, 0.0, 90.0), Pose(0.0, 100.0, 90.0)]
    cases: list[tuple[list[Pose], float | None, str]] = [
        ([Pose(0.0, 0.0, 90.0), Pose(float("nan"), 100.0, 90.0)], None, "start 1 .* not a finite pose"),
        (good, float("inf"), "heading_deg must be a finite"),
        ([Pose(0.0, 0.0, 0.0), Pose(0.0, 100.0, 180.0)], None, "headings cancel out"),
    ]
    for starts, heading, match in cases:
        with pytest.raises(ValueError, match=match) as err:
            plan_formation(range(2), starts, FormationSpec("v"), KIN, heading_deg=heading)
        assert "\n" not in str(err.value)


# ---- obstacle avoidance ------------------------------------------------------------------

TABLE4 = np.array([[1000.0, y] for y in (3000, 6500, 3500, 6000, 4000, 5500, 4500, 5000)])
SCENES = {
    "table3": [
        (3000, 7000, 500),
        (4000, 3000, 500),
        (6500, 5000, 500),
        (11000, 3000, 900),
        (11000, 6000, 600),
    ],
    "table5": [
        (3000, 5000, 700),
        (6000, 14000, 1000),
        (6500, 5000, 700),
        (7000, 8500, 1300),
        (11000, 4000, 900),
    ],
}
V = FormationSpec("v", 100.0, 45.0)


def scene(name: str, heading_deg: float) -> tuple[Area, list[Circle]]:
    area = Area(rotate(7000.0, 5000.0, heading_deg), 10000.0, 10000.0)
    return area, [Circle(rotate(x, y, heading_deg), r) for x, y, r in SCENES[name]]


@cache
def noiseless_avoidance(name: str) -> AvoidancePlan:
    area, obs = scene(name, 90.0)
    return plan_avoidance([Pose(x, y, 90.0) for x, y in TABLE4], area, obs, V, KIN)


def sampled_clearance(plan: AvoidancePlan, obs: list[Circle]) -> float:
    c = np.array([[o.center[0], o.center[1], o.radius_m] for o in obs])
    worst = math.inf
    for r in plan.routes:
        p = sample_flown_path(r.waypoints, KIN.turn_radius_m, 5.0)
        d = np.hypot(p[:, None, 0] - c[None, :, 0], p[:, None, 1] - c[None, :, 1]) - c[None, :, 2]
        worst = min(worst, float(d.min()))
    return worst


def sampled_separation(plan: AvoidancePlan) -> float:
    paths = [FlownPath(r.waypoints, KIN.turn_radius_m) for r in plan.routes]
    s = np.arange(0.0, max(p.length_m for p in paths), 2.0)
    pos = np.stack([p.at(s) for p in paths], axis=1)
    d = np.hypot(pos[:, :, None, 0] - pos[:, None, :, 0], pos[:, :, None, 1] - pos[:, None, :, 1])
    d[:, np.arange(len(paths)), np.arange(len(paths))] = np.inf
    return float(d.min())


@settings(NOISY, max_examples=16)
@given(heading=headings, noises=noise_for(8), name=st.sampled_from(sorted(SCENES)))
def test_paper_obstacle_scenes_plan_from_noisy_quantised_starts(heading, noises, name) -> None:
    """Paper 6.2: 8 UAVs in line abreast (Table 4) cross the Table 3 / Table 5 field, re-form a V."""
    starts = noisy_starts(TABLE4, heading, noises)
    area, obs = scene(name, heading)
    plan = plan_avoidance(starts, area, obs, V, KIN)
    base = noiseless_avoidance(name)
    travel = mean_heading_deg([p.heading_deg for p in starts])
    common = plan.common_length_m
    assert sorted(m for s in plan.subformations for m in s.members) == list(range(8))
    for s, r in zip(starts, plan.routes, strict=True):
        end = Pose(float(r.waypoints[-1, 0]), float(r.waypoints[-1, 1]), travel)
        assert route_violations(r, s, end, KIN) == []  # leaves along its own heading, as flown
        assert abs(r.length_m - common) <= 1e-6 * common
    ends = np.array([r.waypoints[-1] for r in plan.routes])  # a V on the travel heading
    rel = slot_positions(V, 8, np.zeros(2), travel)
    slot = assign_slots(ends - ends.mean(axis=0), rel - rel.mean(axis=0))
    assert formation_error(ends, rel[slot]).max() < 1e-6
    # safety: the noiseless plan's guarantees, checked on the flown routes; figures close to it
    assert plan.obstacle_violations == 0 and plan.separation_violations == 0
    assert sampled_clearance(plan, obs) >= SAFE_M - 0.05
    assert plan.min_clearance_m >= min(base.min_clearance_m, SAFE_M + 1.0) - 1.0
    assert sampled_separation(plan) >= SAFE_M - 0.05
    assert plan.min_separation_m == pytest.approx(sampled_separation(plan), abs=1.0)
    assert {s.kind for s in plan.subformations} == {s.kind for s in base.subformations}
    assert abs(common - base.common_length_m) <= 0.1 * base.common_length_m


def test_starts_up_to_the_tolerance_leave_along_their_own_heading() -> None:
    """15 deg either way (the tolerance): each route turns from its own heading first."""
    area, obs = scene("table3", 90.0)
    starts = [Pose(x, y, 90.0 + (15.0 if k % 2 else -15.0)) for k, (x, y) in enumerate(TABLE4)]
    plan = plan_avoidance(starts, area, obs, V, KIN)
    travel = mean_heading_deg([p.heading_deg for p in starts])
    for s, r in zip(starts, plan.routes, strict=True):
        end = Pose(float(r.waypoints[-1, 0]), float(r.waypoints[-1, 1]), travel)
        assert route_violations(r, s, end, KIN) == []
    assert plan.obstacle_violations == 0 and plan.separation_violations == 0


@pytest.mark.parametrize(
    ("starts", "obstacles", "error", "match"),
    [
        (  # one aircraft still in its excursion
            [Pose(1000.0, 3000.0, 90.0), Pose(1000.0, 4000.0, 90.0), Pose(1000.0, 5000.0, 130.0)],
            [],
            ValueError,
            r"start 2 heads 130\.00 deg, 26\.92 deg off the swarm's mean heading 103\.08 deg "
            r"\(at most 15 deg\)",
        ),
        (
            [Pose(1000.0, 3000.0, 90.0), Pose(2500.0, 4000.0, 90.0)],
            [],
            ValueError,
            r"start 1 is 500 m past the area's upstream edge",
        ),
        (
            [Pose(1000.0, 3000.0, 90.0), Pose(1000.0, 3020.0, 90.0)],
            [],
            ValueError,
            r"starts 0 and 1 are 20\.0 m apart, closer than the safety distance 50 m",
        ),
        (
            [Pose(1000.0, 3000.0, 90.0), Pose(1000.0, 4000.0, 90.0)],
            [Circle((1000.0, 4100.0), 300.0)],
            AvoidanceInfeasible,
            r"start 1 is inside obstacle 0",
        ),
    ],
)
def test_refused_avoidance_says_why_in_one_line(starts, obstacles, error, match) -> None:
    area, _ = scene("table3", 90.0)
    with pytest.raises(error, match=match) as err:
        plan_avoidance(starts, area, obstacles, V, KIN)
    assert "\n" not in str(err.value)
