"""A whole formation command: assignment, adaptive D, consensus, synchronised routes, separation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.planning.formations import FormationSpec, formation_error, slot_positions
from companion.planning.plan import adaptive_forward_m, mean_heading_deg, plan_formation
from companion.planning.routes import forward_route_exists, route_violations
from companion.planning.types import Kinematics, Pose

KIN = Kinematics()


def _swarm(shape: str, n: int = 12) -> list[Pose]:
    xy = slot_positions(FormationSpec(shape), n, np.array([0.0, 2000.0]), 90.0)
    return [Pose(float(x), float(y), 90.0) for x, y in xy]


@pytest.mark.parametrize(("a", "b"), [("inverted_v", "v"), ("v", "line_abreast"), ("line_abreast", "column")])
def test_switch_plans_a_formation_reached_at_one_moment(a: str, b: str) -> None:
    starts = _swarm(a)
    plan = plan_formation(range(1, 13), starts, FormationSpec(b), KIN)
    assert plan.comm_rounds == 1 and plan.formation_error_max_m < 1e-6
    ends = np.array([u.target.xy for u in plan.uavs])
    rel = slot_positions(FormationSpec(b), 12, np.zeros(2), 90.0)
    assert formation_error(ends, rel[[u.slot for u in plan.uavs]]).max() < 1e-6
    assert sorted(u.slot for u in plan.uavs) == list(range(12))
    for u in plan.uavs:
        assert route_violations(u.route, u.start, u.target, KIN) == []
        assert u.route.length_m == pytest.approx(plan.common_length_m, abs=1e-6)
    assert len({u.arrival_s for u in plan.uavs}) == 1
    if plan.separation.conflicts:
        assert plan.resolution == "altitude_layers"
        layer = {u.id - 1: u.altitude_layer for u in plan.uavs}
        assert all(layer[i] != layer[j] for i, j in plan.separation.conflicts)


def test_adaptive_forward_distance_is_the_smallest_that_fits() -> None:
    starts = _swarm("inverted_v")
    rel = slot_positions(FormationSpec("v"), 12, np.zeros(2), 90.0)
    d = adaptive_forward_m(starts, rel, 90.0, KIN)
    x = np.array([p.xy for p in starts])
    base = (x - rel).mean(axis=0) + rel

    def fits(dist: float) -> bool:
        return all(
            forward_route_exists(s, Pose(base[i, 0] + dist, base[i, 1], 90.0), KIN)
            for i, s in enumerate(starts)
        )

    assert fits(d) and not fits(d - 2.0)


def test_assembly_at_a_point_with_launch_delays() -> None:
    starts = [Pose(0.0, 0.0, 90.0)] * 6
    offsets = [5.0 * k * KIN.speed_mps for k in range(6)]
    plan = plan_formation(
        range(1, 7),
        starts,
        FormationSpec("inverted_v"),
        KIN,
        reference_xy=np.array([0.0, 2000.0]),
        offsets_m=offsets,
    )
    assert plan.comm_rounds == 0
    slots = slot_positions(FormationSpec("inverted_v"), 6, np.array([0.0, 2000.0]), 90.0)
    for u in plan.uavs:
        assert u.target.xy == pytest.approx(slots[u.slot])
        assert u.offset_m + u.route.length_m == pytest.approx(plan.common_length_m, abs=1e-6)


def test_lossy_consensus_takes_more_rounds_and_drop_outs_replan_with_the_rest() -> None:
    starts = _swarm("inverted_v")
    lossy = plan_formation(range(1, 13), starts, FormationSpec("v"), KIN, losses=[0.18, 0.09, 0.0], seed=3)
    assert lossy.comm_rounds > 1 and lossy.formation_error_max_m <= 1.0
    keep = [i for i in range(12) if i not in (2, 5, 7, 10)]
    rest = plan_formation(
        [i + 1 for i in keep], [starts[i] for i in keep], FormationSpec("line_abreast"), KIN
    )
    assert [u.id for u in rest.uavs] == [i + 1 for i in keep]
    assert sorted(u.slot for u in rest.uavs) == list(range(8))


def test_mean_heading_wraps() -> None:
    assert mean_heading_deg([350.0, 10.0]) == pytest.approx(0.0, abs=1e-9)
    with pytest.raises(ValueError):
        mean_heading_deg([0.0, 180.0])


def test_launched_swarm_assembles_without_conflicts_by_choosing_the_launch_order() -> None:
    """Aircraft launched from one point: every slot order is as short, so the planner picks one
    whose routes nest (shared prefix in trail, parting late) and needs no altitude layers."""
    offsets = [5.0 * k * KIN.speed_mps for k in range(12)]
    for shape in ("inverted_v", "v"):
        plan = plan_formation(
            range(1, 13),
            [Pose(0.0, 0.0, 90.0)] * 12,
            FormationSpec(shape),
            KIN,
            reference_xy=np.array([0.0, 2000.0]),
            offsets_m=offsets,
        )
        assert plan.separation.conflicts == [] and plan.separation.min_m >= 50.0
        assert plan.resolution in ("none", "assignment")
        assert {u.altitude_layer for u in plan.uavs} == {0}


@settings(max_examples=15, deadline=None)
@given(
    n=st.integers(2, 8),
    seed=st.integers(0, 10_000),
    heading=st.floats(0, 360, exclude_max=True),
    shape=st.sampled_from(["v", "inverted_v", "line_abreast", "column", "echelon_left"]),
)
def test_random_swarms_switch_into_any_shape_on_any_heading(n, seed, heading, shape) -> None:
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-3000, 3000, (n, 2))
    starts = [Pose(float(x), float(y), float(rng.uniform(0, 360))) for x, y in xy]
    plan = plan_formation(range(n), starts, FormationSpec(shape), KIN, heading_deg=heading)
    assert plan.formation_error_max_m < 1e-6
    for u in plan.uavs:
        assert route_violations(u.route, u.start, u.target, KIN) == []
        assert u.route.length_m == pytest.approx(plan.common_length_m, abs=1e-4)
        assert u.target.heading_deg == pytest.approx(heading % 360.0)


def test_centidegree_heading_noise_keeps_the_noiseless_excursions() -> None:
    """Headings 89.99 / 90.00 / 90.01 (MAVLink's centidegrees) are the noiseless switch: the
    same slots, excursion sides and transit, and no conflicts; before, a 0.01-degree tilt made
    one side cost a turn and near-equal needs picked sides by centimetres (layers, 1 m apart)."""
    base = plan_formation(range(1, 13), _swarm("inverted_v"), FormationSpec("v"), KIN)
    tilt = [90.0 + 0.01 * ((k % 3) - 1) for k in range(12)]
    starts = [Pose(p.x_m, p.y_m, h) for p, h in zip(_swarm("inverted_v"), tilt, strict=True)]
    plan = plan_formation(range(1, 13), starts, FormationSpec("v"), KIN)
    assert plan.separation.conflicts == [] and plan.separation.min_m >= 50.0
    assert [u.slot for u in plan.uavs] == [u.slot for u in base.uavs]
    for u, b in zip(plan.uavs, base.uavs, strict=True):
        assert route_violations(u.route, u.start, u.target, KIN) == []
        assert u.route.meta["template"].split(" ")[1] == b.route.meta["template"].split(" ")[1]  # side
        assert u.route.meta["turns"] == 4
    assert plan.common_length_m == pytest.approx(base.common_length_m, abs=5.0)
