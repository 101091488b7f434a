"""Baseline: classical consensus formation control at 0.2 s steps, constant speed, turn-rate limited."""

from __future__ import annotations

import numpy as np
import pytest

from companion.planning.baselines.consensus_control import (
    consensus_correction,
    heading_command_deg,
    run_consensus_control,
    weave_side,
)
from companion.planning.consensus import simulate_consensus
from companion.planning.formations import FormationSpec, formation_error, slot_positions
from companion.planning.types import Kinematics

KIN = Kinematics()


def test_correction_vanishes_in_formation_and_points_to_the_slot() -> None:
    r = slot_positions(FormationSpec("v"), 5, np.zeros(2), 90.0)
    full = ~np.eye(5, dtype=bool)
    assert consensus_correction(r + 77.0, r, full) == pytest.approx(np.zeros((5, 2)), abs=1e-9)
    x = r.copy()
    x[2] += [0.0, 50.0]
    e = consensus_correction(x, r, full)
    assert e[2, 1] < 0 and e[0, 1] > 0
    assert consensus_correction(x, r, np.zeros((5, 5), bool)) == pytest.approx(np.zeros((5, 2)))


def test_weaving_keeps_progress_along_the_wanted_velocity() -> None:
    wanted = np.array([[20.0, 0.0], [40.0, 0.0]])  # slower than V, faster than V (east)
    h = heading_command_deg(wanted, np.array([1.0, 1.0]), 30.0)
    progress = 30.0 * np.sin(np.radians(h))
    assert progress[0] == pytest.approx(20.0)
    assert h[1] == pytest.approx(90.0)
    side, held = weave_side(
        np.array([1.0, 1.0, 1.0]), np.array([-0.1, -1.0, -1.0]), np.array([20.0, 20.0, 3.0]), 10.0, 0.2
    )
    assert side.tolist() == [1.0, -1.0, 1.0]  # within the deadband; flips; held too briefly
    assert held.tolist() == [20.0, 0.0, 3.0]


def test_one_step_turns_at_most_the_rate_limit() -> None:
    r = slot_positions(FormationSpec("line_abreast"), 2, np.zeros(2), 90.0)
    x = r + np.array([[0.0, 0.0], [0.0, 3000.0]])  # far off to the north: a hard turn is wanted
    run = run_consensus_control(
        x, np.full(2, 90.0), r, 90.0, KIN, [0.0], np.random.default_rng(0), max_rounds=1
    )
    limit = np.degrees(KIN.speed_mps / KIN.turn_radius_m * 0.2)
    turned = np.abs((run.headings_deg - 90.0 + 180.0) % 360.0 - 180.0)
    assert turned.max() == pytest.approx(limit)


def test_small_offsets_converge() -> None:
    r = slot_positions(FormationSpec("v"), 4, np.zeros(2), 90.0)
    x = r + np.array([[0.0, 0.0], [0.0, 30.0], [-20.0, 0.0], [0.0, -25.0]])
    run = run_consensus_control(
        x, np.full(4, 90.0), r, 90.0, KIN, [0.0], np.random.default_rng(0), max_rounds=5000
    )
    assert run.rounds_to_tol is not None
    assert run.error_max_m[-1] <= 1.0 < run.error_max_m[0]
    assert formation_error(run.positions_xy, r).max() <= 1.0


def test_paper_case_needs_orders_of_magnitude_more_rounds_than_the_waypoint_method() -> None:
    n = 6
    x = slot_positions(FormationSpec("inverted_v"), n, np.array([0.0, 2000.0]), 90.0)
    r = slot_positions(FormationSpec("v"), n, np.zeros(2), 90.0)
    losses = [0.18, 0.09, 0.0]
    base = run_consensus_control(x, np.full(n, 90.0), r, 90.0, KIN, losses, np.random.default_rng(1))
    ours = simulate_consensus(x, r, 90.0, 0.0, losses, np.random.default_rng(1))
    assert ours.rounds_to_tol is not None and ours.rounds_to_tol <= 3
    assert base.rounds_to_tol is None or base.rounds_to_tol > 100 * ours.rounds_to_tol


def test_unconstrained_integrator_reference_converges_in_hundreds_of_rounds() -> None:
    """Eq. 2 as printed (any speed, any turn): the order of the paper's 200 rounds."""
    n = 6
    x = slot_positions(FormationSpec("inverted_v"), n, np.array([0.0, 2000.0]), 90.0)
    r = slot_positions(FormationSpec("v"), n, np.zeros(2), 90.0)
    run = run_consensus_control(
        x, np.full(n, 90.0), r, 90.0, KIN, [0.18, 0.09, 0.0], np.random.default_rng(0), model="integrator"
    )
    assert run.rounds_to_tol is not None and 100 < run.rounds_to_tol < 1000
    assert np.all(np.diff(run.error_max_m[5:]) <= 1e-9)  # full links after round 2: monotone decay
