"""The grid A* baseline: occupancy, search, and per-UAV paths with the same clearance."""

from __future__ import annotations

import math
from itertools import pairwise

import numpy as np
import pytest

from companion.planning.baselines.grid_astar import astar_to_edge, occupancy, plan_grid_astar
from companion.planning.formations import FormationSpec
from companion.planning.geometry import sample_flown_path
from companion.planning.obstacles import Area, Circle
from companion.planning.obstacles.paths import flyable_problems
from companion.planning.types import Kinematics, Pose

KIN = Kinematics(30.0, 300.0, 90.0)
AREA = Area((7000.0, 5000.0), 10000.0, 10000.0)
TABLE5 = [(3000, 5000, 700), (6000, 14000, 1000), (6500, 5000, 700), (7000, 8500, 1300), (11000, 4000, 900)]
STARTS = [Pose(1000.0, float(y), 90.0) for y in (3000, 6500, 3500, 6000, 4000, 5500, 4500, 5000)]


def test_occupancy_blocks_cells_within_the_inflated_radius() -> None:
    blocked = occupancy(np.array([[500.0, 500.0, 100.0]]), 0.0, 0.0, 10, 10, 100.0, 50.0)
    xs = (np.arange(10) + 0.5) * 100.0
    d = np.hypot(xs[:, None] - 500.0, xs[None, :] - 500.0)
    assert np.array_equal(blocked, d <= 150.0)
    assert blocked.sum() == 4


def test_astar_goes_round_a_wall_by_the_cheapest_gap() -> None:
    blocked = np.zeros((7, 7), dtype=bool)
    blocked[3, :6] = True  # a wall with its only gap at the top row
    path, expanded = astar_to_edge(blocked, (0, 0))
    assert path[0] == (0, 0) and path[-1][0] == 6
    assert (3, 6) in path
    cost = sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in pairwise(path))
    # no corner cutting past the wall's end: (0,0) -> (2,6) is 2 diagonals + 4 straight steps,
    # then straight through the gap (2,6) -> (4,6), then 2 steps to the last column
    assert cost == pytest.approx(2 * math.sqrt(2) + 4 + 2 + 2)
    assert expanded >= len(path)
    blocked[3, 6] = True
    assert astar_to_edge(blocked, (0, 0))[0] == []


def test_grid_paths_keep_the_clearance_when_flown() -> None:
    obs = [Circle((x, y), r) for x, y, r in TABLE5]
    plan = plan_grid_astar(STARTS, AREA, obs, KIN, safety_m=50.0, cell_m=50.0)
    assert len(plan.paths) == len(STARTS)
    c = np.array([[o.center[0], o.center[1], o.radius_m] for o in obs])
    for path, start in zip(plan.paths, STARTS, strict=True):
        assert path[0] == pytest.approx(start.xy)
        pts = sample_flown_path(path, KIN.turn_radius_m, 5.0) if not flyable_problems(path, KIN) else path
        d = np.hypot(pts[:, None, 0] - c[None, :, 0], pts[:, None, 1] - c[None, :, 1]) - c[None, :, 2]
        assert d.min() >= 50.0 - 0.05
        assert path[-1, 0] > AREA.center[0] + AREA.length_m / 2
    assert plan.expanded > 0 and np.all(plan.lengths_m > AREA.length_m)


def test_no_grid_path_raises() -> None:
    with pytest.raises(ValueError, match="no grid path"):
        plan_grid_astar(STARTS, AREA, [Circle((7000.0, 5000.0), 5000.0)], KIN)


def test_grid_plan_can_reform_with_the_same_synchronised_tails() -> None:
    obs = [Circle((x, y), r) for x, y, r in TABLE5]
    plan = plan_grid_astar(STARTS, AREA, obs, KIN, reform=FormationSpec("v", 100.0, 45.0))
    assert plan.unflyable == 0 and plan.routes is not None
    lengths = [r.length_m for r in plan.routes]
    assert max(lengths) - min(lengths) < 1e-6  # synchronised arrival, as ours
    for route, start in zip(plan.routes, STARTS, strict=True):
        assert route.waypoints[0] == pytest.approx(start.xy)
    assert plan.min_separation_m is not None and plan.min_separation_m > 0
