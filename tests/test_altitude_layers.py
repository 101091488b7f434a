"""Altitude layers from where each aircraft is and how fast it can climb: the model, the search,
its fallback, and the companion's start altitude (telemetry predicted to the planning instant)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.agent import CompanionAgent
from companion.agent_config import AgentConfig
from companion.plan_runs import PlanOutcome
from companion.planning.separation import (
    ALT_LAG_S,
    ALT_SNAP_M,
    ALT_TIME_CONST_S,
    CLIMB_MPS,
    ROUNDING_M,
    VERTICAL_MIN_M,
    Pair,
    Window,
    altitude_layers,
    altitude_profile,
    candidate_layers,
    layer_offset_m,
    snap_altitude_m,
)
from companion.planning.types import FloatArray, Kinematics, Route


def test_the_altitude_model_is_a_rate_limited_first_order_step_after_a_lag() -> None:
    """Integrating TECS's demand, clip(error / tau, -rate, rate), gives the closed form."""
    dt, h, out = 0.001, 10.0, []
    times = np.arange(0.0, 40.0, dt)
    for t in times:
        out.append(h)
        if t >= ALT_LAG_S:
            h += dt * float(np.clip((-80.0 - h) / ALT_TIME_CONST_S, -CLIMB_MPS, CLIMB_MPS))
    model = altitude_profile(times, 10.0, -80.0)
    assert np.abs(model - np.array(out)).max() < 0.01
    assert altitude_profile(ALT_LAG_S + 10.0, 0.0, 45.0) == pytest.approx(30.0)  # 3 m/s until 15 m short


def test_a_head_on_pair_at_one_altitude_is_split_both_ways_where_first_fit_dead_ends() -> None:
    """0 / +45 (the greedy colouring) are only 22.5 m apart 9 s on; +45 / -45 are 45 m apart."""
    got = altitude_layers(2, {(0, 1): (9.0, 11.0)})
    assert sorted(got.layers) == [1, 2] and got.kept and not got.short
    assert got.margins_m[(0, 1)] == pytest.approx(45.0)
    late = altitude_layers(2, {(0, 1): (30.0, 32.0)})  # late enough: today's colouring holds
    assert late.layers == [0, 1] and late.margins_m[(0, 1)] >= VERTICAL_MIN_M


@pytest.mark.parametrize("starts", [(45.0, -45.0), (-45.0, 45.0), (90.0, -45.0)])
def test_a_pair_on_two_layers_is_not_swapped_through_itself(starts: tuple[float, float]) -> None:
    got = altitude_layers(2, {(0, 1): (0.0, 40.0)}, starts)
    alts = [layer_offset_m(k) for k in got.layers]
    assert np.sign(alts[0] - alts[1]) == np.sign(starts[0] - starts[1])
    assert got.margins_m[(0, 1)] >= VERTICAL_MIN_M


def test_aircraft_in_no_conflict_fly_the_formation_altitude() -> None:
    got = altitude_layers(4, {(1, 2): (20.0, 25.0)}, [45.0, 45.0, -45.0, 90.0])
    assert got.layers[0] == 0 and got.layers[3] == 0
    assert [layer_offset_m(k) for k in got.layers[1:3]] == [45.0, -45.0]  # where they already are
    assert altitude_layers(3, {}).layers == [0, 0, 0]


def test_late_conflicts_from_the_formation_altitude_keep_the_greedy_colouring() -> None:
    """Largest degree first, each on the first layer 0, +45, -45, ... no neighbour holds."""
    windows = {p: (60.0, 70.0) for p in [(0, 1), (1, 2), (0, 2), (2, 3)]}
    assert altitude_layers(5, windows).layers == [1, 2, 0, 1, 0]


WINDOWS: dict[Pair, Window] = {
    (0, 1): (8.0, 12.0),
    (1, 2): (3.0, 30.0),
    (0, 3): (15.0, 16.0),
    (2, 3): (40.0, 41.0),
}
STARTS = [0.0, 45.0, 20.0, -45.0]


def test_the_layers_are_a_pure_function_of_the_inputs() -> None:
    first = altitude_layers(4, WINDOWS, STARTS)
    shuffled = dict(reversed(list(WINDOWS.items())))
    assert altitude_layers(4, shuffled, STARTS) == first == altitude_layers(4, WINDOWS, STARTS)


def test_start_altitudes_within_the_snap_plan_like_the_layer() -> None:
    rng = np.random.default_rng(3)
    exact = altitude_layers(4, WINDOWS, STARTS).layers
    for _ in range(20):
        noisy = [a if a % 45 else a + rng.uniform(-ALT_SNAP_M, ALT_SNAP_M) for a in STARTS]
        assert altitude_layers(4, WINDOWS, noisy).layers == exact


def test_no_layers_for_every_pair_gives_the_maximin_and_says_which_pairs_stay_short() -> None:
    clique = {p: (9.0, 11.0) for p in itertools.combinations(range(3), 2)}
    got = altitude_layers(3, clique)
    assert not got.kept and not got.exhausted
    assert min(got.margins_m.values()) == pytest.approx(22.5)  # one stays, two split at 3 m/s
    notes = got.notes([7, 8, 9])
    assert len(notes) == 1 and "no layers keep every pair apart" in notes[0]


def test_an_exhausted_search_degrades_to_the_greedy_maximin_with_a_note() -> None:
    got = altitude_layers(2, {(0, 1): (9.0, 11.0)}, budget=1)
    assert got.exhausted and not got.kept
    assert got.layers == [0, 1] and got.margins_m[(0, 1)] == pytest.approx(22.5)
    notes = got.notes([1, 2])
    assert "search stopped" in notes[0] and "1 and 2 22.5 m" in notes[1]


def _oracle(
    windows: dict[Pair, Window], starts: list[float], top: int
) -> dict[Pair, tuple[FloatArray, FloatArray]]:
    """Per pair, the vertical distance over its window for every layer pair (a, b, time), and what
    it must be: 30 m, or the most any layers reach then, if less."""
    offsets = np.array([[layer_offset_m(k)] for k in range(top + 1)])
    out = {}
    for (a, b), (t0, t1) in windows.items():
        t = np.arange(t0, t1 + 0.25, 0.5)
        dv = np.abs(
            altitude_profile(t, starts[a], offsets)[:, None] - altitude_profile(t, starts[b], offsets)[None]
        )
        out[(a, b)] = dv, np.minimum(dv.max(axis=(0, 1)), VERTICAL_MIN_M)
    return out


def _share(table: dict[Pair, tuple[FloatArray, FloatArray]], layers: list[int]) -> float:
    """The least share of what each pair must be apart, over every pair and time (at most 1)."""
    shares = [1.0]
    for (a, b), (dv, need) in table.items():
        due = need > ROUNDING_M
        shares += list((dv[layers[a], layers[b]][due] + ROUNDING_M) / need[due])
    return min(min(shares), 1.0)


@st.composite
def _problems(draw: st.DrawFn) -> tuple[int, dict[Pair, Window], list[float]]:
    n = draw(st.integers(2, 4))
    pairs = draw(
        st.lists(st.sampled_from(list(itertools.combinations(range(n), 2))), min_size=1, unique=True)
    )
    windows = {}
    for p in pairs:
        t0 = draw(st.sampled_from([x / 2 for x in range(0, 61)]))
        windows[p] = (t0, t0 + draw(st.sampled_from([x / 2 for x in range(0, 21)])))
    layer = st.sampled_from([0.0, 45.0, -45.0, 90.0])
    starts = draw(st.lists(st.one_of(layer, st.floats(-100, 100)), min_size=n, max_size=n))
    return n, windows, starts


@settings(max_examples=150, deadline=None)
@given(_problems())
def test_the_layers_are_as_far_apart_as_the_best_assignment(
    problem: tuple[int, dict[Pair, Window], list[float]],
) -> None:
    """Brute force over every assignment of the conflicting aircraft: when one keeps every pair
    30 m apart over its window, the chosen layers do; when one keeps every pair 30 m apart or as
    far as the climb allows, the chosen do; else they reach the best least share of it."""
    n, windows, raw = problem
    got = altitude_layers(n, windows, raw)
    starts = [snap_altitude_m(a) for a in raw]  # part of the contract: a start near a layer is on it
    busy = sorted({i for p in windows for i in p})
    assert all(got.layers[i] == 0 for i in range(n) if i not in busy)
    adj = [{b for p in windows for a, b in (p, p[::-1]) if a == i} for i in range(n)]
    top = candidate_layers(adj, starts)  # the layers tried: 0 .. top
    assert max(got.layers) <= top <= len(busy)
    table = _oracle(windows, starts, top)
    best, apart = -1.0, False
    for combo in itertools.product(range(top + 1), repeat=len(busy)):
        layers = [0] * n
        for i, k in zip(busy, combo, strict=True):
            layers[i] = k
        best = max(best, _share(table, layers))
        apart = apart or all(
            dv[layers[a], layers[b]].min() >= VERTICAL_MIN_M for (a, b), (dv, _) in table.items()
        )
    assert _share(table, got.layers) == pytest.approx(best, abs=1e-9)
    assert got.kept == (best >= 1.0 - 1e-12)
    assert not apart or min(got.margins_m.values()) >= VERTICAL_MIN_M


def _agent(alt_rel_m: float, time_s: float = 100.0) -> CompanionAgent:
    agent = CompanionAgent(AgentConfig(aircraft_id=1, origin_lat_deg=47.0, origin_lon_deg=8.0))
    s = agent.link.state
    s.time_s, s.lat_deg, s.lon_deg, s.alt_rel_m = time_s, 47.0, 8.0, alt_rel_m
    s.ve_mps, s.heading_deg, s.airspeed_mps, s.groundspeed_mps = 30.0, 90.0, 30.0, 30.0
    return agent


def test_the_companion_plans_from_its_altitude_predicted_toward_the_one_it_flies_to() -> None:
    holding = _agent(300.0 + 1.7)  # a metre or two off the formation altitude: on it
    assert holding.own_pose(104.0).alt_offset_m == 0.0
    assert _agent(300.0 + 20.0).predicted_pose(104.0, 30.0).alt_offset_m == 20.0  # no route: held
    climbing = _agent(300.0 + 10.0)
    route = Route(np.array([[0.0, 0.0], [3000.0, 0.0]]), 3000.0)
    outcome = PlanOutcome(route, 200.0, np.array([3000.0, 0.0]), 90.0, Kinematics(), 45.0)
    climbing.pilot.fly(outcome, None, 99.0)
    assert climbing.pilot.altitude_target_m() == 45.0
    assert climbing.predicted_pose(104.0, 30.0).alt_offset_m == pytest.approx(10.0 + 4 * CLIMB_MPS)
    assert climbing.own_pose(130.0).alt_offset_m == 45.0  # within the snap of its layer
