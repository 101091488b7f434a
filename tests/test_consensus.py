"""Consensus formation waypoints: exact in one round when fully connected, geometric under loss."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from companion.planning.consensus import (
    consensus_round,
    dead_reckon,
    formation_waypoint,
    link_mask,
    relay_waypoint,
    simulate_consensus,
)
from companion.planning.formations import FormationSpec, formation_error, slot_positions

xy = st.integers(2, 14).flatmap(lambda n: arrays(np.float64, (n, 2), elements=st.floats(-1e4, 1e4)))


@settings(max_examples=60, deadline=None)
@given(
    x=xy, heading=st.floats(0, 360), forward=st.floats(0, 5000), shape=st.sampled_from(["v", "line_abreast"])
)
def test_full_connectivity_agrees_exactly_after_one_round(x, heading, forward, shape) -> None:
    n = len(x)
    r = slot_positions(FormationSpec(shape), n, np.zeros(2), heading)
    run = simulate_consensus(x, r, heading, forward, [0.0], np.random.default_rng(0), tol_m=1e-6)
    assert run.rounds_to_tol == 1
    scale = 1.0 + np.abs(x).max() + forward
    assert formation_error(run.waypoints_xy[0], r).max() <= 1e-12 * scale * n
    # the per-UAV function gives the same waypoint as the swarm-level round
    for i in range(n):
        others = [j for j in range(n) if j != i]
        wp = formation_waypoint(x[i], r[i], x[others], r[others], forward, heading)
        assert wp == pytest.approx(run.waypoints_xy[0][i], abs=1e-9 * scale)


@settings(max_examples=40, deadline=None)
@given(x=xy, loss=st.floats(0.05, 0.5), seed=st.integers(0, 2**31))
def test_random_link_loss_converges_geometrically(x, loss, seed) -> None:
    n = len(x)
    r = slot_positions(FormationSpec("v"), n, np.zeros(2), 90.0)
    run = simulate_consensus(x, r, 90.0, 0.0, [loss], np.random.default_rng(seed), tol_m=1e-3, max_rounds=400)
    assert run.rounds_to_tol is not None
    err = run.error_max_m
    assert err[-1] <= 1e-3
    # the spread of the references never grows: the average is a convex combination
    spread = [np.ptp(w - r, axis=0).max() for w in run.waypoints_xy]
    assert all(b <= a + 1e-9 * (1 + a) for a, b in itertools.pairwise(spread))


def test_lost_links_need_correction_rounds_and_last_known_states_fix_it() -> None:
    n = 12
    x = slot_positions(FormationSpec("inverted_v"), n, np.array([0.0, 2000.0]), 90.0)
    r = slot_positions(FormationSpec("v"), n, np.zeros(2), 90.0)
    drop = [
        simulate_consensus(x, r, 90, 1500, [0.18, 0.09, 0.0], np.random.default_rng(s)) for s in range(20)
    ]
    assert all(run.rounds_to_tol is not None and run.rounds_to_tol > 1 for run in drop)
    assert all(run.error_max_m[0] > run.error_max_m[1] for run in drop)
    prior = dead_reckon(x - 30.0 * np.array([1.0, 0.0]), 90.0, 30.0, 1.0)  # 1 s old telemetry, propagated
    assert prior == pytest.approx(x)
    dr = simulate_consensus(
        x, r, 90, 1500, [0.18], np.random.default_rng(1), fill="last_known", prior_xy=prior
    )
    assert dr.rounds_to_tol == 1
    relay = [
        simulate_consensus(x, r, 90, 1500, [0.18, 0.09], np.random.default_rng(s), fill="relay")
        for s in range(20)
    ]
    assert np.median([run.rounds_to_tol for run in relay]) <= 2


def test_relay_waypoint_agrees_for_the_same_known_set() -> None:
    x = np.array([[0.0, 0.0], [100.0, 50.0], [300.0, -20.0]])
    r = slot_positions(FormationSpec("column"), 3, np.zeros(2), 0.0)
    w = [relay_waypoint(x[[0, 2]], r[[0, 2]], r[i], 100.0, 0.0) for i in range(3)]
    assert formation_error(np.array(w), r).max() == pytest.approx(0.0, abs=1e-9)


def test_masks() -> None:
    rng = np.random.default_rng(5)
    m = link_mask(30, rng, 0.3)
    assert (m == m.T).all() and not m.diagonal().any()
    assert 0.6 < m[np.triu_indices(30, 1)].mean() < 0.8
    d = link_mask(30, rng, 0.3, directed=True)
    assert not (d == d.T).all()
    p = np.array([[0.0, 0.0], [100.0, 0.0], [1000.0, 0.0]])
    near = link_mask(3, rng, 0.0, positions_xy=p, range_m=500.0)
    assert near.tolist() == [[False, True, False], [True, False, False], [False, False, False]]
    with pytest.raises(ValueError):
        link_mask(3, rng, 1.5)
    refs = np.array([[0.0, 0.0], [10.0, 0.0]])
    assert consensus_round(refs, np.zeros((2, 2), bool)) == pytest.approx(refs)
