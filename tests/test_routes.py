"""Synchronised routes: equal flown length (arcs included), turn and leg constraints, any geometry."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.planning.geometry import flown_length, signed_turns_deg, turn_angles_deg
from companion.planning.routes import (
    RouteInfeasible,
    clear_template_cache,
    plan_synchronised_routes,
    route_violations,
)
from companion.planning.templates import template, turn_count
from companion.planning.types import Kinematics, Pose

KIN = Kinematics(speed_mps=30.0, turn_radius_m=300.0, max_turn_deg=90.0)

coord = st.floats(-5000, 5000, allow_nan=False)
heading = st.floats(0, 360, exclude_max=True)
pose = st.builds(Pose, coord, coord, heading)


def _check(plan, starts, targets, offsets=None, kin=KIN) -> None:
    off = np.zeros(len(starts)) if offsets is None else np.asarray(offsets)
    for i, (r, s, t) in enumerate(zip(plan.routes, starts, targets, strict=True)):
        assert route_violations(r, s, t, kin) == [], i
        assert off[i] + flown_length(r.waypoints, kin.turn_radius_m) == pytest.approx(
            plan.common_length_m, abs=1e-4
        )


@settings(max_examples=60, deadline=None)
@given(starts=st.lists(pose, min_size=1, max_size=5), data=st.data())
def test_random_geometries_get_equal_flown_lengths_within_the_constraints(starts, data) -> None:
    targets = data.draw(st.lists(pose, min_size=len(starts), max_size=len(starts)))
    plan = plan_synchronised_routes(starts, targets, KIN)
    _check(plan, starts, targets)


@settings(max_examples=30, deadline=None)
@given(
    starts=st.lists(pose, min_size=2, max_size=4),
    data=st.data(),
    max_turn=st.sampled_from([45.0, 60.0, 90.0, 120.0]),
    radius=st.floats(50, 500),
)
def test_other_turn_limits_and_radii(starts, data, max_turn, radius) -> None:
    kin = Kinematics(30.0, radius, max_turn)
    targets = data.draw(st.lists(pose, min_size=len(starts), max_size=len(starts)))
    offsets = data.draw(st.lists(st.floats(0, 3000), min_size=len(starts), max_size=len(starts)))
    plan = plan_synchronised_routes(starts, targets, kin, offsets_m=offsets)
    _check(plan, starts, targets, offsets, kin)


def test_targets_behind_beside_and_crossing() -> None:
    starts = [Pose(0, 0, 90), Pose(0, 200, 90), Pose(0, -200, 90), Pose(0, 400, 90)]
    targets = [Pose(-2000, 0, 90), Pose(0, 2500, 90), Pose(3000, 400, 90), Pose(3000, -400, 270)]
    plan = plan_synchronised_routes(starts, targets, KIN)
    _check(plan, starts, targets)


def test_launch_delays_add_to_the_budget() -> None:
    starts = [Pose(0, 0, 90)] * 4
    targets = [Pose(3000, 2000 + 100 * k, 90) for k in range(4)]
    offsets = [5.0 * k * KIN.speed_mps for k in range(4)]
    plan = plan_synchronised_routes(starts, targets, KIN, offsets_m=offsets)
    _check(plan, starts, targets, offsets)
    lengths = [r.length_m for r in plan.routes]
    assert lengths == sorted(lengths, reverse=True)  # later launches fly shorter routes


def test_equal_turn_counts_make_arc_shortening_equal_so_sync_survives_turn_cutting() -> None:
    """The paper's case: same heading before and after, formation ahead. Every route gets the same
    four 90-degree turns, so the polyline lengths are equal too: cutting the corners with arcs
    shortens every route by the same 4 (2R - pi R / 2), and equal arrival times survive."""
    starts = [Pose(0, 100 * k, 90) for k in range(6)]
    targets = [Pose(4000 - 100 * abs(k - 2), 50 + 80 * k, 90) for k in range(6)]
    plan = plan_synchronised_routes(starts, targets, KIN)
    _check(plan, starts, targets)
    polyline = [float(np.hypot(*np.diff(r.waypoints, axis=0).T).sum()) for r in plan.routes]
    turns = [turn_angles_deg(r.waypoints) for r in plan.routes]
    assert all(len(t) == 4 and np.allclose(t, 90.0) for t in turns)
    cut = 4 * (2 * KIN.turn_radius_m - np.pi * KIN.turn_radius_m / 2)
    assert np.allclose(np.array(polyline) - cut, plan.common_length_m, atol=1e-6)
    assert max(polyline) - min(polyline) < 1e-6


def test_margin_and_errors() -> None:
    s, t = [Pose(0, 0, 90)], [Pose(3000, 0, 90)]
    a = plan_synchronised_routes(s, t, KIN, margin_m=0.0)
    b = plan_synchronised_routes(s, t, KIN, margin_m=100.0)
    assert b.common_length_m == pytest.approx(a.common_length_m + 100.0)
    with pytest.raises(ValueError, match="2 targets"):
        plan_synchronised_routes(s, t * 2, KIN)
    with pytest.raises(ValueError, match="margin_m"):
        plan_synchronised_routes(s, t, KIN, margin_m=-1)
    err = RouteInfeasible(3, "too far")
    assert err.uav_index == 3 and "UAV index 3" in str(err)


def test_nearly_aligned_bearing_does_not_make_a_vanishing_turn() -> None:
    starts = [Pose(0.0, 8.661646057874396e-06, 0.0), Pose(0.0, 0.0, 0.0)]
    targets = [Pose(-1140.0, 0.0, 90.0), Pose(0.0, 0.0, 0.0)]
    plan = plan_synchronised_routes(starts, targets, KIN)
    _check(plan, starts, targets)


@pytest.mark.parametrize("h", [89.99, 90.01, 87.0, 93.0])
@pytest.mark.parametrize("side", [1.0, -1.0])
def test_a_start_heading_a_hair_off_keeps_the_preferred_side_in_four_turns(h: float, side: float) -> None:
    """With h == g both excursion sides take four 90-degree turns; h = g +- 0.01 deg would make
    one side turn 90.01 deg (two turns). The bent template turns exactly 90 deg onto a slightly
    leaning excursion instead, so heading noise does not choose the side."""
    starts = [Pose(0.0, 0.0, h)]
    targets = [Pose(4000.0, 150.0, 90.0)]
    plan = plan_synchronised_routes(starts, targets, KIN, sides=[side])
    _check(plan, starts, targets)
    route = plan.routes[0]
    turns = signed_turns_deg(route.waypoints)
    assert len(turns) == 4 and np.all(np.abs(turns) <= KIN.max_turn_deg + 1e-9)
    assert np.sign(turns[0]) == side  # + = right: the first turn goes to the preferred side


@settings(max_examples=60, deadline=None)
@given(
    starts=st.lists(st.builds(Pose, coord, coord, st.floats(84.0, 96.0)), min_size=1, max_size=5),
    data=st.data(),
)
def test_starts_a_few_degrees_off_the_formation_heading(starts, data) -> None:
    targets = data.draw(
        st.lists(st.builds(Pose, coord, coord, st.just(90.0)), min_size=len(starts), max_size=len(starts))
    )
    sides = data.draw(st.lists(st.sampled_from([1.0, -1.0]), min_size=len(starts), max_size=len(starts)))
    _check(plan_synchronised_routes(starts, targets, KIN, sides=sides), starts, targets)


@pytest.mark.parametrize("heading_deg", [180.01, 180.3, 181.0, 185.0, 200.0, 359.7])
def test_a_sliver_turn_does_not_buy_a_route_hundreds_of_km_long(heading_deg: float) -> None:
    # A live re-plan on a switch's excursion leg (tests/test_lockstep_reform.py): headed
    # just past south, the slot 75 m east on an eastbound formation. The template whose excursion
    # leaves due south turns 0.3 deg there and can only cover the 825 m its eastbound legs overshoot
    # by pairing the start leg with the nearly opposite northbound one: 158 km each at 0.3 deg, 9,456
    # km at 0.01 deg, 6 km at 20 deg. Its turn count (4) won over 5-turn routes of 2.9 km.
    starts, targets = [Pose(0.0, 0.0, heading_deg)], [Pose(75.0, 0.0, 90.0)]
    plan = plan_synchronised_routes(starts, targets, KIN)
    _check(plan, starts, targets)
    assert plan.common_length_m < 3500.0, plan.routes[0].meta


def test_clearing_the_template_cache_clears_the_turn_counts_too() -> None:
    s, t = [Pose(0, 0, 90), Pose(0, 100, 90)], [Pose(3000, 500, 90), Pose(3000, 600, 90)]
    before = plan_synchronised_routes(s, t, KIN)
    assert template.cache_info().currsize > 0 and turn_count.cache_info().currsize > 0
    clear_template_cache()
    assert template.cache_info().currsize == turn_count.cache_info().currsize == 0
    after = plan_synchronised_routes(s, t, KIN)  # the same routes, from fresh templates
    assert [r.waypoints.tolist() for r in after.routes] == [r.waypoints.tolist() for r in before.routes]
