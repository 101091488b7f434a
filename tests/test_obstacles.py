"""Unit tests of the obstacle-avoidance parts: capacity, gates, channels, split, paths, checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.planning.geometry import sample_flown_path, signed_turns_deg
from companion.planning.obstacles.capacity import (
    channel_capacity,
    gate_capacity,
    lane_count,
    lane_offsets_m,
    lane_spacing_m,
)
from companion.planning.obstacles.channels import hull_channels, strip_channels
from companion.planning.obstacles.clearance import flown_clearance_m, min_separation_m
from companion.planning.obstacles.gates import build_gates
from companion.planning.obstacles.model import Area, Circle, TravelFrame, make_scene
from companion.planning.obstacles.paths import (
    aligning_dogleg,
    dogleg,
    drop_collinear,
    flyable_problems,
    offset_polyline,
)
from companion.planning.obstacles.split import Option, split_by_capacity
from companion.planning.types import Kinematics

AREA = Area((7000.0, 5000.0), 10000.0, 10000.0)
TABLE3 = [(3000, 7000, 500), (4000, 3000, 500), (6500, 5000, 500), (11000, 3000, 900), (11000, 6000, 600)]
KIN = Kinematics(30.0, 300.0, 90.0)


def scene_of(obstacles: list[tuple[float, float, float]], heading: float = 90.0, safety: float = 50.0):
    return make_scene(AREA, [Circle((x, y), r) for x, y, r in obstacles], TravelFrame(heading), safety)


def gate_between(gates, a: int, b: int) -> int:
    return next(i for i, e in enumerate(gates.ends.tolist()) if sorted(e) == [a, b])


# --- capacity (eq. 15 as corrected) -------------------------------------------------------------


def test_gate_capacity_follows_corrected_eq15() -> None:
    d, ds = 100.0, 50.0
    lengths = np.array([99.0, 100.0, 100.5, 200.0, 350.0, 1450.0])
    caps = gate_capacity(lengths, d, ds, 1.0)
    # below 2 d_safe nobody; exactly 2 d_safe one UAV; then ceil((L - 2 ds) / d) + 1
    assert caps.tolist() == [0, 1, 2, 2, 4, 15]
    assert gate_capacity(np.array([1450.0]), d, ds, 0.5).tolist() == [math.ceil(0.5 * 13.5) + 1]


def test_channel_capacity_is_its_narrowest_gate() -> None:
    assert channel_capacity(np.array([3000.0, 450.0, 900.0]), 100.0, 50.0, 1.0) == 5
    assert channel_capacity(np.array([3000.0, 60.0]), 100.0, 50.0, 1.0) == 0


def test_bad_capacity_parameters_raise() -> None:
    with pytest.raises(ValueError, match="omega"):
        gate_capacity(np.array([500.0]), 100.0, 50.0, 1.5)
    with pytest.raises(ValueError, match="spacing"):
        gate_capacity(np.array([500.0]), 0.0, 50.0, 1.0)


@pytest.mark.parametrize("narrow", [100.0, 150.0, 351.0, 1500.0])
def test_lanes_fit_the_gate_and_keep_the_separation(narrow: float) -> None:
    d, ds, sep = 100.0, 50.0, 50.0
    cap = int(gate_capacity(np.array([narrow]), d, ds, 1.0)[0])
    k = lane_count(narrow, cap, d, ds, sep)
    assert 1 <= k <= cap
    gap = lane_spacing_m(narrow, k, d, ds)
    offsets = lane_offsets_m(k, gap)
    assert offsets.max() - offsets.min() <= narrow - 2 * ds + 1e-9
    if k > 1:
        assert sep - 1e-9 <= gap <= d


# --- gates ---------------------------------------------------------------------------------------


def test_table3_gates_are_the_delaunay_edges_with_free_lengths() -> None:
    gates = build_gates(scene_of(TABLE3))
    assert len(gates) == 3 * 5 - 3 - 4  # planar triangulation of 5 points, 4 on the hull
    k = gate_between(gates, 0, 1)
    assert gates.free_length_m[k] == pytest.approx(math.hypot(1000, 4000) - 1000)
    assert gates.entry[k] and not gates.exit[k]  # the hull edge facing the swarm
    mid = gates.midpoints[k]
    assert mid == pytest.approx([3500.0, 5000.0])
    assert gates.exit.sum() >= 1


def test_overlapping_obstacles_close_their_gate() -> None:
    gates = build_gates(scene_of([(5000, 4000, 600), (5000, 5000, 600), (8000, 4500, 500)]))
    k = gate_between(gates, 0, 1)
    assert gates.free_length_m[k] == 0.0


def test_a_third_obstacle_on_a_gate_blocks_it() -> None:
    # a big circle sits on the segment between two small ones that Delaunay still joins
    gates = build_gates(
        scene_of([(5000, 2000, 200), (5000, 8000, 200), (5300, 5000, 1500), (2900, 5000, 200)])
    )
    for k, e in enumerate(gates.ends.tolist()):
        if sorted(e) == [0, 1]:
            assert gates.free_length_m[k] == 0.0


def test_area_edge_bounds_the_gate_to_an_outside_obstacle() -> None:
    sc = scene_of([(6000, 9000, 500), (6000, 14000, 1000), (4000, 5000, 300)])
    assert sc.relevant == pytest.approx(np.array([[6000, 9000, 500], [4000, 5000, 300]]))  # 3 km out
    assert len(build_gates(sc)) == 1
    sc2 = scene_of([(6000, 9000, 500), (6000, 10400, 380), (4000, 5000, 300)])
    gates2 = build_gates(sc2)
    k2 = gate_between(gates2, 0, 1)
    assert gates2.free_length_m[k2] == pytest.approx(10000 - 9500)  # clipped at the wall y = 10000


def test_collinear_obstacles_make_through_gates() -> None:
    gates = build_gates(scene_of([(6000, 3000, 500), (6000, 7000, 500)]))
    assert len(gates) == 1
    assert gates.entry[0] and gates.exit[0]
    assert gates.free_length_m[0] == pytest.approx(3000.0)


# --- channels ------------------------------------------------------------------------------------


@pytest.mark.parametrize("heading", [87.0, 89.99, 90.0, 90.01, 93.0])
def test_an_edge_along_the_flight_stays_a_side_edge_when_the_heading_wobbles(heading: float) -> None:
    """Table 3's hull edge y = 3000 runs along the flight: neither entry nor exit, also when
    start-heading noise turns the travel frame by a few degrees (SIDE_EDGE_DEG)."""
    gates = build_gates(scene_of(TABLE3, heading))
    along = gate_between(gates, 1, 3)  # centres (4000, 3000) and (11000, 3000)
    assert not gates.entry[along] and not gates.exit[along]
    assert int(gates.entry.sum()) == 1 and int(gates.exit.sum()) == 2


def test_table3_hull_channel_runs_entry_to_exit_through_gate_midpoints() -> None:
    sc = scene_of(TABLE3)
    gates = build_gates(sc)
    chans = hull_channels(gates, sc, 100.0, 50.0, 1.0)
    assert chans
    ch = chans[0]
    assert ch.centreline[0, 0] == sc.x_min_m and ch.centreline[-1, 0] == sc.x_max_m
    assert gates.entry[ch.gates[0]] and gates.exit[ch.gates[-1]]
    mids = gates.midpoints[list(ch.gates)]
    assert np.allclose(ch.centreline[1:-1], mids)
    assert ch.capacity == int(gate_capacity(gates.free_length_m[list(ch.gates)], 100, 50, 1.0).min())


def test_hull_channels_never_share_a_gate() -> None:
    rng = np.random.default_rng(3)
    obs = [(float(x), float(y), 150.0) for x, y in rng.uniform([2500, 500], [11500, 9500], size=(60, 2))]
    sc = scene_of(obs)
    chans = hull_channels(build_gates(sc), sc, 100.0, 50.0, 1.0)
    used = [g for ch in chans for g in ch.gates]
    assert len(chans) >= 2
    assert len(used) == len(set(used))


def test_strips_between_obstacles_and_walls() -> None:
    sc = scene_of(TABLE3)
    kinds = {c.kind: c for c in strip_channels(sc, 100.0, 50.0, 1.0)}
    assert kinds["strip_low"].band_m == pytest.approx((0.0, 2100.0))
    assert kinds["strip_high"].band_m == pytest.approx((7500.0, 10000.0))
    assert [c.kind for c in strip_channels(scene_of([]), 100.0, 50.0, 1.0)] == ["open"]
    touching = scene_of([(7000, 600, 700), (7000, 9400, 700)])
    assert {c.kind for c in strip_channels(touching, 100.0, 50.0, 1.0)} == set()


# --- split ---------------------------------------------------------------------------------------


def test_split_respects_capacity_and_lateral_order() -> None:
    y = np.array([3000, 6500, 3500, 6000, 4000, 5500, 4500, 5000], dtype=float)
    options = [Option(-100, -100, -1), Option(3000, 3000, 2), Option(5000, 5000, 3), Option(10100, 10100, -1)]
    groups = split_by_capacity(y, options, ref_m=4750.0)
    assert sorted(m for g in groups for m in g) == list(range(8))
    assert len(groups[1]) <= 2 and len(groups[2]) <= 3
    flat = [y[m] for g in groups for m in g]
    assert flat == sorted(flat)  # blocks are contiguous in lateral order
    assert len(groups[1]) + len(groups[2]) == 5  # channels are filled before flying around


def test_split_without_enough_capacity_raises() -> None:
    with pytest.raises(ValueError, match="fewer than"):
        split_by_capacity(np.zeros(4), [Option(0, 0, 3)], 0.0)


# --- paths ---------------------------------------------------------------------------------------


def test_offset_polyline_keeps_legs_parallel_at_the_offset() -> None:
    line = np.array([[0.0, 0.0], [1000.0, 0.0], [2000.0, 800.0], [3000.0, 800.0]])
    off = offset_polyline(line, 120.0)
    for k in range(len(line) - 1):
        a, b = line[k], line[k + 1]
        d = (b - a) / np.hypot(*(b - a))
        for p in off[k : k + 2]:
            assert (d[0] * (p - a)[1] - d[1] * (p - a)[0]) == pytest.approx(120.0)


@pytest.mark.parametrize("dy", [-2500.0, -300.0, 40.0, 599.0, 3000.0])
def test_dogleg_is_flyable(dy: float) -> None:
    start = np.array([0.0, 0.0])
    turns = dogleg(start, dy, KIN)
    pts = np.vstack([start, turns, turns[-1] + [KIN.min_leg_m + 300, 0.0]])
    assert flyable_problems(pts, KIN) == []
    assert pts[-1, 1] == pytest.approx(dy)


@pytest.mark.parametrize("off", [-15.0, -3.0, -0.01, 0.01, 3.0, 15.0])
@pytest.mark.parametrize("dy", [-2500.0, -300.0, 0.0, 1e-4, 40.0, 599.0, 3000.0])
def test_aligning_dogleg_leaves_along_the_start_heading_and_ends_on_the_lane(off: float, dy: float) -> None:
    """A start heading off deg off the travel direction turns from its own heading, turns at
    most beta_max, keeps d_s between turns, and ends heading +x exactly dy to the side."""
    start = np.array([0.0, 0.0])
    turns = aligning_dogleg(start, dy, off, KIN)
    pts = np.vstack([start, turns, turns[-1] + [KIN.min_leg_m + 300, 0.0]])
    assert flyable_problems(pts, KIN) == []
    first = pts[1] - pts[0]
    assert math.degrees(math.atan2(-first[1], first[0])) == pytest.approx(off, abs=1e-9)
    assert pts[-1, 1] == pytest.approx(dy, abs=1e-9) and pts[-2, 1] == pytest.approx(dy, abs=1e-9)


def test_aligning_dogleg_without_offset_is_the_dogleg() -> None:
    for dy in (-300.0, 40.0, 3000.0):
        assert aligning_dogleg(np.zeros(2), dy, 0.0, KIN) == pytest.approx(dogleg(np.zeros(2), dy, KIN))


def test_drop_collinear_removes_flat_vertices() -> None:
    line = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 0.0], [500.0, 0.0], [900.0, 300.0]])
    out = drop_collinear(line)
    assert out.tolist() == [[0.0, 0.0], [500.0, 0.0], [900.0, 300.0]]
    assert np.all(np.abs(signed_turns_deg(out)) > 1e-3)


def test_flyable_problems_names_short_legs_and_sharp_turns() -> None:
    assert flyable_problems(np.array([[0, 0], [1000, 0], [1000, 300], [2000, 300]], float), KIN)
    assert flyable_problems(np.array([[0, 0], [1000, 0], [0, 100]], float), KIN)


# --- checks --------------------------------------------------------------------------------------


def test_flown_clearance_is_exact_against_dense_sampling() -> None:
    rng = np.random.default_rng(7)
    circ = np.column_stack([rng.uniform(0, 6000, (60, 2)), rng.uniform(10, 400, 60)])
    route = np.array([[0.0, 0.0], [1500.0, 0.0], [2500.0, 1400.0], [4200.0, 1100.0], [5000.0, 3000.0]])
    dense = sample_flown_path(route, 300.0, 0.25)
    brute = (
        np.hypot(dense[:, None, 0] - circ[None, :, 0], dense[:, None, 1] - circ[None, :, 1]) - circ[:, 2]
    ).min()
    assert flown_clearance_m(route, circ, 300.0) == pytest.approx(brute, abs=0.02)
    # a circle sitting inside a corner: only the arc, not the polyline, decides
    corner = np.array([[1500.0 - 80.0, 150.0, 20.0]])
    exact = flown_clearance_m(route, corner, 300.0)
    pts = sample_flown_path(route, 300.0, 0.25)
    assert exact == pytest.approx((np.hypot(*(pts - corner[0, :2]).T) - 20.0).min(), abs=0.02)
    assert math.isinf(flown_clearance_m(route, np.zeros((0, 3)), 300.0))


def test_min_separation_finds_the_closest_approach_between_samples() -> None:
    # two UAVs on crossing straight lines: a at (s, 0), b at (993, s - 1000), closest 7 / sqrt 2
    a = np.array([[0.0, 0.0], [2000.0, 0.0]])
    b = np.array([[993.0, -1000.0], [993.0, 1000.0]])
    sep = min_separation_m([a, b], 300.0, step_m=10.0)
    assert sep == pytest.approx(7.0 / math.sqrt(2), abs=0.05)
    # an independent dense check agrees
    pa, pb = sample_flown_path(a, 300.0, 0.5), sample_flown_path(b, 300.0, 0.5)
    assert np.hypot(*(pa - pb[: len(pa)]).T).min() == pytest.approx(sep, abs=0.5)
