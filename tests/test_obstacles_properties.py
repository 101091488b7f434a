"""Property tests: random obstacle fields keep every flown route clear; splits cover the swarm.

Separation is asserted honestly rather than absolutely: zero violations, or the plan says it
could not keep the safety distance and reports the true least distance.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from companion.planning.formations import FormationSpec
from companion.planning.geometry import FlownPath, sample_flown_path
from companion.planning.obstacles import Area, Circle, plan_avoidance
from companion.planning.obstacles.split import Option, split_by_capacity
from companion.planning.types import Kinematics, Pose

KIN = Kinematics(30.0, 300.0, 90.0)
AREA = Area((7000.0, 5000.0), 10000.0, 10000.0)
SAFETY = 50.0

obstacle = st.tuples(
    st.floats(3000.0, 12500.0), st.floats(-500.0, 10500.0), st.floats(150.0, 1500.0)
)  # centres may sit on or past the walls; upstream edge kept >= 1.5 km from the starts


def independent_separation(routes) -> float:
    """Least distance of two UAVs at equal flown distance, sampled every 2 m."""
    paths = [FlownPath(r.waypoints, KIN.turn_radius_m) for r in routes]
    s = np.arange(0.0, max(p.length_m for p in paths), 2.0)
    pos = np.stack([p.at(s) for p in paths], axis=1)
    d = np.hypot(pos[:, :, None, 0] - pos[:, None, :, 0], pos[:, :, None, 1] - pos[:, None, :, 1])
    d[:, np.arange(len(paths)), np.arange(len(paths))] = np.inf
    return float(d.min())


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    field=st.lists(obstacle, min_size=0, max_size=9),
    n=st.integers(2, 8),
    gap=st.sampled_from([300.0, 500.0]),
    omega=st.sampled_from([0.1, 0.5, 1.0]),
)
def test_random_fields_keep_flown_routes_clear_and_apart(field, n, gap, omega) -> None:
    obs = [Circle((x, y), r) for x, y, r in field if x - r > 2500.0]
    starts = [Pose(1000.0, 5000.0 + (k - (n - 1) / 2) * gap, 90.0) for k in range(n)]
    plan = plan_avoidance(starts, AREA, obs, FormationSpec("v", 100.0, 45.0), KIN, omega=omega)
    assert sorted(m for s in plan.subformations for m in s.members) == list(range(n))
    assert plan.obstacle_violations == 0
    if obs:
        c = np.array([[o.center[0], o.center[1], o.radius_m] for o in obs])
        for r in plan.routes:
            p = sample_flown_path(r.waypoints, KIN.turn_radius_m, 5.0)
            d = np.hypot(p[:, None, 0] - c[None, :, 0], p[:, None, 1] - c[None, :, 1]) - c[None, :, 2]
            assert d.min() >= SAFETY - 0.05
    # separation: the re-forming set-up search finds a conflict-free one in nearly every field
    # (docs/obstacles.md); when it cannot, the plan must say so, with the true figure
    sep = independent_separation(plan.routes)
    assert plan.min_separation_m == pytest.approx(sep, abs=0.5)
    if plan.separation_violations == 0:
        assert sep >= SAFETY - 0.05
    else:
        assert sep < SAFETY + 0.5 and any("safety distance" in note for note in plan.notes)
    lengths = [r.length_m for r in plan.routes]
    assert max(lengths) - min(lengths) < 1e-6  # synchronised arrival


@settings(max_examples=60, deadline=None)
@given(
    lateral=st.lists(st.floats(-5000.0, 5000.0), min_size=1, max_size=40),
    caps=st.lists(st.integers(0, 12), min_size=0, max_size=6),
    ref=st.floats(-3000.0, 3000.0),
)
def test_capacity_split_sums_to_the_swarm_and_respects_capacity(lateral, caps, ref) -> None:
    y = np.array(lateral)
    positions = np.linspace(-4000.0, 4000.0, len(caps) + 2)[1:-1]
    options = [Option(-6000.0, -6000.0, -1)]
    options += [Option(float(p), float(p), c) for p, c in zip(positions, caps, strict=True)]
    options += [Option(6000.0, 6000.0, -1)]
    groups = split_by_capacity(y, options, ref)
    assert sorted(m for g in groups for m in g) == list(range(len(y)))
    for g, opt in zip(groups, options, strict=True):
        assert opt.capacity < 0 or len(g) <= opt.capacity
    order = [y[m] for g in groups for m in g]
    assert order == sorted(order)
